"""Lookups in the precomputed irradiance, compiled, against the rules its docstrings state, written out here in numpy
over every bin, walls found by a ray-triangle test of their own."""

import numpy as np
import pytest

from photon_engine.core import Settings
from photon_engine.core.rays.geometry import Geometry
from photon_engine.core.lights.build import build_lights
from photon_engine.core.maps.irradiance import IrradianceCache
from photon_engine.core.maps.photon_map import NORMAL_COS, PLANE_SHARE
from photon_engine.core.photons.tracing import GLOBAL, trace_map
from scenes import cornell_box


# The rules, as IrradianceCache's docstrings give them: a query reads its own bin (the grid cube it lies in,
# and the side its normal faces most: the axis of its largest component, x before y before z, and its sign),
# when it lies on that bin's plane and nothing stands between them; else the first of the CANDIDATES bins
# nearest to it within max_radius that faces like it (normals within NORMAL_COS), reaches it (its estimate's
# radius, or a cell), has it on its plane and sees it. On a plane: off the bin's tangent plane by at most
# PLANE_SHARE of its radius, and by twice the rise of an arc turning between their normals over the way
# along the plane (photon_map.plane_tolerance's docstring).
CANDIDATES = 4
# A decision within this share of its threshold is a close call: float32 in the kernels against float64
# here may decide it either way.
CLOSE = 1e-4


def _side(normals):
    """(q,) 0..5: twice the axis of each normal's largest component (3, q), plus 1 where it is negative."""
    axis = np.argmax(np.abs(normals), axis=0)          # the first of equal components, as x before y before z
    return 2 * axis + (normals[axis, np.arange(normals.shape[1])] < 0.0)


def own_bins(cache, points, normals):
    """(slot (q,), -1 where the query's cube and side have no bin; close (q,)): each query's bin among all the
    cache's, by its cube's indices and side, read from every bin's key (the cube's indices 19 bits each, times
    six, plus the side)."""
    cube = (np.asarray(points, np.float64) - cache.origin[:, None]) / cache.cell
    index = np.floor(cube).astype(np.int64)
    close = np.zeros(points.shape[1], bool)
    cells, sides = cache.keys // 6, cache.keys % 6
    bins = {(int(c >> 38), int((c >> 19) & 0x7FFFF), int(c & 0x7FFFF), int(s)): slot
            for slot, (c, s) in enumerate(zip(cells, sides))}
    side = _side(np.asarray(normals, np.float64))
    slot = np.array([bins.get((*map(int, index[:, i]), int(side[i])), -1) if np.all(index[:, i] >= 0) else -1
                     for i in range(points.shape[1])], np.int64)
    return slot, close


def _on_plane(cache, points, normals, slot):
    """(on (q,), close (q,)): whether points (3, q) with unit normals (3, q) lie on the planes of bins slot."""
    position = cache.position[:, slot].astype(np.float64)
    normal = cache.normal[:, slot].astype(np.float64)
    gap = np.asarray(points, np.float64) - position
    height = np.abs((gap * normal).sum(axis=0))
    along = np.sqrt(np.maximum((gap * gap).sum(axis=0) - height ** 2, 0.0))
    cos = np.clip((np.asarray(normals, np.float64) * normal).sum(axis=0), -1.0, 1.0)
    limit = PLANE_SHARE * cache.radius[slot].astype(np.float64) + 2.0 * along * np.sqrt(1.0 - cos * cos)
    return height <= limit, np.abs(height - limit) <= CLOSE * (limit + height) + 1e-7


def _crossed(triangles, a, b):
    """(crossed (q,), close (q,)): whether the segments a -> b (3, q) pass through one of triangles (t, 3, 3)
    strictly between their ends (Moller and Trumbore's test, each segment against every triangle)."""
    v0, e1, e2 = triangles[:, 0], triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]
    d = (b - a).T[:, None, :]                                       # (q, 1, 3)
    p = np.cross(d, e2[None])
    det = (e1[None] * p).sum(axis=-1)
    s = a.T[:, None, :] - v0[None]
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = np.where(np.abs(det) > 1e-12, 1.0 / det, np.nan)
        u = (s * p).sum(axis=-1) * inverse
        q = np.cross(s, e1[None])
        v = (d * q).sum(axis=-1) * inverse
        t = (e2[None] * q).sum(axis=-1) * inverse
    margin = np.nan_to_num(np.minimum.reduce([u, v, 1.0 - u - v, t, 1.0 - t]), nan=-1.0)
    return np.any(margin > 0.0, axis=1), np.any(np.abs(margin) < CLOSE, axis=1)


def _clear(triangles, points, normals, slot, cache):
    """(clear (q,), close (q,)): whether nothing lies between points (3, q) and the estimate points of bins
    slot, both ends lifted off their surfaces along their normals by a millimetre and a hundredth of the way
    (so that the surfaces they lie on do not count)."""
    a = np.asarray(points, np.float64)
    b = cache.position[:, slot].astype(np.float64)
    lift = 1e-3 + 0.01 * np.linalg.norm(b - a, axis=0)
    crossed, close = _crossed(triangles, a + lift * normals, b + lift * cache.normal[:, slot])
    return ~crossed, close


def lookup_by_brute_force(cache, points, normals, max_radius, triangles=None):
    """IrradianceCache.lookup by the rules above, over every bin, walls (triangles (t, 3, 3), None: none)
    tested between a query and every bin it may read: (irradiance (3, q), own (q,), close (q,): queries whose
    choice hangs on a close call)."""
    q = points.shape[1]
    normals = np.asarray(normals, np.float64)
    slot, close = own_bins(cache, points, normals)
    chosen = np.full(q, -1, np.int64)
    at = np.flatnonzero(slot >= 0)
    on, near = _on_plane(cache, points[:, at], normals[:, at], slot[at])
    close[at] |= near
    if triangles is not None:
        clear, near = _clear(triangles, points[:, at], normals[:, at], slot[at], cache)
        close[at] |= near & on
        on &= clear
    chosen[at[on]] = slot[at[on]]
    own = chosen >= 0
    bins = cache.position.astype(np.float64)
    for i in np.flatnonzero(~own):
        p, n = points[:, i:i + 1].astype(np.float64), normals[:, i:i + 1]
        distance = np.sqrt(((bins - p) ** 2).sum(axis=0))
        order = np.argsort(distance, kind="stable")
        nearest = order[:CANDIDATES]
        # a tie for the last place, or a bin at the edge of max_radius, decides which bins are looked at
        tie = len(order) > CANDIDATES and distance[order[CANDIDATES]] - distance[nearest[-1]] <= CLOSE * max_radius
        close[i] |= tie
        close[i] |= np.any(np.abs(distance[nearest] - max_radius) <= CLOSE * max_radius)
        nearest = nearest[distance[nearest] < max_radius]
        k = len(nearest)
        if k == 0:
            continue
        agree = (cache.normal[:, nearest].astype(np.float64) * n).sum(axis=0)
        reach = np.maximum(cache.radius[nearest], cache.cell).astype(np.float64)
        ok = (agree > NORMAL_COS) & (distance[nearest] <= reach)
        maybe = (np.abs(agree - NORMAL_COS) <= CLOSE) | (np.abs(distance[nearest] - reach) <= CLOSE * reach)
        planar, near = _on_plane(cache, np.repeat(p, k, axis=1), np.repeat(n, k, axis=1), nearest)
        ok &= planar
        maybe |= near
        if triangles is not None:
            clear, near = _clear(triangles, np.repeat(p, k, axis=1), np.repeat(n, k, axis=1), nearest, cache)
            ok &= clear
            maybe |= near
        # a close call counts up to the first bin that is read for certain
        first = int(np.argmax(ok & ~maybe)) if np.any(ok & ~maybe) else k
        close[i] |= np.any(maybe[:first + 1] if first < k else maybe)
        if np.any(ok):
            chosen[i] = nearest[np.argmax(ok)]
    out = np.where(chosen >= 0, cache.irradiance[:, np.maximum(chosen, 0)], 0.0).astype(np.float32)
    return out, own, close


@pytest.fixture(scope="module")
def box_cache():
    """The Cornell box's precomputed irradiance with its wall tests, the box's own surface points, and its
    triangles (t, 3, 3)."""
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
    points = photons.position[:, at] + jitter
    # (those a jitter took past a surface's edge, off every surface, are no point a lookup is asked about)
    triangles = scene.positions[scene.triangles].astype(np.float64)
    on = _on_a_surface(triangles, points)
    return cache, points[:, on], normals[:, on], triangles


def _on_a_surface(triangles, points):
    """(q,) whether points (3, q) lie on one of triangles (t, 3, 3), within a hundredth of a millimetre."""
    v0, e1, e2 = triangles[:, 0], triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]
    n = np.cross(e1, e2)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    gap = points.T.astype(np.float64)[:, None, :] - v0[None]          # (q, t, 3)
    height = (gap * n[None]).sum(axis=-1)
    flat = gap - height[..., None] * n[None]
    # barycentrics of the point's foot on each triangle's plane
    d00, d01, d11 = (e1 * e1).sum(axis=1), (e1 * e2).sum(axis=1), (e2 * e2).sum(axis=1)
    d20, d21 = (flat * e1[None]).sum(axis=-1), (flat * e2[None]).sum(axis=-1)
    den = d00 * d11 - d01 * d01
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    inside = (v >= -1e-6) & (w >= -1e-6) & (v + w <= 1.0 + 1e-6)
    return np.any(inside & (np.abs(height) < 1e-5), axis=1)


def _assert_reads_as_the_rules(got, expected, close):
    """The lookup's irradiance (3, q) is the rules' wherever no close call decides it (a few in a thousand)."""
    assert close.mean() < 0.005
    np.testing.assert_array_equal(got[:, ~close], expected[:, ~close])


def test_the_compiled_lookup_reads_the_bins_the_rules_choose(box_cache):
    cache, points, normals, triangles = box_cache
    got, radius = cache.lookup(points, normals, 0.35, with_radius=True)
    expected, own, close = lookup_by_brute_force(cache, points, normals, 0.35, triangles)
    _assert_reads_as_the_rules(got, expected, close)
    slot, _ = own_bins(cache, points, normals)
    own_radius = np.where(own, cache.radius[np.maximum(slot, 0)], np.float32(cache.median_radius))
    np.testing.assert_array_equal(radius[~close], own_radius[~close])
    # the cases are all there: own bins, fallbacks to a neighbour, and points that read nothing; and own bins
    # on whose plane a point lies but behind a wall from it (the lookup then searches the nearest again)
    assert 0.2 < own.mean() < 1.0 and np.any(~own & (got.sum(axis=0) > 0)) and np.any(got.sum(axis=0) == 0)
    at = np.flatnonzero(slot >= 0)
    planar, _ = _on_plane(cache, points[:, at], normals[:, at].astype(np.float64), slot[at])
    clear, _ = _clear(triangles, points[:, at], normals[:, at].astype(np.float64), slot[at], cache)
    assert np.any(planar & ~clear)


def test_without_the_wall_tests_the_same_rules_hold(box_cache):
    cache, points, normals, _ = box_cache
    geometry, cache.occluder = cache.occluder, None
    try:
        got = cache.lookup(points, normals, 0.35)
        expected, _, close = lookup_by_brute_force(cache, points, normals, 0.35)
    finally:
        cache.occluder = geometry
    _assert_reads_as_the_rules(got, expected, close)


def test_points_off_the_grid_or_facing_away_read_nothing(box_cache):
    cache, points, normals, _ = box_cache
    far = points + np.float32(100.0)
    assert np.all(cache.lookup(far, normals, 0.35) == 0.0)
    assert np.all(cache.lookup(points, -normals, 0.35) == 0.0)
