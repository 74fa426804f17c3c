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
from photon_engine.core.maps.map_cache import MapCache
from scenes import block_means, cornell_box, plane_scene, window_room


def _prepared(scene):
    scene, _ = validate(scene)
    geometry = Geometry(scene.positions, scene.triangles, scene.corner_normals)
    return scene, geometry, build_lights(scene, geometry)


@pytest.fixture(scope="module")
def room():
    prepare_kernels()
    return _prepared(window_room(64, 64))


def _in_frame(camera, points):
    """(n,) whether points (3, n) lie in front of the camera and inside its image: their clip-space position
    (the camera's projection of its view of them) within the unit square."""
    view = np.linalg.inv(camera.to_world) @ np.vstack([points, np.ones(points.shape[1])])
    clip = camera.projection @ view
    with np.errstate(divide="ignore", invalid="ignore"):
        inside = np.all(np.abs(clip[:2] / clip[3]) <= 1.0, axis=0)
    return (view[2] < 0.0) & inside


def _clear(geometry, a, b, lift_a, lift_b):
    """(n,) whether nothing lies between points a and b (3, n), each lifted 1 mm along its lift (3, n) (a unit
    normal; zeros for a point in the air, the camera's eye)."""
    a = a + 1e-3 * lift_a
    b = b + 1e-3 * lift_b
    gap = b - a
    length = np.linalg.norm(gap, axis=0)
    blocked = geometry.occluded(a.astype(np.float32), (gap / length).astype(np.float32),
                                (length * (1.0 - 1e-4)).astype(np.float32))
    return ~blocked


def _seen_from_camera(camera, geometry, points, normals):
    """(n,) whether the camera sees the surface points (3, n) with unit normals (3, n): in its frame, on the
    side facing its eye, and no surface on the way from the eye to them."""
    eye = np.repeat(camera.to_world[:3, 3:4], points.shape[1], axis=1)
    out = _in_frame(camera, points) & ((normals * (eye - points)).sum(axis=0) > 0.0)
    at = np.flatnonzero(out)
    out[at] = _clear(geometry, eye[:, at], points[:, at], np.zeros((3, len(at))), normals[:, at])
    return out


def _camera_points(camera, geometry, count, rng):
    """Surface points (3, k) and their normals facing the camera, where `count` rays from the eye through
    random points of the image (through the inverse of the camera's projection) first meet a surface."""
    ndc = np.vstack([rng.uniform(-1.0, 1.0, (2, count)), np.ones((2, count))])
    far = np.linalg.inv(camera.projection) @ ndc
    d = camera.to_world[:3, :3] @ (far[:3] / far[3])
    d /= np.linalg.norm(d, axis=0)
    eye = np.repeat(camera.to_world[:3, 3:4], count, axis=1)
    hits = geometry.intersect(eye.astype(np.float32), d.astype(np.float32))
    at = np.flatnonzero(hits.hit)
    surface = geometry.surface(hits.prim[at], hits.u[at], hits.v[at], d[:, at].astype(np.float32))
    normals = np.where((surface.ns * d[:, at]).sum(axis=0) > 0.0, -surface.ns, surface.ns)
    return surface.points.astype(np.float64), normals.astype(np.float64)


def _reached_from(geometry, points, normals, seen, seen_normals):
    """(n,) whether a straight ray from one of the surface points the camera sees (seen, seen_normals (3, m))
    reaches the surface points (3, n): it leaves the seen point's surface above it, meets the point's side
    that faces it, and nothing lies between."""
    out = np.zeros(points.shape[1], bool)
    for j in range(seen.shape[1]):
        gap = points - seen[:, j:j + 1]
        at = np.flatnonzero(~out & ((seen_normals[:, j:j + 1] * gap).sum(axis=0) > 0.0)
                            & ((normals * gap).sum(axis=0) < 0.0))
        if len(at):
            k = len(at)
            out[at] = _clear(geometry, np.repeat(seen[:, j:j + 1], k, axis=1), points[:, at],
                             np.repeat(seen_normals[:, j:j + 1], k, axis=1), normals[:, at])
    return out


def test_four_fifths_of_the_window_rooms_photons_are_stored_on_surfaces_seen_or_gathered(room):
    """Judged by rays alone, not by the importance's marks: a photon is seen when a ray from the camera's
    eye reaches it, and gathered when one from a surface point the camera sees (256 of them, the final
    gather's first bounce) does."""
    scene, geometry, lights = room
    settings = Settings(global_photons=60_000)
    rng = np.random.default_rng(5)
    seen, seen_normals = _camera_points(scene.camera, geometry, 1024, rng)
    seen, seen_normals = seen[:, :256], seen_normals[:, :256]
    marks = importance.build(scene, geometry, settings)
    settings = replace(settings, max_radius=marks.radius)
    shares = {}
    for on in (True, False):
        focus = aiming.focus(scene, geometry, lights, settings, marks) if on else None
        traced = photons.trace_maps(scene, geometry, lights, settings, focus=focus)
        global_map = traced.maps.global_map
        at = rng.choice(len(global_map), 4000, replace=False)
        points = global_map.position[:, at].astype(np.float64)
        normals = global_map.normal[:, at].astype(np.float64)
        normals /= np.linalg.norm(normals, axis=0)
        direct = _seen_from_camera(scene.camera, geometry, points, normals)
        shares[on] = direct.mean(), (direct | _reached_from(geometry, points, normals, seen, seen_normals)).mean()
        if on:
            stats = traced.stats.global_map
            assert stats.seen >= 0.8 * stats.stored
            assert stats.emitted == 60_000
            assert "where seen" in traced.notes[0]
    # measured (seen, seen or gathered): (0.28, 0.89) with the importance, (0.027, 0.24) without (the sun's
    # photons then land on the roof, the walls' outsides and the ground far from the window)
    assert shares[True][0] >= 0.2 and shares[True][1] >= 0.8
    assert shares[False][0] < 0.05 and shares[False][1] < 0.4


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


# --- Renders with the importance against renders without, where lights are aimed and photons tested ---------
# Each setting is rendered at every seed of SEEDS, and a pass's luminance averaged over blocks of BLOCK x BLOCK
# pixels. A block's noise is the spread of its means over the seeds: each setting's variance there taken as
# its mean squared times its relative variance pooled over the image's blocks (4 blocks x 3 degrees of freedom
# a setting, where one block's 3 alone would give z a tail too heavy to judge by), over len(SEEDS). Two
# settings agree when every block's difference lies within Z_TOL standard errors of it. Measured: the largest
# |z| of any block was 1.2 in each test with seeds 1-4, and 2.1 with seeds 5-8 and 9-12 (the window room, on
# against off); the defects each test names made it 6.3 to 8.9.
SEEDS = (1, 2, 3, 4)
Z_TOL = 5.0


def _block_means(scene, settings, names, block, map_cache=None):
    """({name: (len(SEEDS), blocks) luminance block means of that pass}, the first seed's RenderResult) of
    renders of scene with settings at each of SEEDS."""
    means, first = {name: [] for name in names}, None
    for seed in SEEDS:
        out = render(scene, replace(settings, seed=seed), map_cache=map_cache)
        first = first or out
        for name in names:
            luminance = out.passes[name][..., :3].mean(axis=-1, keepdims=True)
            means[name].append(block_means(luminance, block)[..., 0].ravel())
    return {name: np.array(m, np.float64) for name, m in means.items()}, first


def _z_scores(a, b):
    """(blocks,) z of the seeds' mean of a less theirs of b ((seeds, blocks) each): see SEEDS."""
    mean_a, mean_b = a.mean(axis=0), b.mean(axis=0)
    relative_a = np.mean(a.var(axis=0, ddof=1) / mean_a ** 2)
    relative_b = np.mean(b.var(axis=0, ddof=1) / mean_b ** 2)
    error = np.sqrt((relative_a * mean_a ** 2) / len(a) + (relative_b * mean_b ** 2) / len(b))
    return (mean_a - mean_b) / error


def _assert_alike(a, b, names):
    for name in names:
        z = _z_scores(a[name], b[name])
        assert np.all(np.abs(z) <= Z_TOL), f"{name}: z of the blocks' differences {np.round(z, 1)}"


def _aimed_and_tested(out, lights):
    """Assert that a render's lights were aimed and that photons landing unmarked were left out."""
    assert any(line.startswith("importance:") for line in out.log)
    assert any(f"{lights} of {lights} light(s) aim at what is seen" in line for line in out.log), out.log
    maps = out.stats.maps.global_map
    assert maps.seen < maps.stored < maps.landed


# The window room as the tests below render it: 200,000 photons with the importance, and four times as many
# without. Without, a quarter of the photons stored lie where the camera or its gather sees (the test above),
# and the room's sparse map reads low where an estimate finds few photons: the estimate's bias, which more
# photons take away (Indirect's mean over seeds 1-4, at two samples and two passes: 0.0164 at 50,000 photons,
# 0.0182 at 200,000, 0.0198 at 800,000; with the importance 0.0202 at 50,000, 0.0197 at 200,000).
# The search radius is fixed, so that both read their maps alike.
ROOM_SETTINGS = Settings(global_photons=200_000, caustic_photons=0, samples=1, final_gather_rays=2, max_radius=0.25)
ROOM_PASSES = ("Indirect", "Photon Map")


@pytest.fixture(scope="module")
def room_still():
    """The window room at 32 x 32 pixels, and its ROOM_PASSES' block means (16 pixels a side) at ROOM_SETTINGS
    with the importance: (scene, means, the first seed's RenderResult)."""
    scene = window_room(32, 32)
    return (scene,) + _block_means(scene, ROOM_SETTINGS, ROOM_PASSES, 16)


def test_in_the_window_room_the_importance_renders_as_without_it_in_expectation(room_still):
    """The sun and the sky are aimed through the window, and photons landing where nothing reads them are
    mostly left out; without, they cover the roof and the ground. Every block of the passes that read the
    global map agrees within Z_TOL standard errors. (Photons on the floor left out without re-weighting, in
    Focus.storing: |z| up to 6.5.)"""
    scene, on, first = room_still
    _aimed_and_tested(first, 2)
    off, first = _block_means(scene, replace(ROOM_SETTINGS, global_photons=800_000, importance=False),
                              ROOM_PASSES, 16)
    assert not any(line.startswith(("importance:", "aiming:")) for line in first.log)
    _assert_alike(on, off, ROOM_PASSES)


def test_a_lamp_aimed_at_the_floor_it_lights_renders_as_unaimed_in_expectation():
    """A point lamp a metre over a floor 40 m wide, of which the camera sees 4 m across: aimed, nearly all its
    photons land where seen; unaimed, half go up into the void, and three in ten land in view. The photon map
    read directly agrees within Z_TOL standard errors.
    (The aimed photons weighed as if the learned cells drew them all, the defensive share's 1 - eps left out of
    the mixture's density in PointAim.emit: |z| up to 8.9.)"""
    from photon_engine.core import PointLight
    lamp = PointLight("Lamp", np.array([0.0, 0.0, 1.0]), np.full(3, 20.0))
    scene = plane_scene([lamp], size=40.0, width=24, height=24, view=4.0)
    settings = Settings(global_photons=50_000, caustic_photons=0, samples=1, final_gather_rays=0, max_radius=0.25)
    on, first = _block_means(scene, settings, ("Photon Map",), 12)
    assert any("1 of 1 light(s) aim at what is seen" in line for line in first.log), first.log
    maps = first.stats.maps.global_map
    assert maps.landed >= 0.9 * maps.emitted and maps.seen >= 0.9 * maps.landed
    off, _ = _block_means(scene, replace(settings, global_photons=200_000, importance=False), ("Photon Map",), 12)
    _assert_alike(on, off, ("Photon Map",))


def test_a_still_of_the_window_room_renders_as_the_same_frame_of_its_animation(room_still):
    """Two frames of a camera move through the window room: their importance covers both views, so the second
    frame reads the first's maps from the cache, and a still of the first frame (its own importance, one view)
    renders the same image in expectation: every block within Z_TOL standard errors. (The animation's marks
    made from its second frame alone, and photons kept elsewhere not re-weighted: |z| up to 6.3.)"""
    base, still, _ = room_still
    a = base.camera
    b = Camera(look_at((1.5, -2.0, 1.4), (-1.0, 1.0, 0.8)), a.projection, a.width, a.height)
    cache = MapCache()
    frame, first = _block_means(replace(base, views=(a, b)), ROOM_SETTINGS, ROOM_PASSES, 16, map_cache=cache)
    _aimed_and_tested(first, 2)
    assert first.stats.maps_source == "traced"
    assert any(line.startswith("importance:") and "from 2 view(s)" in line for line in first.log)
    second = render(replace(base, camera=b, views=(a, b)), replace(ROOM_SETTINGS, seed=SEEDS[0]), map_cache=cache)
    assert second.stats.maps_source == "memory"
    first = render(base, replace(ROOM_SETTINGS, seed=SEEDS[0]), map_cache=cache)
    assert first.stats.maps_source == "traced"       # another importance: other maps
    assert any(line.startswith("importance:") and "from 1 view(s)" in line for line in first.log)
    _assert_alike(frame, still, ROOM_PASSES)


def test_the_importance_is_the_same_for_a_seed_and_follows_the_camera():
    scene, geometry, _ = _prepared(cornell_box(width=16, height=16))
    settings = Settings()
    one = importance.build(scene, geometry, settings, paths=1 << 14)
    again = importance.build(scene, geometry, settings, paths=1 << 14)
    assert one.digest() == again.digest()
    other = replace(scene.camera, to_world=look_at((0.5, -3.0, 1.5), (-0.5, 0.5, 0.2)))
    moved = importance.build(scene, geometry, settings, views=[other], paths=1 << 14)
    assert moved.digest() != one.digest()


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
