"""The Embree scene built through Embree's C API (rays/embree.py) against embreex: the flat case bit for bit,
instances against the same triangles flattened into world space."""

import threading
import time

import numpy as np
import pytest

from photon_engine.core.kernels import native
from photon_engine.core.rays import embree
from photon_engine.core.rays.embree import Scene
from scenes import icosphere


def random_soup(rng, n):
    centers = rng.uniform(-1, 1, (n, 1, 3))
    corners = (centers + rng.normal(0, 0.15, (n, 3, 3))).astype(np.float32)
    return corners.reshape(-1, 3), np.arange(3 * n).reshape(n, 3)


def random_rays(rng, n, spread=1.5):
    o = rng.uniform(-spread, spread, (n, 3)).astype(np.float32)
    d = rng.normal(size=(n, 3))
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    # some rays unbounded, most cut short somewhere along the way
    tmax = np.where(rng.random(n) < 0.2, np.float32(1e30), rng.uniform(0.05, 3.0, n)).astype(np.float32)
    return o, d, tmax


def embreex_scene(positions, triangles):
    rtcore_scene, TriangleMesh = native.embree()
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, np.ascontiguousarray(positions, np.float32), np.ascontiguousarray(triangles, np.int32))
    return scene


def embreex_hits(scene, o, d, tmax):
    out = scene.run(o, d, dists=tmax.copy(), output=1)
    blocked = scene.run(o, d, dists=tmax.copy(), query="OCCLUDED") == 0
    return out["primID"], out["tfar"], out["u"], out["v"], blocked


def bits(x):
    return np.asarray(x, np.float32).view(np.uint32)


def test_the_stack_record_is_aligned():
    assert embree._record_address() % embree.RECORD_ALIGN == 0


def test_a_flat_scene_traces_as_embreex_bit_for_bit():
    rng = np.random.default_rng(1)
    positions, triangles = random_soup(rng, 5000)
    o, d, tmax = random_rays(rng, 20000)
    prim0, t0, u0, v0, blocked0 = embreex_hits(embreex_scene(positions, triangles), o, d, tmax)
    with Scene(positions, triangles, world=(0, len(triangles))) as scene:
        assert scene.version // 10000 == 4
        prim, t, u, v = scene.intersect(o, d, tmax)
        blocked = scene.occluded(o, d, tmax)
    hit = prim0 >= 0
    assert 0.2 < hit.mean() < 0.8 and 0.2 < blocked0.mean() < 0.8   # hits, misses and rays cut short
    np.testing.assert_array_equal(prim, prim0)
    np.testing.assert_array_equal(bits(t), bits(t0))
    np.testing.assert_array_equal(bits(u[hit]), bits(u0[hit]))
    np.testing.assert_array_equal(bits(v[hit]), bits(v0[hit]))
    assert not np.any(u[~hit]) and not np.any(v[~hit])
    np.testing.assert_array_equal(blocked, blocked0)


def random_matrices(rng, n):
    """(n, 3, 4) float64 world-from-local: random rotations, non-uniform scales, translations."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    rotation = np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                         np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                         np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], 1)
    scale = rng.uniform(0.3, 2.0, (n, 1, 3))
    translation = rng.uniform(-8, 8, (n, 3, 1)) * np.array([1, 1, 0.3])[:, None] + np.array([0, 0, 2.0])[:, None]
    return np.concatenate([rotation * scale, translation], axis=2)


def instanced_table(rng, instances=50):
    """A table of a sphere (prototype 0), random triangles near the origin (prototype 1) and a ground quad
    (the world, last in the table), 50 instances alternating between the prototypes; and the same scene's
    world triangles flattened (float64 transforms, float32 corners) with each flat triangle's expected prim."""
    sphere_v, sphere_f = icosphere(1.0, subdivisions=2)
    soup_v, soup_f = random_soup(rng, 100)
    soup_v = soup_v * np.float32(0.7)
    ground_v = np.array([[-20, -20, 0], [20, -20, 0], [20, 20, 0], [-20, 20, 0]], float)
    ground_f = np.array([[0, 1, 2], [0, 2, 3]])
    positions = np.concatenate([sphere_v, soup_v, ground_v]).astype(np.float32)
    triangles = np.concatenate([sphere_f, soup_f + len(sphere_v), ground_f + len(sphere_v) + len(soup_v)])
    nt = len(triangles)
    prototypes = [(0, len(sphere_f)), (len(sphere_f), len(soup_f))]
    world = (len(sphere_f) + len(soup_f), len(ground_f))
    which = np.arange(instances) % 2
    matrices = random_matrices(rng, instances).astype(np.float32).astype(np.float64)   # as Embree gets them
    corners, expected = [positions[triangles[world[0]:world[0] + world[1]]]], [world[0] + np.arange(world[1])]
    local = positions.astype(np.float64)
    for k, p in enumerate(which):
        first, count = prototypes[p]
        c = local[triangles[first:first + count]]
        corners.append((c @ matrices[k, :, :3].T + matrices[k, :, 3]).astype(np.float32))
        expected.append((k + 1) * nt + first + np.arange(count))
    flat = np.concatenate(corners).reshape(-1, 3)
    return (positions, triangles, world, prototypes, (which, matrices.astype(np.float32)), flat,
            np.arange(len(flat)).reshape(-1, 3), np.concatenate(expected))


def test_instances_trace_as_their_triangles_flattened_into_the_world():
    rng = np.random.default_rng(2)
    positions, triangles, world, prototypes, instances, flat, flat_f, expected = instanced_table(rng)
    n = 20000
    o = rng.uniform(-10, 10, (n, 3)).astype(np.float32) * np.array([1, 1, 0.4], np.float32) + np.float32([0, 0, 3])
    d = rng.normal(size=(n, 3))
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    tmax = np.where(rng.random(n) < 0.3, np.float32(1e30), rng.uniform(0.5, 12.0, n)).astype(np.float32)
    prim0, t0, u0, v0, blocked0 = embreex_hits(embreex_scene(flat, flat_f), o, d, tmax)
    with Scene(positions, triangles, world=world, prototypes=prototypes, instances=instances) as scene:
        prim, t, u, v = scene.intersect(o, d, tmax)
        blocked = scene.occluded(o, d, tmax)
    hit = prim0 >= 0
    assert 0.2 < hit.mean() < 0.9 and 0.2 < blocked0.mean() < 0.9
    assert np.count_nonzero(prim >= len(triangles)) > 0.1 * n         # many hits through instances
    np.testing.assert_array_equal(prim >= 0, hit)
    np.testing.assert_array_equal(prim[hit], expected[prim0[hit]])
    # relative to t, and for short hits to the coordinates' magnitude (~10): the flat triangles' corners are
    # rounded to float32 in the world, the instanced ones' in their own space (and the ray transformed to it)
    np.testing.assert_allclose(t[hit], t0[hit], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(u[hit], u0[hit], atol=1e-4)
    np.testing.assert_allclose(v[hit], v0[hit], atol=1e-4)
    np.testing.assert_array_equal(t[~hit], tmax[~hit])
    np.testing.assert_array_equal(blocked, blocked0)


def test_an_empty_scene_misses_everything():
    rng = np.random.default_rng(3)
    o, d, tmax = random_rays(rng, 100)
    with Scene(np.zeros((0, 3)), np.zeros((0, 3), int)) as scene:
        prim, t, u, v = scene.intersect(o, d, tmax)
        assert np.all(prim == -1) and np.array_equal(t, tmax)
        assert not np.any(scene.occluded(o, d, tmax))
        assert scene.intersect(o[:0], d[:0])[0].shape == (0,)


def test_a_scene_of_instances_alone():
    """No world triangles (the instances are then geomIDs 0...), one instance of an empty prototype."""
    sphere_v, sphere_f = icosphere(1.0, subdivisions=1)
    matrices = np.zeros((3, 3, 4), np.float32)
    matrices[:, :, :3] = np.eye(3)
    matrices[:, 0, 3] = [0.0, 5.0, 10.0]
    with Scene(sphere_v, sphere_f, prototypes=[(0, len(sphere_f)), (0, 0)],
               instances=([0, 1, 0], matrices)) as scene:
        nt = len(sphere_f)
        o = np.array([[0, 0, 5], [5, 0, 5], [10, 0, 5], [20, 0, 5]], np.float32)
        d = np.array([[0, 0, -1]] * 4, np.float32)
        prim, t, u, v = scene.intersect(o, d)
        assert prim[1] == -1 and prim[3] == -1
        assert nt <= prim[0] < 2 * nt and 3 * nt <= prim[2] < 4 * nt
        assert prim[0] == prim[2] - 2 * nt                          # the same triangle of the same prototype
        np.testing.assert_allclose(t[[0, 2]], 4.0, rtol=2e-2)       # the sphere's top, a little below the pole
        np.testing.assert_array_equal(scene.occluded(o, d, 100.0), [True, False, True, False])
        np.testing.assert_array_equal(scene.occluded(o, d, 3.9), [False] * 4)


def test_a_closed_scene_is_refused():
    scene = Scene(np.eye(3), [[0, 1, 2]], world=(0, 1))
    scene.close()
    scene.close()
    with pytest.raises(embree.EmbreeError):
        scene.intersect(np.zeros((1, 3)), np.array([[0, 0, 1.0]]))


def test_the_kernels_release_the_gil():
    """While one thread traces, another runs Python: its longest wait is far shorter than the trace (had the
    kernel held the GIL, it would have waited for the whole of it; the GIL's switch interval, 5 ms, is its wait
    at the thread's start). Two threads then trace side by side
    (their speed-up on free cores is bench/rays_native.py's to measure: other processes share these)."""
    rng = np.random.default_rng(4)
    positions, triangles = random_soup(rng, 20000)
    o, d, tmax = random_rays(rng, 300000)
    with Scene(positions, triangles, world=(0, len(triangles))) as scene:
        expected = scene.intersect(o, d, tmax)[0]
        start = time.perf_counter()
        scene.occluded(o, d, tmax)
        alone = time.perf_counter() - start
        for query in (scene.intersect, scene.occluded):
            tracer = threading.Thread(target=query, args=(o, d, tmax))
            last, longest = time.perf_counter(), 0.0
            tracer.start()
            while tracer.is_alive():
                now = time.perf_counter()
                longest, last = max(longest, now - last), now
            tracer.join()
            assert longest < 0.25 * alone, (query.__name__, longest, alone)
        results = []
        threads = [threading.Thread(target=lambda: results.append(scene.intersect(o, d, tmax)[0])) for _ in range(2)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    assert len(results) == 2 and all(np.array_equal(r, expected) for r in results)
