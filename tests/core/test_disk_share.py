"""The share of an estimate's disk on its own surface (irradiance.disk_share), against the area found by brute
force, and the precomputed irradiance at a floor's walls and edges against the photons' known density."""

import numpy as np
import pytest

from photon_engine.core.rays.geometry import Geometry
from photon_engine.core.maps.irradiance import IrradianceCache, disk_share
from photon_engine.core.maps.photon_map import PhotonMap, kernel_norm, kernel_weights
from scenes import box_mesh, icosphere

UP = np.array([0.0, 0.0, 1.0])


def mesh(*parts):
    """One Geometry of several (vertices, triangles) parts."""
    positions, triangles, base = [], [], 0
    for v, f in parts:
        positions.append(np.asarray(v, float))
        triangles.append(np.asarray(f) + base)
        base += len(v)
    return Geometry(np.concatenate(positions), np.concatenate(triangles))


def rectangle(x0, x1, y0, y1, z=0.0):
    """The floor [x0, x1] x [y0, y1] at height z, facing +z."""
    v = [(x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z)]
    return v, [(0, 1, 2), (0, 2, 3)]


def wall_at_x(x, height=2.0, half=3.0):
    """A wall standing on the floor along the plane at x, facing -x."""
    v = [(x, -half, 0.0), (x, half, 0.0), (x, half, height), (x, -half, height)]
    return v, [(0, 2, 1), (0, 3, 2)]


def wall_at_y(y, height=2.0, half=3.0):
    v = [(-half, y, 0.0), (half, y, 0.0), (half, y, height), (-half, y, height)]
    return v, [(0, 1, 2), (0, 2, 3)]


def brute_share(inside, kernel, n=801):
    """The kernel's weight over the part of the unit disk where inside(x, y) holds, as a share of its weight
    over the disk: a fine grid of the disk."""
    s = np.linspace(-1.0, 1.0, n)
    x, y = np.meshgrid(s, s)
    d = np.hypot(x, y)
    w = np.where(d <= 1.0, kernel_weights(np.minimum(d, 1.0), kernel), 0.0)
    return float((w * inside(x, y)).sum() / w.sum())


def share_at(geometry, points, radius, kernel):
    points = np.asarray(points, np.float32).reshape(3, -1)
    normals = np.tile(UP.astype(np.float32)[:, None], (1, points.shape[1]))
    return disk_share(geometry, points, normals, np.full(points.shape[1], radius, np.float32), kernel)


@pytest.mark.parametrize("kernel", ["box", "cone"])
@pytest.mark.parametrize("gap", [0.02, 0.2, 0.5, 0.8, 1.2])
def test_a_disk_at_a_wall_or_a_floors_end_keeps_the_part_on_the_floor(kernel, gap):
    # the estimate's point `gap` radii from the wall (or the edge), radius 0.1
    r = 0.1
    x = 0.4 - gap * r
    want = brute_share(lambda u, v: u <= gap, kernel)
    walled = mesh(rectangle(-3.0, 3.0, -3.0, 3.0), wall_at_x(0.4))
    ending = mesh(rectangle(-3.0, 0.4, -3.0, 3.0))
    points = np.stack([np.full(64, x), np.linspace(-1.0, 1.0, 64), np.zeros(64)])
    for geometry in (walled, ending):
        got = share_at(geometry, points, r, kernel)
        # sixteen directions, each disk's turned its own way, and four halvings: each disk within a few per
        # cent of the area, their mean within a few parts in a thousand
        assert np.all(np.abs(got - want) < 0.06)
        assert got.mean() == pytest.approx(want, abs=0.005)


@pytest.mark.parametrize("kernel", ["box", "cone"])
def test_a_disk_in_a_corner_keeps_the_quarter_within_both_walls(kernel):
    r = 0.2
    geometry = mesh(rectangle(-3.0, 3.0, -3.0, 3.0), wall_at_x(1.0), wall_at_y(1.0))
    for gx, gy in ((0.02, 0.02), (0.3, 0.5), (0.6, 1.5)):
        want = brute_share(lambda u, v: (u <= gx) & (v <= gy), kernel)
        got = share_at(geometry, np.tile([[1.0 - gx * r], [1.0 - gy * r], [0.0]], (1, 64)), r, kernel)
        assert np.all(np.abs(got - want) < 0.06)
        assert got.mean() == pytest.approx(want, abs=0.005)


@pytest.mark.parametrize("bottom, top", [(0.0, 0.1), (0.35, 0.4)])
def test_a_low_step_or_a_shelf_over_the_floor_takes_none_of_its_disk(bottom, top):
    # a rug a tenth of the radius high, whose top the estimate takes as floor (within PLANE_SHARE of its
    # plane); or a slab hanging 0.35 to 0.4 radii over the floor, under which the floor runs on
    r = 0.1
    slab = box_mesh((3.0, 6.0, (top - bottom) * r), (1.9, 0.0, bottom * r))
    geometry = mesh(rectangle(-3.0, 3.0, -3.0, 3.0), slab)
    points = np.stack([np.full(64, 0.4 - 0.3 * r), np.linspace(-1.0, 1.0, 64), np.zeros(64)])
    assert share_at(geometry, points, r, "cone").min() > 0.99


def test_no_estimate_radius_leaves_the_estimate_alone():
    geometry = mesh(rectangle(-3.0, 0.4, -3.0, 3.0))
    assert share_at(geometry, [0.4, 0.0, 0.0], 0.0, "cone")[0] == 1.0
    # this pass's map is empty but the pass before's is not: no bins, and no NaN from them
    photons, room = floor_in_a_room(1.0, seed=1, n_floor=1000)
    nothing = PhotonMap(np.zeros((3, 0)), np.zeros((3, 0)), np.zeros((3, 0)), np.zeros((3, 0)), 0)
    cache = IrradianceCache.build(nothing, 10, 0.5, geometry=room, bins_from=photons)
    assert len(cache) == 0
    assert np.all(cache.lookup(np.zeros((3, 4), np.float32), np.tile(UP.astype(np.float32)[:, None], (1, 4)),
                               0.5) == 0.0)


def test_a_disk_on_a_ball_or_inside_one_is_all_on_its_surface():
    # Archimedes: on a sphere, the surface within a chord of r covers pi r^2, convex or concave
    v, f = icosphere(1.0, subdivisions=5)
    rng = np.random.default_rng(4)
    direction = rng.normal(size=(3, 200))
    direction /= np.linalg.norm(direction, axis=0)
    points = (0.999 * direction).astype(np.float32)     # the facets' centres lie about 2e-4 inside
    for geometry, normals in ((Geometry(v, f), direction), (Geometry(v, f[:, ::-1]), -direction)):
        share = disk_share(geometry, points, normals.astype(np.float32), np.full(200, 0.3, np.float32), "cone")
        assert share.min() > 0.97


def floor_in_a_room(density, seed, half=1.0, walls=True, n_floor=600_000):
    """Photons of flux density `density` on the floor [-half, half]^2 (and as many per square metre on
    walls round it, arriving from inside the room), with the geometry they lie on."""
    rng = np.random.default_rng(seed)
    position = [np.stack([rng.uniform(-half, half, n_floor), rng.uniform(-half, half, n_floor), np.zeros(n_floor)])]
    normal = [np.tile(UP[:, None], (1, n_floor))]
    per_wall = n_floor // 4       # each wall (half high) a quarter of the floor's area, lit as densely
    parts = [rectangle(-half, half, -half, half)]
    if walls:
        for axis, side in ((0, -1.0), (0, 1.0), (1, -1.0), (1, 1.0)):
            p = np.stack([rng.uniform(-half, half, per_wall), rng.uniform(-half, half, per_wall),
                          rng.uniform(0.0, 0.5 * half, per_wall)])
            p[axis] = side * half
            n = np.zeros((3, per_wall))
            n[axis] = -side
            position.append(p)
            normal.append(n)
        parts += [wall_at_x(-half, half), wall_at_x(half, half), wall_at_y(-half, half), wall_at_y(half, half)]
    position, normal = np.concatenate(position, axis=1), np.concatenate(normal, axis=1)
    power = np.full((3, position.shape[1]), density * (2 * half) ** 2 / n_floor)
    photons = PhotonMap(position, power, -normal, normal, position.shape[1])
    return photons, mesh(*parts)


@pytest.mark.parametrize("walls", [True, False])
def test_the_precomputed_irradiance_along_a_floors_walls_and_edges_reads_the_photons_density(walls):
    density, k = 2.0, 50
    photons, geometry = floor_in_a_room(density, seed=5, walls=walls)
    # a band along the floor's sides, within an estimate's radius of them (about 0.01 here)
    rng = np.random.default_rng(6)
    q = 40_000
    points = np.stack([rng.uniform(-1, 1, q), rng.uniform(0.99, 1.0, q), np.zeros(q)])
    points = np.concatenate([points, points[[1, 0, 2]], -points, -points[[1, 0, 2]]], axis=1).astype(np.float32)
    normals = np.tile(UP.astype(np.float32)[:, None], (1, points.shape[1]))
    cache = IrradianceCache.build(photons, k=k, max_radius=0.5, geometry=geometry)
    assert np.median(cache.radius) == pytest.approx(np.sqrt(k / (np.pi * 600_000 / 4)), rel=0.15)
    e = cache.lookup(points, normals, 0.5)[0]
    assert e.mean() == pytest.approx(density, rel=0.02)
    # without the geometry the disks past the edge count as empty: the band reads low
    blind = IrradianceCache.build(photons, k=k, max_radius=0.5).lookup(points, normals, 0.5)[0]
    assert blind.mean() < 0.9 * density


@pytest.mark.parametrize("kernel", ["box", "cone"])
def test_an_estimate_with_walls_leaves_out_exactly_the_photons_behind_a_wall(kernel):
    # A floor through a wall at x = 0 (the floor continues on both sides, as a room's floor does as the
    # ground outside), photons on both sides at random. The estimate at points near the wall, walls tested,
    # is the brute force: the k + 1 nearest photons set the radius, and of the k nearest those on the
    # point's side of the wall count, by the kernel's weight.
    geometry = mesh(rectangle(-3.0, 3.0, -3.0, 3.0), wall_at_x(0.0))
    rng = np.random.default_rng(7)
    n, k = 4000, 40
    position = np.stack([rng.uniform(-2.0, 2.0, n), rng.uniform(-2.0, 2.0, n), np.zeros(n)])
    power = rng.uniform(0.5, 1.5, (3, n))
    photons = PhotonMap(position, power, np.tile(-UP[:, None], (1, n)), np.tile(UP[:, None], (1, n)), emitted=n)
    q = 200
    points = np.stack([rng.uniform(-0.3, 0.3, q), rng.uniform(-1.0, 1.0, q), np.zeros(q)]).astype(np.float32)
    points[0] += np.where(points[0] >= 0.0, 0.01, -0.01).astype(np.float32)    # (no point on the wall itself)
    normals = np.tile(UP.astype(np.float32)[:, None], (1, q))
    got = photons.irradiance(points, normals, k, 5.0, kernel, occluder=geometry)

    p = photons.position.astype(np.float64)
    expected, reaches = np.zeros((3, q)), np.zeros(q, bool)
    for i in range(q):
        d = np.sqrt(((p - points[:, i:i + 1].astype(np.float64)) ** 2).sum(axis=0))
        order = np.argsort(d)
        radius = d[order[k]]
        near = order[:k]
        same_side = np.sign(p[0, near]) == np.sign(points[0, i])
        reaches[i] = not same_side.all()
        w = kernel_weights((d[near] / radius).astype(np.float32), kernel) * same_side
        expected[:, i] = (photons.power[:, near] * w).sum(axis=1) / (np.pi * radius ** 2 * kernel_norm(kernel))
    assert np.all(expected[0] > 0.0)
    np.testing.assert_allclose(got, expected, rtol=1e-4)
    # without the walls, every one of the k counts: the same where the k nearest are all on the point's
    # side, more where some are across
    plain = photons.irradiance(points, normals, k, 5.0, kernel)
    assert 20 < reaches.sum() < q - 20
    np.testing.assert_allclose(plain[:, ~reaches], got[:, ~reaches], rtol=1e-5)
    assert np.all(plain[0, reaches] > got[0, reaches])
