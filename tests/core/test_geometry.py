"""The Embree scene against a brute-force intersector, batched against one-by-one, and robust offsets."""

import numpy as np
import pytest

from photon_engine.core.rays import sampling
from photon_engine.core.rays.geometry import Geometry
from scenes import icosphere


def brute_force(corners, origins, directions):
    """Nearest hit (prim, t) of every ray against every triangle (Moller-Trumbore in float64)."""
    v0, v1, v2 = (corners[:, i].astype(np.float64) for i in range(3))
    e1, e2 = v1 - v0, v2 - v0
    o = origins.astype(np.float64)[:, None, :]
    d = directions.astype(np.float64)[:, None, :]
    p = np.cross(d, e2[None])
    det = np.einsum("rtk,tk->rt", p, e1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = o - v0[None]
        u = np.einsum("rtk,rtk->rt", s, p) * inv
        q = np.cross(s, e1[None])
        v = np.einsum("rtk,rtk->rt", d, q) * inv
        t = np.einsum("tk,rtk->rt", e2, q) * inv
    ok = (np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    t = np.where(ok, t, np.inf)
    prim = np.argmin(t, axis=1)
    tmin = t[np.arange(len(t)), prim]
    return np.where(np.isfinite(tmin), prim, -1), tmin


def random_soup(rng, n=800):
    centers = rng.uniform(-1, 1, (n, 1, 3))
    corners = (centers + rng.normal(0, 0.15, (n, 3, 3))).astype(np.float32)
    return corners.reshape(-1, 3), np.arange(3 * n).reshape(n, 3)


def random_rays(rng, n):
    o = rng.uniform(-1.5, 1.5, (n, 3)).astype(np.float32)
    d = rng.normal(size=(n, 3))
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    return o, d


def test_nearest_hits_equal_a_brute_force_search():
    rng = np.random.default_rng(1)
    positions, triangles = random_soup(rng)
    geometry = Geometry(positions, triangles)
    o, d = random_rays(rng, 2000)
    hits = geometry.intersect(o.T, d.T)
    prim, t = brute_force(positions[triangles], o, d)
    assert np.mean(prim >= 0) > 0.3  # the test means something: many rays hit
    np.testing.assert_array_equal(hits.prim >= 0, prim >= 0)
    both = prim >= 0
    np.testing.assert_allclose(hits.t[both], t[both], rtol=1e-4, atol=1e-6)
    # the same triangle, unless two triangles are hit at the same distance
    differ = both & (hits.prim != prim)
    assert np.count_nonzero(differ) <= 2
    # occlusion agrees with "there is a hit closer than tmax"
    tmax = rng.uniform(0.1, 3.0, len(o)).astype(np.float32)
    blocked = geometry.occluded(o.T, d.T, tmax)
    np.testing.assert_array_equal(blocked, t < tmax)


def test_hit_points_lie_on_the_ray():
    rng = np.random.default_rng(2)
    positions, triangles = random_soup(rng)
    geometry = Geometry(positions, triangles)
    o, d = random_rays(rng, 1000)
    hits = geometry.intersect(o.T, d.T)
    m = hits.hit
    p = geometry.hit_points(hits.prim[m], hits.u[m], hits.v[m])
    np.testing.assert_allclose(p.T, o[m] + hits.t[m, None] * d[m], atol=1e-5)


def test_a_batch_equals_the_same_rays_one_by_one():
    rng = np.random.default_rng(3)
    positions, triangles = random_soup(rng)
    geometry = Geometry(positions, triangles)
    # big enough to be cut into chunks for the thread pool
    o, d = random_rays(rng, 20000)
    batch = geometry.intersect(o.T, d.T)
    batch_occluded = geometry.occluded(o.T, d.T, 0.5)
    for i in rng.choice(len(o), 200, replace=False):
        one = geometry.intersect(o[i:i + 1].T, d[i:i + 1].T)
        assert one.prim[0] == batch.prim[i]
        if one.prim[0] >= 0:
            assert one.t[0] == batch.t[i] and one.u[0] == batch.u[i] and one.v[0] == batch.v[i]
        assert geometry.occluded(o[i:i + 1].T, d[i:i + 1].T, 0.5)[0] == batch_occluded[i]


@pytest.mark.parametrize("radius, center", [(1e-3, (0.0, 0.0, 0.0)), (1e4, (1e5, 0.0, 0.0))],
                         ids=["radius 1e-3 at the origin", "radius 1e4 at 1e5"])
def test_rays_leaving_a_sphere_never_hit_where_they_start(radius, center):
    rng = np.random.default_rng(4)
    v, f = icosphere(radius, center, subdivisions=4)
    geometry = Geometry(v.astype(np.float32), f)
    n = 20000
    # points spread over every triangle of the sphere
    prim = rng.integers(0, len(f), n)
    b1, b2 = sampling.uniform_triangle(rng.random(n, dtype=np.float32), rng.random(n, dtype=np.float32))
    points = geometry.hit_points(prim, b1, b2)
    ng = geometry.normals[:, prim]
    local = sampling.cosine_hemisphere(rng.random(n, dtype=np.float32), rng.random(n, dtype=np.float32))
    outward = sampling.to_world(local, ng)
    # Outward from a convex body: nothing may be hit at all.
    origins = geometry.offset_origins(points, prim, outward)
    assert not np.any(geometry.intersect(origins, outward).hit)
    assert not np.any(geometry.occluded(origins, outward))
    # Inward: the ray crosses the sphere and must land on another triangle, far away.
    inward = sampling.to_world(local, -ng)
    origins = geometry.offset_origins(points, prim, inward)
    hits = geometry.intersect(origins, inward)
    assert np.all(hits.hit)
    assert np.all(hits.prim != prim)
    assert np.median(hits.t) > radius
