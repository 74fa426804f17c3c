"""Photons where they are seen (core/importance.py, core/aiming.py): what the camera paths mark, what is
stored, and renders that stay as bright as without."""

from dataclasses import replace

import numpy as np
import pytest

from photon_engine.core import Camera, Settings, prepare_kernels, render
from photon_engine.core.photons import aiming
from photon_engine.core.photons import importance
from photon_engine.core.rendering.seen import where_seen
from photon_engine.core.photons import tracing as photons
from photon_engine.core.rays.camera import look_at
from photon_engine.core.rays.geometry import Geometry
from photon_engine.core.lights.build import build_lights
from photon_engine.core.scene.records import validate
from photon_engine.core.rays import sampling
from photon_engine.core.maps.map_cache import MapCache
from scenes import cornell_box, window_room


def _prepared(scene):
    scene, _ = validate(scene)
    geometry = Geometry(scene.positions, scene.triangles, scene.corner_normals)
    return scene, geometry, build_lights(scene, geometry)


@pytest.fixture(scope="module")
def room():
    prepare_kernels()
    return _prepared(window_room(64, 64))


def _brute_force_views(scene, geometry, pixels=96, gathers=8, seed=123):
    """Points (3, k) and normals of what the camera sees and what cosine rays from there land on, found with
    plain ray casts (no importance code): a fine raster, every hit, `gathers` rays from each (the room is
    diffuse: no specular chains to follow)."""
    from photon_engine.core.rays.camera import RayGenerator
    rng = np.random.default_rng(seed)
    cam = scene.camera
    gen = RayGenerator(cam)
    x = (rng.random(pixels * pixels) * cam.width).astype(np.float32)
    y = (rng.random(pixels * pixels) * cam.height).astype(np.float32)
    rays = gen.rays(x, y)
    hits = geometry.intersect(rays.origins.astype(np.float32), rays.directions.astype(np.float32))
    at = np.flatnonzero(hits.hit)
    surface = geometry.surface(hits.prim[at], hits.u[at], hits.v[at], rays.directions[:, at].astype(np.float32))
    # the side the camera sees
    ns = np.where((surface.ns * rays.directions[:, at]).sum(axis=0) > 0.0, -surface.ns, surface.ns)
    points = [surface.points]
    normals = [ns]
    prim = np.repeat(hits.prim[at], gathers)
    p = np.repeat(surface.points, gathers, axis=1)
    n = np.repeat(ns, gathers, axis=1)
    u = rng.random((2, p.shape[1]))
    d = sampling.to_world(sampling.cosine_hemisphere(u[0], u[1]), n).astype(np.float32)
    second = geometry.intersect(geometry.offset_origins(p.astype(np.float32), prim, d), d)
    on = np.flatnonzero(second.hit)
    s2 = geometry.surface(second.prim[on], second.u[on], second.v[on], d[:, on])
    points.append(s2.points)
    normals.append(np.where((s2.ns * d[:, on]).sum(axis=0) > 0.0, -s2.ns, s2.ns))
    return np.concatenate(points, axis=1), np.concatenate(normals, axis=1)


def _share_on_seen_surfaces(photon_map, seen_points, seen_normals, cell, lo, shape):
    """The share of the map's photons that lie on surfaces seen or gathered: within a cell (a search radius)
    of one of the brute force's points, on a side that faces like theirs (the same normal bin)."""
    bits = importance.widen(importance.mark(seen_points, seen_normals, lo, cell, shape), 1)
    found = importance.Importance(lo, cell, shape, bits, bits)
    return float(found.test(photon_map.position.astype(np.float32), photon_map.normal.astype(np.float32)).mean())


def test_four_fifths_of_the_window_rooms_photons_are_stored_on_surfaces_seen_or_gathered(room):
    scene, geometry, lights = room
    settings = Settings(global_photons=60_000)
    # 512^2 camera rays and 4 cosine rays from each of their hits: ten times the importance's paths
    seen_points, seen_normals = _brute_force_views(scene, geometry, pixels=512, gathers=4)
    marks = importance.build(scene, geometry, settings)
    settings = replace(settings, max_radius=marks.radius)
    shares = {}
    for on in (True, False):
        focus = aiming.focus(scene, geometry, lights, settings, marks) if on else None
        traced = photons.trace_maps(scene, geometry, lights, settings, focus=focus)
        shares[on] = _share_on_seen_surfaces(traced.maps.global_map, seen_points, seen_normals, marks.cell, marks.lo,
                                             marks.shape)
        if on:
            stats = traced.stats.global_map
            assert stats.seen >= 0.8 * stats.stored
            assert stats.emitted == 60_000
            assert "where seen" in traced.notes[0]
    # measured: 0.90 with the importance, 0.22 without (the sun's photons then land on the roof, the walls'
    # outsides and the ground far from the window)
    assert shares[True] >= 0.8
    assert shares[False] < 0.4


def test_the_back_of_a_wall_is_not_seen_for_its_front_nor_is_the_roof(room):
    scene, geometry, _ = room
    marks = importance.build(scene, geometry, Settings())

    def at(point, normal):
        # a point of the room's own coordinates, in the scene's (rebased: shifted by -origin)
        return (np.array(point, np.float64)[:, None] - scene.origin[:, None]).astype(np.float32), \
            np.array(normal, np.float32)[:, None]
    # the inside of the back wall (x = -2, facing +x), under the window's sun patch, and its outside (x = -2.2;
    # away from the sofa, whose back, facing the same way, stands 5 cm from the wall)
    inside = at((-2.0, -1.0, 1.0), (1.0, 0.0, 0.0))
    outside = at((-2.2, 1.0, 1.5), (-1.0, 0.0, 0.0))
    roof = at((0.0, 0.0, 2.9), (0.0, 0.0, 1.0))
    floor = at((-0.8, -1.0, 0.0), (0.0, 0.0, 1.0))
    assert marks.test(*inside, caustic=True)[0] and marks.test(*floor, caustic=True)[0]
    assert not marks.test(*outside)[0]
    assert not marks.test(*roof)[0]
    # the ground outside the window is not seen from the room, but the final gather reaches it
    ground = at((4.0, 0.5, -0.2), (0.0, 0.0, 1.0))
    assert marks.test(*ground)[0] and not marks.test(*ground, caustic=True)[0]


def test_photons_where_nothing_is_marked_are_kept_now_and_then_at_the_power_of_those_left_out():
    # a grid with no marks at all: every photon lands "elsewhere"
    lo, cell, shape = np.zeros(3), 1.0, (4, 4, 4)
    empty = np.zeros(shape, np.uint64)
    focus = aiming.Focus(importance.Importance(lo, cell, shape, empty, empty), [], [], [])
    store = focus.storing()
    n = 200_000
    points = np.full((3, n), 1.5, np.float32)
    normals = np.tile(np.array([[0.0], [0.0], [1.0]], np.float32), n)
    factor = store(points, normals, np.random.default_rng(0))
    assert set(np.unique(factor)) == {0.0, np.float32(1.0 / aiming.STORE_ELSEWHERE)}
    assert factor.mean() == pytest.approx(1.0, rel=0.03)      # in expectation all the power is stored


def test_an_animations_frames_share_one_set_of_maps_and_a_still_reads_as_bright():
    """Two frames of a camera move over the Cornell box: their importance covers both, so the second frame
    reads the first's maps from the cache, and a still of the first frame (its own importance) renders the
    same image in expectation."""
    base = cornell_box(width=24, height=24)
    a = base.camera
    b = Camera(look_at((0.6, -3.5, 1.3), (0.3, 0.0, 0.8)), a.projection, a.width, a.height)
    settings = Settings(global_photons=40_000, samples=4, final_gather_rays=2)
    cache = MapCache()
    frame_a = render(replace(base, views=(a, b)), settings, map_cache=cache)
    frame_b = render(replace(base, camera=b, views=(a, b)), settings, map_cache=cache)
    assert frame_a.stats.maps_source == "traced"
    assert frame_b.stats.maps_source == "memory"
    still = render(base, settings, map_cache=cache)
    assert still.stats.maps_source == "traced"       # another importance: other maps
    for name in ("Indirect", "Combined"):
        x = frame_a.passes[name][..., :3].mean()
        y = still.passes[name][..., :3].mean()
        assert x == pytest.approx(y, rel=0.03), name


def test_the_importance_is_the_same_for_a_seed_and_follows_the_camera():
    scene, geometry, _ = _prepared(cornell_box(width=16, height=16))
    settings = Settings()
    one = importance.build(scene, geometry, settings, paths=1 << 14)
    again = importance.build(scene, geometry, settings, paths=1 << 14)
    assert one.digest() == again.digest()
    other = replace(scene.camera, to_world=look_at((0.5, -3.0, 1.5), (-0.5, 0.5, 0.2)))
    moved = importance.build(scene, geometry, settings, views=[other], paths=1 << 14)
    assert moved.digest() != one.digest()


def test_with_the_importance_on_the_box_renders_as_bright_as_with_it_off():
    """The Cornell box, where every photon lands where it is seen: on and off agree in every term."""
    scene = cornell_box(width=24, height=24)
    out = {on: render(scene, Settings(global_photons=100_000, samples=4, importance=on, passes=4)) for on in (True, False)}
    for name in ("Indirect", "Photon Map", "Combined"):
        x = out[True].passes[name][..., :3].mean()
        y = out[False].passes[name][..., :3].mean()
        assert x == pytest.approx(y, rel=0.02), name
    assert any(line.startswith("importance:") for line in out[True].log)
    assert not any(line.startswith("importance:") for line in out[False].log)


def test_the_pilot_shares_the_photons_by_the_light_each_light_sends_to_what_is_seen(room):
    """A second sun shining from below the ground lights nothing that is seen: it keeps only the least
    share, where sharing by power would give it half the photons."""
    from photon_engine.core import SunLight
    from photon_engine.core.lights.sun import Sun
    scene, geometry, lights = room
    under = Sun(SunLight("Under", np.array([0.0, 0.0, 1.0]), np.full(3, 5.0), 0.01))
    under.preprocess(lights[0].scene_sphere)
    both = lights + [under]
    marks = importance.build(scene, geometry, Settings(), paths=1 << 15)
    focus = aiming.focus(scene, geometry, both, Settings(), marks)
    weights = np.array(focus.weights) / np.sum(focus.weights)
    assert focus.seen_flux[-1] == 0.0
    assert weights[-1] < 0.05
    assert focus.aims[0].learned is not None and focus.aims[-1].learned is None


def _lamp_in_a_ball(with_sun=False, mirror=False):
    """A point light inside a closed white ball, seen from within; with a sun outside it, or a mirror ball
    inside it too (something to focus light)."""
    from photon_engine.core import PointLight, SceneBuilder, SunLight
    from scenes import icosphere
    b = SceneBuilder()
    v, f = icosphere(1.0, subdivisions=3)
    b.add_mesh("Ball", v, f[:, ::-1], material=b.material("white", diffuse=(0.8,) * 3))
    if mirror:
        v, f = icosphere(0.2, center=(0.0, 0.4, -0.3), subdivisions=2)
        b.add_mesh("Mirror", v, f, material=b.material("mirror", diffuse=(0.0,) * 3, specular=(0.9,) * 3))
    inside = Camera(look_at((0.0, -0.5, 0.0), (0.0, 1.0, 0.0)), cornell_box(width=16, height=16).camera.projection,
                    16, 16)
    lamp = PointLight("Lamp", np.zeros(3), np.full(3, 10.0))
    sun = SunLight("Sun", np.array([0.0, 0.0, -1.0]), np.full(3, 1.0), 0.01)
    return _prepared(b.build(camera=inside, lights=[lamp, sun] if with_sun else [lamp]))


def test_a_light_that_lands_where_seen_nearly_all_traces_only_its_check_and_is_neither_aimed_nor_tested():
    # the Cornell box's one area light cannot aim: its check says whether the global map need be tested
    scene, geometry, lights = _prepared(cornell_box(width=16, height=16))
    check = aiming.check_count(lights)
    marks = importance.build(scene, geometry, Settings())
    focus = aiming.focus(scene, geometry, lights, Settings(), marks)
    assert focus.pilot_photons == check and focus.aims == [None]
    assert focus.global_everywhere and focus.storing() is None
    # a point light inside a closed ball seen from within: every photon lands where it is read, and its
    # check alone is traced, without aiming the light
    for with_sun in (False, True):
        scene, geometry, lights = _lamp_in_a_ball(with_sun)
        marks = importance.build(scene, geometry, Settings())
        focus = aiming.focus(scene, geometry, lights, Settings(), marks)
        assert focus.aims[0] is None
        # (the sun outside the ball lands nowhere seen: its pilot runs after its check, and it stays
        # unaimed, unlearned)
        assert focus.pilot_photons == (2 * check + aiming.PILOT_PHOTONS if with_sun else check)
        assert focus.seen_flux[0] > 0.0 and (not with_sun or focus.seen_flux[1] == 0.0)
        # the lamp alone lands where seen nearly all: the global map keeps every photon, untested (the
        # caustic map is still tested); with the sun, whose photons land outside, the global map is tested
        assert focus.global_everywhere is not with_sun
        assert (focus.storing() is None) is not with_sun
        assert focus.storing(caustic=True) is not None


def test_a_first_look_of_a_few_camera_paths_is_the_importance_where_every_light_lands_where_seen(room):
    """The lamp alone in the ball needs only the first look; the full count of camera paths marks the scene
    when a light lands elsewhere (the sun outside the ball, the window room's sun and sky), when the caustic
    map is traced (it is stored only where seen, whatever the lights), or when the global map is not."""
    def paths(prepared, settings=Settings()):
        scene, geometry, lights = prepared
        seen = where_seen(scene, geometry, lights, settings)
        assert seen.seconds_importance > 0.0
        return seen.importance.paths, seen.checked
    full = importance.path_count([room[0].camera])
    assert full > importance.FIRST_PATHS
    first, checked = paths(_lamp_in_a_ball())
    assert first == importance.FIRST_PATHS and checked.photons == aiming.check_count([None])
    assert paths(_lamp_in_a_ball(with_sun=True))[0] == full
    assert paths(_lamp_in_a_ball(mirror=True))[0] == full
    # with no caustic photons the mirror ball focuses nothing that is traced, and the lamp is all there is
    assert paths(_lamp_in_a_ball(mirror=True), Settings(caustic_photons=0))[0] == importance.FIRST_PATHS
    assert paths(room)[0] == full
    only_caustics, checked = paths(_lamp_in_a_ball(mirror=True), Settings(global_photons=0))
    assert only_caustics == full and checked is None
    # the first look's render: every photon of the lamp stored, untested, and the log says how it was marked
    scene, geometry, lights = _lamp_in_a_ball()
    out = render(scene, Settings(global_photons=20_000, samples=1))
    assert out.stats.maps.global_map.stored == out.stats.maps.global_map.landed == out.stats.maps.global_map.seen
    assert any(line.startswith(f"importance: {importance.FIRST_PATHS:,} camera paths") for line in out.log)
