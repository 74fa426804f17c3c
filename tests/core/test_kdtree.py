"""The compiled kd-tree and the estimate fused with its queries, against brute force over every point."""

import numpy as np
import pytest

from photon_engine.core.maps import kdtree
from photon_engine.core.maps.kdtree import KdTree
from photon_engine.core.maps.photon_map import NORMAL_COS, PhotonMap, kernel_norm, kernel_weights, plane_tolerance


def surface_points(n, seed=0, duplicates=0):
    """n points on the six faces of the unit cube (many share a coordinate), the first `duplicates` repeated."""
    rng = np.random.default_rng(seed)
    p = rng.random((3, n)).astype(np.float32)
    face = rng.integers(0, 3, n)
    p[face, np.arange(n)] = rng.integers(0, 2, n)
    p[:, :duplicates] = p[:, duplicates:2 * duplicates]
    return p


def brute_force(points, queries, k, max_radius, skips=None):
    """(dist (q, k), dist matrix (q, n)) of the k nearest points closer than max_radius, in float64."""
    d = np.sqrt(((points.astype(np.float64)[:, None, :] - queries.astype(np.float64)[:, :, None]) ** 2).sum(axis=0))
    d[d >= max_radius] = np.inf
    if skips is not None:
        d[np.arange(len(skips)), skips] = np.inf
    nearest = np.full((queries.shape[1], k), np.inf)
    nearest[:, :min(k, d.shape[1])] = np.sort(d, axis=1)[:, :k]
    return nearest, d


@pytest.mark.parametrize("k, max_radius", [(1, 0.05), (10, 0.05), (50, np.inf), (60, 0.02), (300, 0.1)])
def test_the_k_nearest_are_brute_forces_exactly(k, max_radius):
    points = surface_points(20_000, duplicates=500)
    rng = np.random.default_rng(1)
    queries = np.concatenate([rng.random((3, 300)), points[:, :100].astype(np.float64)], axis=1)
    tree = KdTree(points)
    dist, index = tree.query(queries, k, max_radius)
    expected, matrix = brute_force(points, queries, k, max_radius)
    np.testing.assert_array_equal(dist, expected)   # the same float64 distances, nearest first
    found = np.isfinite(dist)
    assert np.all(index[~found] == points.shape[1])
    # each index names a point at the distance given (ties may come in either order)
    original = tree.order[np.where(found, index, 0)]
    np.testing.assert_array_equal(np.where(found, matrix[np.arange(len(dist))[:, None], original], np.inf), dist)
    assert all(len(set(row[ok])) == ok.sum() for row, ok in zip(original, found))   # no point twice


def test_a_query_can_leave_out_one_point_and_serial_equals_parallel():
    points = surface_points(5000, seed=2)
    tree = KdTree(points, parallel=False)
    parallel_tree = KdTree(points, parallel=True)
    np.testing.assert_array_equal(tree.points, parallel_tree.points)
    np.testing.assert_array_equal(tree.points, points[:, tree.order])
    assert np.array_equal(np.sort(tree.order), np.arange(points.shape[1]))
    skips = np.arange(0, 5000, 25)
    queries = tree.points[:, skips]                # each query sits on the point it leaves out
    dist, index = tree.query(queries, 8, 0.2, skips=skips, parallel=False)
    again = tree.query(queries, 8, 0.2, skips=skips, parallel=True)
    np.testing.assert_array_equal(dist, again[0])
    np.testing.assert_array_equal(index, again[1])
    assert not np.any(index == skips[:, None])
    expected, _ = brute_force(tree.points, queries, 8, 0.2, skips=skips)
    np.testing.assert_array_equal(dist, expected)


@pytest.mark.parametrize("n", [0, 1, kdtree.LEAF, kdtree.LEAF + 1, 1000])
def test_small_trees_and_more_neighbours_than_points(n):
    points = surface_points(n, seed=3) if n else np.zeros((3, 0), np.float32)
    queries = np.random.default_rng(4).random((3, 20))
    dist, index = KdTree(points).query(queries, n + 3, np.inf)
    expected, _ = brute_force(points, queries, n + 3, np.inf)
    np.testing.assert_array_equal(dist, expected)
    assert np.all(index[:, n:] == n)


def test_no_neighbours_wanted_or_no_place_to_search_from():
    tree = KdTree(surface_points(100, seed=9))
    dist, index = tree.query(np.zeros((3, 4)), 0, 1.0)
    assert dist.shape == (4, 0) and index.shape == (4, 0)
    queries = np.array([[np.nan, 0.5], [0.5, np.inf], [0.5, 0.5]])
    dist, index = tree.query(queries, 3, np.inf)
    assert np.all(np.isinf(dist)) and np.all(index == 100)


def test_all_points_in_one_place():
    points = np.full((3, 1000), 0.5, np.float32)
    dist, index = KdTree(points).query(np.full((3, 2), 0.5), 10, 1.0)
    assert np.all(dist == 0.0) and len(set(index[0])) == 10


# --- the estimate fused with the query ---------------------------------------------------------------------

def estimate_by_brute_force(m, points, normals, k, max_radius, kernel, only_indirect=False, selves=None):
    """PhotonMap.irradiance's estimate from the k + 1 nearest photons found by brute force, in numpy."""
    normal = m.normal.astype(np.float32)
    _, matrix = brute_force(m.position, points, k + 1, max_radius, skips=selves)
    order = np.argsort(matrix, axis=1, kind="stable")[:, :k + 1]
    dist = np.take_along_axis(matrix, order, axis=1)
    q = points.shape[1]
    out, radii = np.zeros((3, q)), np.zeros(q)
    for i in range(q):
        found = np.isfinite(dist[i])
        radius = max(dist[i, k] if found[k] else max_radius, 1e-12)
        use = order[i, :k][found[:k]]
        d = dist[i, :k][found[:k]]
        agree = (normal[:, use] * normals[:, i:i + 1]).sum(axis=0)
        height = ((m.position[:, use] - points[:, i:i + 1]) * normals[:, i:i + 1]).sum(axis=0)
        keep = (agree > NORMAL_COS) & (np.abs(height) <= plane_tolerance(radius, np.minimum(d, radius), height, agree))
        if only_indirect:
            keep &= m.indirect[use] > 0
        w = kernel_weights((d / radius).astype(np.float32), kernel) * keep
        out[:, i] = (m.power[:, use] * w).sum(axis=1) / (np.pi * radius ** 2 * kernel_norm(kernel))
        radii[i] = radius
    return out, radii


def tilted_map(n=30_000, seed=5):
    """Photons on the faces of a unit cube, normals outwards and a little off, half of them indirect."""
    rng = np.random.default_rng(seed)
    position = surface_points(n, seed)
    normal = np.zeros((3, n), np.float32)
    on = np.argmax((position == 0) | (position == 1), axis=0)
    normal[on, np.arange(n)] = np.where(position[on, np.arange(n)] > 0.5, 1.0, -1.0)
    normal += rng.normal(0.0, 0.2, (3, n)).astype(np.float32)
    normal /= np.linalg.norm(normal, axis=0)
    power = rng.random((3, n)).astype(np.float32) * 1e-3
    return PhotonMap(position, power, -normal, normal, emitted=n, indirect=rng.random(n) < 0.5)


@pytest.mark.parametrize("kernel", ["box", "cone", "gaussian"])
@pytest.mark.parametrize("only_indirect", [False, True])
def test_the_compiled_estimate_is_the_estimate_over_brute_force_neighbours(kernel, only_indirect):
    m = tilted_map()
    rng = np.random.default_rng(6)
    at = rng.integers(0, len(m), 200)
    points = m.position[:, at] + rng.normal(0.0, 0.003, (3, 200)).astype(np.float32)
    normals = m.normal[:, at].astype(np.float32)
    radius = np.zeros(200, np.float32)
    e = m.irradiance(points, normals, 40, 0.08, kernel=kernel, only_indirect=only_indirect, radius_out=radius)
    expected, expected_radius = estimate_by_brute_force(m, points, normals, 40, 0.08, kernel, only_indirect)
    np.testing.assert_allclose(radius, expected_radius, rtol=1e-6)
    np.testing.assert_allclose(e, expected, rtol=2e-5, atol=1e-9)
    assert np.count_nonzero(e.sum(axis=0)) > 150     # most estimates found photons: the test compares numbers


def test_the_estimate_at_a_photon_leaves_that_photon_out():
    m = tilted_map(seed=7)
    selves = np.arange(0, len(m), 300)
    points, normals = m.position[:, selves], m.normal[:, selves].astype(np.float32)
    e = m.irradiance(points, normals, 30, 0.1, selves=selves)
    expected, _ = estimate_by_brute_force(m, points, normals, 30, 0.1, "cone", selves=selves)
    np.testing.assert_allclose(e, expected, rtol=2e-5, atol=1e-9)


def test_a_map_keeps_every_photon_with_its_own_fields_in_its_trees_order():
    rng = np.random.default_rng(8)
    n = 5000
    position = surface_points(n, seed=8)
    power = rng.random((3, n)).astype(np.float32)
    normal = rng.normal(size=(3, n)).astype(np.float16)
    direction = rng.integers(-30000, 30000, (2, n)).astype(np.int16)
    indirect = rng.random(n) < 0.5
    m = PhotonMap.from_stored(position, power, direction, normal, indirect, emitted=n)
    rows = lambda *fields: sorted(map(tuple, np.concatenate([np.asarray(f, np.float64).reshape(-1, n)
                                                             for f in fields]).T))
    assert rows(m.position, m.power, m.direction, m.normal, m.indirect) == rows(position, power, direction, normal,
                                                                                indirect)
    np.testing.assert_array_equal(m.tree.points, m.position)      # the tree's points are the map's
    assert not np.array_equal(m.position, position)                # ... reordered
