"""The render's stats say where its time went: per phase, CPU time and thread-seconds in native calls."""

import time

import numpy as np
import pytest

from photon_engine.core import Settings, render
from photon_engine.core.kernels import timing
from scenes import cornell_box


def test_a_probe_reports_what_each_counter_grew_by_in_each_phase():
    probe = timing.Probe()
    timing.add("embree", 0.25)
    with timing.timed("kdtree_query", threads=2):
        time.sleep(0.02)
    first = probe.mark(wall=1.5)
    timing.add("embree", 0.5)
    second = probe.mark()
    assert first.wall == 1.5 and first.embree == pytest.approx(0.25)
    assert 0.04 <= first.kdtree_query < 0.5      # two threads for at least 0.02 s
    assert second.embree == pytest.approx(0.5)
    assert second.kdtree_query == 0.0
    both = first + second
    assert both.embree == pytest.approx(0.75) and both.wall == 1.5
    assert both.as_dict("two") == {"seconds_two": 1.5, "seconds_two_cpu": both.cpu,
                                   **{f"seconds_two_{name}": getattr(both, name) for name in timing.COUNTERS}}


def test_a_timed_call_on_one_thread_counts_its_cpu_time_not_its_waiting():
    probe = timing.Probe()
    with timing.timed("map_lookup"):
        time.sleep(0.05)
    waited = probe.mark().map_lookup
    with timing.timed("map_lookup"):
        end = time.thread_time() + 0.05
        while time.thread_time() < end:
            pass
    worked = probe.mark().map_lookup
    assert waited < 0.01
    assert 0.05 <= worked < 0.5


def test_render_stats_split_the_time_between_phases_and_native_calls():
    out = render(cornell_box(width=32, height=32), Settings(samples=4, global_photons=20_000, final_gather_rays=2))
    s = out.stats
    photons, camera = s.photons, s.camera
    # the phases' Embree CPU seconds: some in each phase, and no more than the geometry's own wall-clock count
    # of the same calls
    assert photons.embree > 0.0 and camera.embree > 0.0
    assert photons.embree + camera.embree <= s.seconds_embree * 1.01 + 1e-3
    # stage one builds the map's kd-tree and queries it for the precomputed irradiance; stage two reads it
    assert photons.kdtree_build > 0.0 and photons.kdtree_query > 0.0
    assert photons.map_estimate > 0.0 and camera.map_lookup > 0.0
    assert camera.kdtree_build == 0.0 and photons.map_lookup == 0.0
    # CPU time cannot exceed what the threads had, and a render uses some
    cpu = photons.cpu + camera.cpu
    assert 0.0 < cpu <= s.seconds_total * max(s.threads, 1) * 1.1 + 0.05
    assert all(np.isfinite(v) for k, v in s.as_dict().items() if k.startswith("seconds_") and k != "seconds_passes")
