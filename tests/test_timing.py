"""The render's stats say where its time went: per phase, CPU time and thread-seconds in native calls."""

import time

import numpy as np
import pytest

from photon_engine.core import Settings, render, timing
from scenes import cornell_box


def test_a_probe_reports_what_each_counter_grew_by_in_each_phase():
    probe = timing.Probe()
    timing.add("embree", 0.25)
    with timing.timed("kdtree_query", threads=2):
        time.sleep(0.02)
    first = probe.mark("one")
    timing.add("embree", 0.5)
    second = probe.mark("two")
    assert first["seconds_one_embree"] == pytest.approx(0.25)
    assert 0.04 <= first["seconds_one_kdtree_query"] < 0.5      # two threads for at least 0.02 s
    assert second["seconds_two_embree"] == pytest.approx(0.5)
    assert second["seconds_two_kdtree_query"] == 0.0
    assert set(second) == {"seconds_two_cpu"} | {f"seconds_two_{name}" for name in timing.COUNTERS}


def test_render_stats_split_the_time_between_phases_and_native_calls():
    out = render(cornell_box(width=32, height=32), Settings(samples=4, global_photons=20_000, final_gather_rays=2))
    s = out.stats
    # the phases' Embree seconds are the geometry's own count of the same calls, split at the phase boundary
    assert s["seconds_photons_embree"] + s["seconds_camera_embree"] == pytest.approx(s["seconds_embree"], rel=1e-6)
    assert s["seconds_photons_embree"] > 0.0 and s["seconds_camera_embree"] > 0.0
    # stage one builds the map's kd-tree and queries it for the precomputed irradiance; stage two reads it
    assert s["seconds_photons_kdtree_build"] > 0.0 and s["seconds_photons_kdtree_query"] > 0.0
    assert s["seconds_photons_map_estimate"] > 0.0 and s["seconds_camera_map_lookup"] > 0.0
    assert s["seconds_camera_kdtree_build"] == 0.0 and s["seconds_photons_map_lookup"] == 0.0
    # CPU time cannot exceed what the threads had, and a render uses some
    cpu = s["seconds_photons_cpu"] + s["seconds_camera_cpu"]
    assert 0.0 < cpu <= s["seconds_total"] * max(s["threads"], 1) * 1.1 + 0.05
    assert all(np.isfinite(v) for k, v in s.items() if k.startswith("seconds_"))
