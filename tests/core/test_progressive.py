"""Progressive rendering: passes whose mean converges to closed forms where one pass's blur does not,
a time limit, a cancel that keeps the passes done, and photon passes kept across renders."""

import time
from dataclasses import replace

import numpy as np
import pytest

from photon_engine.core import Cancelled, PointLight, render
from photon_engine.core.rendering import progressive
from photon_engine.core.maps.map_cache import MapCache
from photon_engine.core.scene.records import Settings, SettingsError
from scenes import floor_points, plane_scene

from test_photons import furnace

# A point light half a unit above a floor, the floor seen from above: the irradiance
# E = P h / (4 pi (h^2 + r^2)^(3/2)) peaks under the light, where a photon estimate's blur reads it low,
# and falls off steeply around it.
HEIGHT, POWER, VIEW, SIZE = 0.5, 100.0, 3.0, 48
MAP_ONLY = dict(samples=1, final_gather_rays=0, global_gather=100)


def lamp_over_floor():
    scene = plane_scene([PointLight("Lamp", np.array([0.0, 0.0, HEIGHT]), np.full(3, POWER))], albedo=0.5,
                        size=20.0, width=SIZE, height=SIZE, view=VIEW)
    p = floor_points(SIZE, SIZE, VIEW)
    r2 = p[..., 0] ** 2 + p[..., 1] ** 2
    radiance = 0.5 / np.pi * POWER * HEIGHT / (4.0 * np.pi * (HEIGHT ** 2 + r2) ** 1.5)
    return scene, radiance


def relative_rmse(image, exact):
    return float(np.sqrt(np.mean((image / exact - 1.0) ** 2)))


def test_the_shrinking_radius_follows_knaus_and_zwicker():
    a = progressive.ALPHA
    assert progressive.shrink(0) == 1.0
    assert progressive.shrink(1) == pytest.approx((1 + a) / 2)
    assert progressive.shrink(3) == pytest.approx((1 + a) / 2 * (2 + a) / 3 * (3 + a) / 4)
    # r_i^2 ~ i^(alpha - 1) for large i: the ratio between passes 1000 and 4000
    assert progressive.shrink(4000) / progressive.shrink(1000) == pytest.approx(4.0 ** (a - 1), rel=0.01)
    s = progressive.pass_settings(Settings(global_gather=100, caustic_gather=60), 3, 0.4)
    ratio = progressive.shrink(3)
    assert (s.global_gather, s.caustic_gather) == (round(100 * ratio), round(60 * ratio))
    assert s.max_radius == pytest.approx(0.4 * np.sqrt(ratio)) and s.pass_index == 3
    assert progressive.pass_settings(Settings(), 0, 0.4) == Settings()


@pytest.mark.slow
def test_passes_converge_where_more_photons_in_one_pass_do_not():
    scene, exact = lamp_over_floor()
    # the schedule's own rate, with photons over the whole floor (aimed at what is seen, the three read
    # 0.138, 0.041 and 0.027: 16 passes gain more, 64 no more)
    plain = dict(MAP_ONLY, importance=False)
    one = render(scene, Settings(passes=1, global_photons=800_000, **plain))
    sixteen = render(scene, Settings(passes=16, global_photons=50_000, **plain))
    many = render(scene, Settings(passes=64, global_photons=50_000, **plain))
    errors = [relative_rmse(out.passes["Photon Map"][..., 0], exact) for out in (one, sixteen, many)]
    # the same 800,000 photons in 16 passes: less than half the error (one map's blur under the lamp and
    # the cells of its precomputed irradiance are what is left of one pass's)
    assert errors[1] < 0.5 * errors[0], errors
    # 4x the passes: at most 0.65x the error (measured 0.59x; 4^(-1/3) = 0.63 is the rate of a bias in r^2
    # balanced against the variance, which this peak, still blurred at 16 passes, outruns)
    assert errors[2] < 0.65 * errors[1], errors
    # under the lamp, where one pass's estimates are blurred low, the mean of 64 is within 1.5%
    centre = (floor_points(SIZE, SIZE, VIEW)[..., :2] ** 2).sum(axis=-1) < 0.25 ** 2
    assert many.passes["Photon Map"][..., 0][centre].mean() == pytest.approx(exact[centre].mean(), rel=0.015)
    assert many.stats.passes == 64 and many.stats.samples_per_pixel == 64
    assert many.stats.maps.global_map.emitted == 64 * 50_000


@pytest.mark.slow
def test_the_white_furnace_at_the_default_settings():
    """albedo 0.8, a point light at the centre of a closed sphere: L = rho P / (4 pi^2 R^2 (1 - rho)).
    Photon paths end by roulette alone (a depth cap of 16 would cut 0.8^17 = 2.3% of the light)."""
    rho, power = 0.8, 100.0
    total = rho * power / (4 * np.pi ** 2 * (1 - rho))
    direct = rho * power / (4 * np.pi ** 2)
    out = render(furnace(rho, power), Settings())
    for name, exact in (("Combined", total), ("Direct", direct), ("Indirect", total - direct)):
        assert out.passes[name][..., 0].mean() == pytest.approx(exact, rel=0.005), name
    # the Photon Map pass reads one map's estimates directly: at one pass about 1% noise over this image
    # (some 2,000 estimates of 100 photons); four passes bring it within 0.5%
    four = render(furnace(rho, power), Settings(passes=4))
    assert four.passes["Photon Map"][..., 0].mean() == pytest.approx(total, rel=0.005)
    assert four.passes["Combined"][..., 0].mean() == pytest.approx(total, rel=0.005)


def test_passes_of_few_photons_per_estimate_read_the_furnace_unbiased():
    """Estimates of 10 photons and fewer (the radius shrinking from there): each pass after the first
    places its irradiance bins by the photons of the pass before (IrradianceCache.build's bins_from). Bins
    placed by the photons they estimate over read this furnace about 2% high at k = 10, and more below."""
    rho, power = 0.8, 100.0
    total = rho * power / (4 * np.pi ** 2 * (1 - rho))
    out = render(furnace(rho, power), Settings(passes=8, global_photons=100_000, global_gather=10, samples=1,
                                               final_gather_rays=0))
    # measured 1.0004 of the closed form (k falls to 5 by the last pass); with each pass's bins placed by its
    # own photons, 1.041
    assert out.passes["Photon Map"][..., 0].mean() == pytest.approx(total, rel=0.015)


@pytest.mark.slow
def test_the_roulette_of_long_photon_paths_keeps_their_light(monkeypatch):
    """From photons.LONG_PATH bounces on photons also go on with probability LONG_PATH_SURVIVAL, their power
    divided by it: unbiased. Set to 2 bounces, in a furnace of albedo 0.9 (paths of 10 bounces on average),
    nearly every photon meets it."""
    from photon_engine.core.photons import tracing as photons
    rho, power = 0.9, 100.0
    total = rho * power / (4 * np.pi ** 2 * (1 - rho))
    monkeypatch.setattr(photons, "LONG_PATH", 2)
    out = render(furnace(rho, power), Settings(passes=4, global_photons=100_000, final_gather_rays=1, samples=4))
    # the maps' irradiance, read directly, within 2%: the weighted photons make each pass noisier (over
    # four seeds the means were 0.994 to 1.011 of the closed form, 1.003 on average); without the division
    # by the survival the light of the second bounce on (81% of it) would be short by 10% and more
    assert out.passes["Photon Map"][..., 0].mean() == pytest.approx(total, rel=0.02)
    # the paths were cut short: 4 x 100,000 photons of 1 + 0.9 + 0.9 x 0.81 + ... bounces, not 10 each
    assert out.stats.maps.global_map.bounces < 4 * 100_000 * 6


def test_each_pass_is_shown_and_a_cancel_keeps_the_passes_done():
    scene, _ = lamp_over_floor()
    settings = Settings(passes=5, global_photons=20_000, **MAP_ONLY)
    shown = []

    def on_pass(passes, done, seconds):
        shown.append((done, {name: image.copy() for name, image in passes.items()}))
        return done < 2

    out = render(scene, settings, on_pass=on_pass)
    assert [done for done, _ in shown] == [1, 2]
    assert out.stats.cancelled and out.stats.passes == 2
    for name in ("Combined", "Photon Map", "Depth"):
        assert np.array_equal(out.passes[name], shown[1][1][name]), name
    # two passes make another image than one
    assert not np.array_equal(shown[0][1]["Photon Map"], shown[1][1]["Photon Map"])
    assert any("cancelled" in line for line in out.log)

    # a cancel from the progress report, in the third pass, also keeps two
    calls = []

    def progress(fraction, message):
        calls.append(message)
        return not message.startswith("Pass 3")

    out = render(scene, settings, progress)
    assert out.stats.cancelled and out.stats.passes == 2
    assert np.array_equal(out.passes["Photon Map"], shown[1][1]["Photon Map"])
    # in the first pass, nothing is kept
    with pytest.raises(Cancelled):
        render(scene, settings, lambda fraction, message: False)


def test_a_time_limit_ends_the_render_at_the_pass_that_would_overrun_it():
    scene, _ = lamp_over_floor()
    settings = Settings(passes=0, time_limit=1.5, global_photons=20_000, **MAP_ONLY)
    out = render(scene, settings)
    passes = out.stats.passes
    assert passes >= 2 and not out.stats.cancelled
    # a pass starts only when the longest so far would end within the limit: the render overruns it by at
    # most its longest pass (and what follows the last pass)
    longest = max(out.stats.seconds_passes)
    assert len(out.stats.seconds_passes) == passes
    assert out.stats.seconds_total <= 1.5 + longest + 0.5
    assert out.stats.seconds_total + longest > 1.5     # and no pass that fitted was left out
    assert any("time limit" in line for line in out.log)
    # whichever comes first: a pass count below what the limit allows ends the render
    assert render(scene, replace(settings, passes=2, time_limit=60.0)).stats.passes == 2


def test_nonsense_progressive_settings_are_named():
    scene, _ = lamp_over_floor()
    for bad, word in ((dict(passes=-1), "passes"), (dict(time_limit=-2.0), "time_limit"),
                      (dict(time_limit=float("nan")), "time_limit"), (dict(passes=10 ** 6), "passes")):
        with pytest.raises(SettingsError, match=word):
            render(scene, Settings(**bad))
    # no pass count and no time limit: one pass, and a warning that says so
    out = render(scene, Settings(passes=0, global_photons=10_000, **MAP_ONLY))
    assert out.stats.passes == 1
    assert any("time limit" in w for w in out.warnings)


def test_photon_passes_are_kept_across_renders_that_move_only_the_camera():
    from photon_engine.core import Camera
    from photon_engine.core.rays.camera import look_at, orthographic
    scene, _ = lamp_over_floor()
    # (without the importance: with it, the photons follow the camera, as the maps' key does)
    settings = Settings(passes=3, global_photons=20_000, importance=False, **MAP_ONLY)
    cache = MapCache()
    first = render(scene, settings, map_cache=cache)
    assert first.stats.maps_source == "traced" and len(cache) == 3
    moved = replace(scene, camera=Camera(look_at((0.3, 0.0, 10.0), (0.3, 0.0, 0.0), up=(0.0, 1.0, 0.0)),
                                         orthographic(VIEW, SIZE, SIZE), SIZE, SIZE, orthographic=True))
    second = render(moved, settings, map_cache=cache)
    assert second.stats.maps_source == "memory"
    fresh = render(moved, settings)
    assert np.array_equal(second.passes["Combined"], fresh.passes["Combined"])

    # a cache too small for every pass keeps a render's first passes, not its last
    small = MapCache(budget=1)
    render(scene, settings, map_cache=small)
    assert len(small) == 1
    again = render(moved, settings, map_cache=small)
    assert again.stats.maps_source == "memory+traced"
    assert np.array_equal(again.passes["Combined"], fresh.passes["Combined"])


def test_a_view_session_renders_progressively_and_keeps_its_photon_passes_when_the_view_moves():
    import threading
    from photon_engine.core import Camera
    from photon_engine.core.rays.camera import look_at, orthographic
    from photon_engine.core.rendering.viewport import ViewSession
    from conftest import as_the_viewport_renders
    scene, _ = lamp_over_floor()
    settings = Settings(global_photons=20_000, **MAP_ONLY)
    ready = threading.Event()
    session = ViewSession(scene, settings, on_image=ready.set, passes=3)
    puts = []
    put = session.cache.put
    session.cache.put = lambda *args, **kwargs: puts.append(args[0]) or put(*args, **kwargs)

    def wait_for(passes):
        deadline = time.perf_counter() + 120.0
        while time.perf_counter() < deadline:
            ready.wait(1.0)
            ready.clear()
            shown = session.image()
            assert session.error is None, session.error
            if shown is not None and shown[1] >= passes:
                return shown
        raise AssertionError(f"no image of {passes} passes")

    try:
        session.show(scene.camera)
        passes, count, _ = wait_for(3)
        # the image of three passes is a render's of three
        assert count == 3 and len(puts) == 3
        three = render(scene, as_the_viewport_renders(settings, 3))
        assert np.array_equal(passes["Combined"], three.passes["Combined"])

        # the view moves: the camera's passes start again, and the three photon passes are read, not traced
        moved = Camera(look_at((0.3, 0.0, 10.0), (0.3, 0.0, 0.0), up=(0.0, 1.0, 0.0)),
                       orthographic(VIEW, SIZE, SIZE), SIZE, SIZE, orthographic=True)
        session.show(moved)
        again, count, _ = wait_for(3)
        assert len(puts) == 3
        fresh = render(replace(scene, camera=moved), as_the_viewport_renders(settings, 3))
        assert np.array_equal(again["Combined"], fresh.passes["Combined"])
        assert not np.array_equal(again["Combined"], passes["Combined"])
    finally:
        session.close(wait=True)


def test_a_view_session_ends_when_its_viewport_is_gone():
    from photon_engine.core.rendering.viewport import ViewSession
    scene, _ = lamp_over_floor()
    shown = [True]
    session = ViewSession(scene, Settings(global_photons=10_000, **MAP_ONLY), alive=lambda: shown[0])
    shown[0] = False
    session._thread.join(10.0)
    assert not session._thread.is_alive()
