"""Depth of field: the aperture's shape, lens rays against the thin lens's geometry, and renders with a lens."""

from dataclasses import replace

import numpy as np
import pytest

from photon_engine.core import Camera, SceneBuilder, Settings, render
from photon_engine.core.rays.camera import RayGenerator, aperture_points, look_at, orthographic, perspective
from photon_engine.core.scene.records import validate
from scenes import quad


def uniform(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.random(n), rng.random(n)


def test_a_round_aperture_is_the_unit_disk_uniformly():
    x, y = aperture_points(*uniform(400_000), 0, 0.0)
    r2 = x * x + y * y
    assert r2.max() <= 1.0 + 1e-12
    # uniform on the disk: r^2 is uniform on [0, 1], the angle uniform on the circle
    assert np.histogram(r2, bins=10, range=(0, 1))[0] / len(r2) == pytest.approx(np.full(10, 0.1), abs=0.003)
    angle = np.arctan2(y, x)
    assert np.histogram(angle, bins=12, range=(-np.pi, np.pi))[0] / len(r2) == pytest.approx(np.full(12, 1 / 12),
                                                                                              abs=0.003)


@pytest.mark.parametrize("blades, rotation", [(3, 0.0), (5, 0.4), (6, -1.0), (9, 2.5)])
def test_a_bladed_aperture_is_its_regular_polygon_uniformly(blades, rotation):
    x, y = aperture_points(*uniform(400_000, blades), blades, rotation)
    # the corners on the unit circle at rotation + (2k + 1) pi / blades (as Blender's blades turn)
    corners = rotation + (2 * np.arange(blades) + 1) * np.pi / blades
    apothem = np.cos(np.pi / blades)
    # inside every edge: the edge between corners k and k + 1 faces the angle rotation + 2 pi (k + 1) / blades
    for k in range(blades):
        facing = rotation + 2.0 * np.pi * (k + 1) / blades
        assert np.max(x * np.cos(facing) + y * np.sin(facing)) <= apothem + 1e-9
        # and the polygon reaches each corner
        c = np.array([np.cos(corners[k]), np.sin(corners[k])])
        assert np.min(np.hypot(x - c[0], y - c[1])) < 0.01
    # uniform: a concentric polygon of scale s holds s^2 of the points, and the centre of mass is the middle
    reach = np.max([x * np.cos(rotation + 2 * np.pi * (k + 1) / blades) + y * np.sin(rotation + 2 * np.pi * (k + 1) / blades)
                    for k in range(blades)], axis=0) / apothem
    for s in (0.3, 0.6, 0.9):
        assert np.mean(reach <= s) == pytest.approx(s * s, abs=0.004)
    assert abs(x.mean()) < 0.003 and abs(y.mean()) < 0.003


def lens_camera(ortho=False, **lens):
    to_world = look_at((0.3, -5.0, 1.0), (0.0, 0.0, 0.5))
    projection = orthographic(4.0, 40, 30) if ortho else perspective(np.radians(50.0), 40, 30)
    return Camera(to_world, projection, 40, 30, orthographic=ortho, **lens)


@pytest.mark.parametrize("ortho", [False, True])
def test_rays_through_a_lens_meet_where_the_pinhole_ray_crosses_the_plane_in_focus(ortho):
    focus = 4.2
    lens = dict(aperture=0.3, focus_distance=focus, blades=6, blade_rotation=0.2, aperture_ratio=1.5)
    gen = RayGenerator(lens_camera(ortho, **lens))
    pinhole = RayGenerator(lens_camera(ortho))
    n = 2000
    x, y = np.full(n, 13.3), np.full(n, 21.7)
    u = np.stack(uniform(n, 3))
    rays = gen.rays(x, y, u)
    plain = pinhole.rays(x[:1], y[:1])
    forward, position = gen.forward, gen.position
    right, up = gen.right, gen.up

    def on_plane(o, d, depth):
        # where rays (o, d) cross the plane `depth` along the view axis from the camera
        t = (depth - (o - position[:, None]).T @ forward) / (d.T @ forward)
        return o + d * t

    target = on_plane(plain.origins, plain.directions, focus)[:, 0]
    assert np.allclose(on_plane(rays.origins, rays.directions, focus), target[:, None], atol=1e-9)
    # they start on the near clip plane, as the pinhole ray does, and end on the far one
    near = (plain.origins[:, 0] - position) @ forward
    assert np.allclose((rays.origins - position[:, None]).T @ forward, near, atol=1e-9)
    far = (plain.origins[:, 0] + plain.directions[:, 0] * plain.tmax[0] - position) @ forward
    assert np.allclose((rays.origins + rays.directions * rays.tmax - position[:, None]).T @ forward, far, atol=1e-6)
    # and from the aperture: the lens plane's points are within the 6-bladed polygon, 1.5 times as high as wide
    centre = position if not ortho else on_plane(plain.origins, plain.directions, 0.0)[:, 0]
    at_lens = on_plane(rays.origins, rays.directions, 0.0) - centre[:, None]
    bx, by = right @ at_lens / (0.3 / 1.5), up @ at_lens / 0.3
    expected = aperture_points(u[0], u[1], 6, 0.2)
    assert np.allclose(bx, expected[0], atol=1e-7) and np.allclose(by, expected[1], atol=1e-7)


def test_without_a_lens_the_rays_are_the_pinhole_rays():
    gen = RayGenerator(lens_camera(aperture=0.0, focus_distance=3.0))
    x, y = np.array([1.5, 20.0]), np.array([3.0, 10.0])
    a, b = gen.rays(x, y), gen.rays(x, y, np.stack(uniform(2)))
    assert not gen.has_lens
    assert np.array_equal(a.origins, b.origins) and np.array_equal(a.directions, b.directions)


def test_a_lens_focused_nowhere_is_left_out_with_a_warning():
    b = SceneBuilder()
    b.add_mesh("Floor", *quad(2.0), material=b.material("floor", diffuse=(0.5,) * 3))
    for bad in (dict(focus_distance=0.0), dict(focus_distance=-1.0), dict(focus_distance=np.nan)):
        camera = lens_camera(aperture=0.1, **bad)
        scene, warnings = validate(b.build(camera=camera))
        assert scene.camera.aperture == 0.0
        assert any("depth of field" in w for w in warnings), warnings
    scene, warnings = validate(b.build(camera=lens_camera(aperture=0.1, focus_distance=2.0, blades=2,
                                                          aperture_ratio=-1.0)))
    assert scene.camera.aperture == 0.1 and scene.camera.blades == 0 and scene.camera.aperture_ratio == 1.0
    assert any("aperture ratio" in w for w in warnings)


def glowing_plane_scene(**lens):
    """A camera looking straight down at an emitting square (radiance 2) on a black floor; nothing else."""
    b = SceneBuilder()
    b.add_mesh("Floor", *quad(20.0), material=b.material("floor", diffuse=(0.0,) * 3))
    b.add_mesh("Glow", *quad(1.0, z=0.01), material=b.material("glow", diffuse=(0.0,) * 3, emission=(2.0,) * 3))
    to_world = look_at((0.0, 0.0, 6.0), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))
    camera = Camera(to_world, perspective(np.radians(40.0), 48, 48), 48, 48, **lens)
    return b.build(camera=camera, rebase=False)


def test_a_lens_blurs_an_edge_off_focus_by_its_circle_of_confusion_and_keeps_the_light():
    settings = Settings(global_photons=1000, caustic_photons=0, final_gather_rays=0, samples=256,
                        filter_width=0.0)
    sharp = render(glowing_plane_scene(), settings).passes["Emission"][..., 0]
    aperture, focus = 0.25, 3.0
    blurred = render(glowing_plane_scene(aperture=aperture, focus_distance=focus), settings).passes["Emission"][..., 0]
    # the same light reaches the image (the square is well inside the frame)
    assert blurred.sum() == pytest.approx(sharp.sum(), rel=0.01)
    # Along the middle row, a point of the square's plane (distance 5.99 along the axis) at lateral offset X
    # is seen by the lens points L with X = P (z / f) + L (1 - z / f), P on the plane in focus; so a pixel
    # whose pinhole ray crosses that plane at X0 sees the square (|X| < 1) over the share of the disk of
    # radius a (1 - z / f) = a (z / f - 1) between the lines that give X = -1 and X = 1.
    z = 6.0 - 0.01
    spread = aperture * (z / focus - 1.0)
    row = 24
    px = (np.arange(48) + 0.5) / 48 * 2 - 1                 # ndc of the pixel centres
    x0 = px * np.tan(np.radians(20.0)) * z                  # where the pinhole ray meets the square's plane

    def disk_share_beyond(t):
        t = np.clip(t, -1.0, 1.0)
        return (np.arccos(t) - t * np.sqrt(1.0 - t * t)) / np.pi

    # the lens points' x (in the disk's radius) for which the ray meets |X| < 1
    expected = disk_share_beyond((x0 - 1.0) / spread) - disk_share_beyond((x0 + 1.0) / spread)
    seen = blurred[row] / 2.0
    # (0.008 measured; an aperture 12% too small or large gives 0.046 or 0.034)
    assert np.max(np.abs(seen - expected)) < 0.02, np.round(np.stack([seen, expected]), 3)
    # and without the lens the edge is sharp: the test tells the two apart
    assert np.max(np.abs(sharp[row] / 2.0 - expected)) > 0.2
