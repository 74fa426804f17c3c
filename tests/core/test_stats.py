"""A render's figures (rendering/result.py RenderStats): passes add up by the rules of each figure, and
as_dict() names them as the Last Render panel, the command line and the benchmarks read them."""

from dataclasses import replace

from photon_engine.core import Settings, render
from photon_engine.core.maps.map_cache import MapCache
from photon_engine.core.photons.tracing import PhotonStats, TraceStats
from scenes import cornell_box

# The names a render of the Cornell box (global map only, importance on) gives, in their order.
NAMES = ["triangles", "lights", "seconds_bvh", "images", "texture_bytes", "seconds_aiming", "seconds_importance",
         "global_emitted", "global_landed", "global_stored", "global_stored_seen", "global_bounces", "global_seconds",
         "global_bytes", "seconds_irradiance", "maps_source", "maps_key"] + \
        [f"seconds_{phase}{counter}" for phase in ("photons", "camera")
         for counter in ("", "_cpu", "_embree", "_kdtree_build", "_kdtree_query", "_map_estimate", "_map_lookup",
                         "_shading")] + \
        ["seconds_total", "seconds_embree", "threads", "rays", "samples_per_pixel", "passes", "seconds_passes",
         "cancelled", "width", "height"]

CAUSTIC = ["caustic_emitted", "caustic_landed", "caustic_stored", "caustic_stored_seen", "caustic_bounces",
           "caustic_seconds", "caustic_bytes"]


def test_the_maps_figures_of_passes_add_up_counts_and_seconds_and_keep_the_largest_bytes():
    one = PhotonStats(TraceStats(emitted=10, bounces=30, stored=8, landed=9, seen=7, seconds=0.5, bytes=280),
                      None, 0.25)
    two = PhotonStats(TraceStats(emitted=10, bounces=20, stored=6, landed=6, seen=6, seconds=0.25, bytes=210),
                      TraceStats(emitted=4, stored=1, bytes=35), 0.5)
    both = one + two
    assert both.global_map == TraceStats(emitted=20, bounces=50, stored=14, landed=15, seen=13, seconds=0.75,
                                         bytes=280)
    assert both.caustic_map == two.caustic_map and both.seconds_irradiance == 0.75
    # the map cache's files keep them by name
    assert PhotonStats.from_dict(both.as_dict()) == both
    assert list(both.as_dict()) == NAMES[7:15] + CAUSTIC
    assert PhotonStats.from_dict({}) == PhotonStats()


def test_a_renders_figures_by_name_are_its_records_fields():
    settings = Settings(samples=2, global_photons=5_000, caustic_photons=0, final_gather_rays=1, passes=2)
    cache = MapCache()
    out = render(cornell_box(width=16, height=16), settings, map_cache=cache)
    s = out.stats
    figures = s.as_dict()
    assert list(figures) == NAMES
    assert figures["global_stored"] == s.maps.global_map.stored > 0
    assert figures["global_emitted"] == s.maps.global_map.emitted == 2 * 5_000     # both passes
    assert figures["seconds_camera_embree"] == s.camera.embree > 0.0
    assert figures["seconds_photons"] == s.photons.wall > 0.0
    assert figures["maps_source"] == s.maps_source == "traced" and figures["maps_key"] == s.maps_key
    assert figures["passes"] == s.passes == 2 and len(figures["seconds_passes"]) == 2
    assert figures["samples_per_pixel"] == 4 and not figures["cancelled"]
    # a render whose first two passes' maps are the first render's, and whose third is traced, names both
    # sources; its key is its first pass's
    again = render(cornell_box(width=16, height=16), replace(settings, passes=3), map_cache=cache)
    assert again.stats.maps_source == "memory+traced" and again.stats.maps_key == s.maps_key
