"""Lookups in the precomputed irradiance, compiled, against the same rules written out in numpy over every bin."""

import numpy as np
import pytest

from photon_engine.core import Settings
from photon_engine.core.rays.geometry import Geometry
from photon_engine.core.lights.build import build_lights
from photon_engine.core.maps.irradiance import IrradianceCache, _bin_keys
from photon_engine.core.maps.photon_map import NORMAL_COS, plane_tolerance
from photon_engine.core.photons.tracing import GLOBAL, trace_map
from scenes import cornell_box


def own_bins(cache, points, normals):
    """The bin of each point (q,), and whether it exists (q,)."""
    keys = _bin_keys(points, normals, cache.cell, cache.origin)
    slot = np.minimum(np.searchsorted(cache.keys, keys), len(cache.keys) - 1)
    return slot, cache.keys[slot] == keys


def on_plane(cache, points, normals, slot):
    """(q,) Whether points (3, q) with normals (3, q) lie within plane_tolerance of the planes of bins slot."""
    bin_position, bin_normal = cache.position[:, slot], cache.normal[:, slot]
    gap = np.asarray(points, np.float32) - bin_position
    height = (gap * bin_normal).sum(axis=0)
    cos = np.clip((np.asarray(normals, np.float32) * bin_normal).sum(axis=0), -1.0, 1.0)
    dist = np.sqrt((gap * gap).sum(axis=0))
    return np.abs(height) <= plane_tolerance(cache.radius[slot], dist, height, cos)


def lookup_by_brute_force(cache, points, normals, max_radius):
    """IrradianceCache.lookup: the query's own bin when the query is on its plane and no wall stands between
    them, else the first of the CANDIDATES nearest bins (found here among all of them) that faces like the
    query, reaches it (its radius or a cell), has it on its plane and sees it; (irradiance (3, q), own (q,))."""
    slot, found = own_bins(cache, points, normals)
    found &= on_plane(cache, points, normals, slot)
    found &= cache._sees(points, normals, slot, found)
    out = np.where(found, cache.irradiance[:, slot], 0.0).astype(np.float32)
    bins = cache.position.astype(np.float64)
    for i in np.flatnonzero(~found):
        distance = np.sqrt(((bins - points[:, i:i + 1].astype(np.float64)) ** 2).sum(axis=0))    # (m,)
        nearest = np.argsort(distance, kind="stable")[:cache.CANDIDATES]
        nearest = nearest[distance[nearest] < max_radius]
        p, n = points[:, [i] * len(nearest)], normals[:, [i] * len(nearest)]
        agree = (cache.normal[:, nearest] * n).sum(axis=0)
        ok = (agree > NORMAL_COS) & (distance[nearest] <= np.maximum(cache.radius[nearest], np.float32(cache.cell)))
        ok &= on_plane(cache, p, n, nearest)
        ok &= cache._sees(p, n, nearest, ok)
        if np.any(ok):
            out[:, i] = cache.irradiance[:, nearest[np.argmax(ok)]]
    return out, found


@pytest.fixture(scope="module")
def box_cache():
    """The Cornell box's precomputed irradiance with its wall tests, and the box's own surface points."""
    scene = cornell_box()
    geometry = Geometry(scene.positions, scene.triangles, scene.corner_normals)
    photons, _ = trace_map(GLOBAL, scene, geometry, build_lights(scene, geometry), Settings(), 100_000)
    cache = IrradianceCache.build(photons, 50, 0.35, geometry=geometry)
    assert cache.occluder is geometry and np.any(cache.walled)     # the boxes stand on the floor: walls
    # points on the surfaces (the photons' own places, jittered along them), their faces' normals
    rng = np.random.default_rng(0)
    at = rng.integers(0, len(photons), 12_000)     # about one in a thousand lies behind a wall from its bin
    normals = photons.normal[:, at].astype(np.float32)
    normals /= np.linalg.norm(normals, axis=0)
    jitter = rng.normal(0.0, 0.02, (3, len(at))).astype(np.float32)
    jitter -= normals * (jitter * normals).sum(axis=0)
    return cache, photons.position[:, at] + jitter, normals


def test_the_compiled_lookup_reads_the_bins_the_rules_choose(box_cache):
    cache, points, normals = box_cache
    got, radius = cache.lookup(points, normals, 0.35, with_radius=True)
    expected, own = lookup_by_brute_force(cache, points, normals, 0.35)
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(radius, np.where(own, cache.radius[own_bins(cache, points, normals)[0]],
                                                   np.float32(cache.median_radius)))
    # the cases are all there: own bins, fallbacks to a neighbour, and points that read nothing; and own bins
    # on whose plane a point lies but behind a wall from it (the lookup then searches the nearest again)
    assert 0.2 < own.mean() < 1.0 and np.any(~own & (got.sum(axis=0) > 0)) and np.any(got.sum(axis=0) == 0)
    slot, exists = own_bins(cache, points, normals)
    planar = exists & on_plane(cache, points, normals, slot)
    assert np.any(planar & ~cache._sees(points, normals, slot, planar))


def test_without_the_wall_tests_the_same_rules_hold(box_cache):
    cache, points, normals = box_cache
    geometry, cache.occluder = cache.occluder, None
    try:
        got = cache.lookup(points, normals, 0.35)
        expected, _ = lookup_by_brute_force(cache, points, normals, 0.35)
    finally:
        cache.occluder = geometry
    np.testing.assert_array_equal(got, expected)


def test_points_off_the_grid_or_facing_away_read_nothing(box_cache):
    cache, points, normals = box_cache
    far = points + np.float32(100.0)
    assert np.all(cache.lookup(far, normals, 0.35) == 0.0)
    assert np.all(cache.lookup(points, -normals, 0.35) == 0.0)
