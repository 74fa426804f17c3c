"""Media whose density varies, against independent answers: optical depth along oblique rays through a
lattice of random densities against scipy's quadrature of the same trilinear field; free flights whose
depths hit their targets and whose distances follow 1 - T(t); single scattering from a lamp against the
integral along the ray; a density sampled from a shader program over a turned object against its closed
form; and a scene whose media are homogeneous keeping its closed forms."""

import numpy as np
import pytest
from scipy import integrate
from scipy.interpolate import RegularGridInterpolator

from photon_engine.core import Camera, PointLight, SceneBuilder, Settings
from photon_engine.core.lights.build import build_lights
from photon_engine.core.maps.maps import Maps
from photon_engine.core.media import transport
from photon_engine.core.media.crossings import MediaScene
from photon_engine.core.rays.camera import look_at, orthographic
from photon_engine.core.rays.geometry import Geometry
from photon_engine.core.rendering.context import Context
from photon_engine.core.rendering.volume import CameraMedia
from photon_engine.core.scene.media import DensityGrid
from photon_engine.core.scene.objects import ObjectInfo
from photon_engine.core.scene.records import validate
from photon_engine.core.surfaces import programs as pg

from scenes import box_mesh


def _camera(pixels=4):
    return Camera(look_at((0.0, 0.0, 5.0), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)), orthographic(2.0, pixels, pixels),
                  pixels, pixels, orthographic=True)


def _turn(angle_z, angle_x):
    cz, sz, cx, sx = np.cos(angle_z), np.sin(angle_z), np.cos(angle_x), np.sin(angle_x)
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    return rz @ rx


def _lattice_scene(values, to_world, sigma_s, sigma_a, box_matrix, lights=(), g=0.0, rebase=False):
    """A scene of one boundary (the unit cube [-1, 1]^3 moved by box_matrix (4, 4)) holding a medium whose
    density is the lattice `values` over to_world: (scene, MediaScene); rebase: the scene's points moved
    by -scene.origin (the lattice with them)."""
    b = SceneBuilder()
    m = b.medium("Cloud", sigma_s, sigma_a, anisotropy=g, density=DensityGrid(values, to_world))
    v, f = box_mesh((2.0, 2.0, 2.0), (0.0, 0.0, -1.0))
    v = v @ box_matrix[:3, :3].T + box_matrix[:3, 3]
    b.add_medium_boundary("Cloud box", v, f, m, info=ObjectInfo(matrix=box_matrix))
    scene, _ = validate(b.build(camera=_camera(), lights=list(lights), rebase=rebase))
    return scene, MediaScene(scene, Geometry(scene.positions, scene.triangles))


def _random_lattice(rng, shape=(5, 4, 6)):
    """Random densities on a lattice over a turned box inside the unit cube's turned copy, and the box."""
    matrix = np.eye(4)
    matrix[:3, :3] = _turn(0.4, 0.3)
    matrix[:3, 3] = (0.2, -0.1, 0.3)
    to_world = matrix.copy()
    to_world[:3, :3] = matrix[:3, :3] @ np.diag([1.8, 1.6, 1.9])
    to_world[:3, 3] = matrix[:3, :3] @ np.array([-0.9, -0.8, -0.95]) + matrix[:3, 3]
    values = rng.random(shape).astype(np.float32) * 2.0
    values[1, 2, 3] = 0.0            # an empty voxel among full ones
    return values, to_world, matrix


def _brute_depth(values, to_world, o, d, t0, t1):
    """The integral of the lattice's trilinear density along o + t d, t in [t0, t1], by scipy's quadrature."""
    axes = [np.arange(n, dtype=np.float64) for n in values.shape]
    field = RegularGridInterpolator(axes, values.astype(np.float64), bounds_error=False, fill_value=0.0)
    to_lattice = np.diag(np.concatenate([np.array(values.shape, np.float64) - 1.0, [1.0]])) @ np.linalg.inv(to_world)

    def density(t):
        p = to_lattice @ np.append(o + t * d, 1.0)
        return float(field(p[:3])[0])
    total, _ = integrate.quad(density, t0, t1, limit=400, epsabs=1e-12, epsrel=1e-10)
    return total


def test_optical_depth_along_oblique_rays_is_the_trilinear_fields_integral():
    rng = np.random.default_rng(5)
    values, to_world, matrix = _random_lattice(rng)
    sigma_a = np.array([0.5, 1.0, 2.0])
    scene, media = _lattice_scene(values, to_world, (0.0, 0.0, 0.0), sigma_a, matrix, rebase=True)
    assert np.abs(scene.origin).max() > 0.05          # (the lattice is moved with the scene)
    n = 6
    d = rng.normal(size=(3, n))
    d /= np.linalg.norm(d, axis=0)
    o = -3.0 * d + 0.3 * rng.normal(size=(3, n))
    o, d = o.astype(np.float32), d.astype(np.float32)
    tmax = np.full(n, 8.0)
    crossings = media.crossings((o - scene.origin[:, None]).astype(np.float32), d, tmax)
    assert np.all(np.diff(crossings.start) == 2)          # each ray crosses the box
    tr, after = np.empty((3, n), np.float32), np.empty(n, np.int64)
    transport.transmit(media.tables, crossings, np.zeros(n, np.int64), tmax, tr, after)
    for i in range(n):
        o64, d64 = o[:, i].astype(np.float64), d[:, i].astype(np.float64)
        t0, t1 = crossings.t[crossings.start[i]:crossings.start[i + 1]]
        depth = _brute_depth(values, to_world, o64, d64, t0, t1)
        assert depth > 0.05
        np.testing.assert_allclose(tr[:, i], np.exp(-sigma_a * depth), rtol=2e-5)


def _flights(media, o, d, tmax, u):
    n = o.shape[1]
    crossings = media.crossings(o, d, tmax)
    power = np.ones((n, 3), np.float32)
    status, t_event = np.empty(n, np.int8), np.empty(n, np.float64)
    masks_out, d_out = np.empty(n, np.int64), np.empty((n, 3), np.float32)
    transport.flights(media.tables, crossings, np.zeros(n, np.int64), tmax, np.ascontiguousarray(o.T),
                      np.ascontiguousarray(d.T), power, np.ascontiguousarray(u, np.float32), status, t_event,
                      masks_out, d_out)
    return crossings, status, t_event, power


def test_free_flights_stop_where_their_optical_depth_reaches_its_target():
    """Each flight's end is where the picked channel's optical depth from the start equals -log(1 - u1)
    (checked by the transmittance to it), and the ends fall as 1 - T(t) of the mean channel predicts."""
    rng = np.random.default_rng(11)
    values, to_world, matrix = _random_lattice(rng)
    sigma_s = np.array([1.2, 1.2, 1.2])
    scene, media = _lattice_scene(values, to_world, sigma_s, (0.0, 0.0, 0.0), matrix)
    n = 40_000
    o = np.repeat(np.array([[-3.0], [0.1], [0.05]], np.float32), n, axis=1)
    d = np.repeat(np.array([[1.0], [0.0], [0.0]], np.float32), n, axis=1)
    tmax = np.full(n, 8.0)
    u = rng.random((6, n))
    crossings, status, t_event, _ = _flights(media, o, d, tmax, u)
    scattered = status == transport.SCATTERS
    assert 0.2 < scattered.mean() < 0.98
    # the depth at each end is its target
    sample = np.flatnonzero(scattered)[:200]
    tr, after = np.empty((3, len(sample)), np.float32), np.empty(len(sample), np.int64)
    sub = media.crossings(o[:, sample], d[:, sample], t_event[sample])
    transport.transmit(media.tables, sub, np.zeros(len(sample), np.int64), t_event[sample], tr, after)
    target = -np.log1p(-u[1, sample])
    np.testing.assert_allclose(-np.log(tr[0].astype(np.float64)), target, rtol=1e-4, atol=1e-6)
    # the ends' distribution: P(t_event < t) = 1 - T(t) (grey medium: every channel alike)
    t0, t1 = crossings.t[0], crossings.t[1]
    for t in np.linspace(t0, t1, 7)[1:]:
        expected = 1.0 - np.exp(-sigma_s[0] * _brute_depth(values, to_world, o[:, 0].astype(np.float64),
                                                             d[:, 0].astype(np.float64), t0, t))
        found = np.mean(scattered & (t_event < t))
        assert abs(found - expected) < 4.0 * np.sqrt(expected * (1.0 - expected) / n) + 1e-9


def test_single_scattering_from_a_lamp_in_a_varying_medium_matches_the_integral():
    rng = np.random.default_rng(2)
    values, to_world, matrix = _random_lattice(rng, (4, 4, 4))
    sigma_s, sigma_a, g = np.array([0.6, 0.8, 1.0]), np.array([0.3, 0.2, 0.1]), 0.3
    q = np.array([0.4, 1.6, 0.5])
    scene, media = _lattice_scene(values, to_world, sigma_s, sigma_a, matrix,
                                  [PointLight("Lamp", q, np.full(3, 100.0))], g)
    geometry = Geometry(scene.positions, scene.triangles)
    ctx = Context(scene, geometry, build_lights(scene, geometry), Maps(max_radius=1.0), Settings(), None)
    ctx.media = CameraMedia(media, np.zeros(3), ctx.maps, ctx.settings)
    intensity = ctx.light_table.rows[0, 3:6]
    o, d, tmax = np.array([-3.0, 0.15, 0.35]), np.array([1.0, 0.0, 0.0]), 6.0
    n = 40_000
    origins = np.repeat(o.astype(np.float32)[:, None], n, axis=1)
    directions = np.repeat(d.astype(np.float32)[:, None], n, axis=1)
    t = np.full(n, tmax)
    masks = np.zeros(n, np.int64)
    crossings, _, _ = ctx.media.segments(origins, directions, t, masks)
    u = np.random.default_rng(3).random((5, 1, n)).astype(np.float32)
    u[3, 0] = (np.arange(n) + 0.5) / n
    found = ctx.media.single_scattering(ctx, crossings, origins, directions, t, masks, None, u).astype(
        np.float64).mean(axis=1)
    density = _field(values, to_world)
    t0, t1 = crossings.t[0], crossings.t[1]
    # the integral along the ray by Simpson's rule over 2001 points, each point's light dimmed along its
    # way to the lamp by the trapezoid rule over 801 points
    t = np.linspace(t0, t1, 2001)
    x = o[:, None] + t * d[:, None]
    to = q[:, None] - x
    r = np.linalg.norm(to, axis=0)
    w = to / r
    s = np.linspace(0.0, 1.0, 801)
    toward = integrate.trapezoid(density(x[:, :, None] + to[:, :, None] * s).reshape(len(t), len(s)), s,
                                 axis=1) * r
    along = integrate.cumulative_trapezoid(density(x), t, initial=0.0)
    phase = (1.0 - g * g) / (4.0 * np.pi * (1.0 + g * g - 2.0 * g * (w.T @ d)) ** 1.5)
    sigma_t = sigma_s + sigma_a
    for c in range(3):
        integrand = (sigma_s[c] * density(x) * np.exp(-sigma_t[c] * (along + toward)) * phase * intensity[c]
                     / r ** 2)
        expected = integrate.simpson(integrand, x=t)
        assert found[c] == pytest.approx(expected, rel=2e-3), (c, found[c], expected)


def _field(values, to_world):
    """The lattice's trilinear density at points (3, ...) of the scene, vectorised (scipy)."""
    axes = [np.arange(k, dtype=np.float64) for k in values.shape]
    field = RegularGridInterpolator(axes, values.astype(np.float64), bounds_error=False, fill_value=0.0)
    to_lattice = np.diag(np.concatenate([np.array(values.shape, np.float64) - 1.0, [1.0]])) @ np.linalg.inv(to_world)

    def density(points):
        p = np.asarray(points, np.float64).reshape(3, -1)
        g = to_lattice[:3, :3] @ p + to_lattice[:3, 3:4]
        return field(g.T).reshape(np.shape(points)[1:])
    return density


def _generated_x_program():
    """A program whose output is the Generated X coordinate."""
    words = [pg.HEADER + 4, 0, 0, 0, 0, 0, pg.OP_COORDINATES, 2, pg.COORD_GENERATED, 0]
    return np.array(words, np.int32), np.zeros(0, np.float32)


def test_a_density_from_a_program_is_sampled_over_the_turned_object_it_fills():
    """Density = Generated X of a box turned about two axes: a ray along the box's own X axis sees
    the integral of (x + 1) / 2 over its length, 2 units of box: 1; one across it at local x sees 2 (x + 1) / 2."""
    matrix = np.eye(4)
    matrix[:3, :3] = _turn(0.7, -0.5)
    matrix[:3, 3] = (0.3, 0.2, -0.1)
    sigma_a = np.array([0.5, 1.0, 1.5])
    b = SceneBuilder()
    program = b.texture("generated x", _generated_x_program(), encoding="PROGRAM")
    m = b.medium("Ramp", (0.0, 0.0, 0.0), sigma_a, density=program)
    v, f = box_mesh((2.0, 2.0, 2.0), (0.0, 0.0, -1.0))
    b.add_medium_boundary("Ramp box", v @ matrix[:3, :3].T + matrix[:3, 3], f, m,
                          info=ObjectInfo(matrix=matrix, texspace_location=(0.0, 0.0, 0.0),
                                          texspace_size=(1.0, 1.0, 1.0)))
    scene, _ = validate(b.build(camera=_camera(), rebase=False))
    media = MediaScene(scene, Geometry(scene.positions, scene.triangles))
    axes = matrix[:3, :3]
    centre = matrix[:3, 3]
    local = lambda p: centre + axes @ np.asarray(p, np.float64)
    starts = np.stack([local((-3.0, 0.2, 0.1)), local((0.5, -3.0, 0.3)), local((-0.4, 0.1, -3.0))], axis=1)
    dirs = np.stack([axes[:, 0], axes[:, 1], axes[:, 2]], axis=1)
    expected_depth = np.array([1.0, 2.0 * 0.75, 2.0 * 0.3])
    o, d = starts.astype(np.float32), dirs.astype(np.float32)
    tmax = np.full(3, 8.0)
    crossings = media.crossings(o, d, tmax)
    tr, after = np.empty((3, 3), np.float32), np.empty(3, np.int64)
    transport.transmit(media.tables, crossings, np.zeros(3, np.int64), tmax, tr, after)
    np.testing.assert_allclose(tr.T, np.exp(-np.outer(expected_depth, sigma_a)), rtol=2e-4)


def test_a_homogeneous_medium_given_as_a_uniform_grid_matches_its_closed_form():
    """A lattice of ones is the homogeneous medium: the same transmittance as the medium without it."""
    matrix = np.eye(4)
    to_world = np.eye(4)
    to_world[:3, :3] = np.diag([2.0, 2.0, 2.0])
    to_world[:3, 3] = -1.0
    sigma_a = np.array([0.4, 0.7, 1.1])
    values = np.ones((3, 3, 3), np.float32)
    _, media = _lattice_scene(values, to_world, (0.0, 0.0, 0.0), sigma_a, matrix)
    o = np.array([[-3.0, 0.3], [0.2, -3.0], [0.1, 0.4]], np.float32)
    d = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]], np.float32)
    tmax = np.full(2, 8.0)
    crossings = media.crossings(o, d, tmax)
    tr, after = np.empty((3, 2), np.float32), np.empty(2, np.int64)
    transport.transmit(media.tables, crossings, np.zeros(2, np.int64), tmax, tr, after)
    np.testing.assert_allclose(tr.T, np.exp(-2.0 * np.stack([sigma_a, sigma_a])), rtol=1e-5)


@pytest.mark.parametrize("bad", [np.nan, -2.0])
def test_bad_values_in_a_density_grid_are_named_and_taken_as_zero(bad):
    values = np.ones((3, 3, 3), np.float32)
    values[1, 1, 1] = bad
    b = SceneBuilder()
    m = b.medium("Smoke", (0.5,) * 3, (0.0,) * 3, density=DensityGrid(values, np.eye(4)))
    v, f = box_mesh((1.0, 1.0, 1.0), (0.5, 0.5, 0.0))
    b.add_medium_boundary("Smoke box", v, f, m)
    scene, warnings = validate(b.build(camera=_camera(), rebase=False))
    assert any("Smoke" in w and "density grid" in w for w in warnings)
    assert scene.media.density[0].values[1, 1, 1] == 0.0
