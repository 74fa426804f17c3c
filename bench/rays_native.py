"""Rays per second on one thread: embreex against the Embree scene built through Embree's C API (rays/embree.py).

    ./dev python bench/rays_native.py [--rays 200000] [--repeat 3] [--triangles 100000] [--instances 10000]

1. Flat: a soup of random triangles, the same rays through embreex's EmbreeScene.run and through
   embree.Scene with every triangle in the world geometry (the results are checked to be equal).
2. Instanced: a UV sphere of 2,000 triangles placed by 10,000 instances (random rotations, non-uniform
   scales, positions over a 200 x 200 field) on a ground quad, through embree.Scene's instances and through
   embreex with the same triangles flattened into the world.

Nearest hits and occlusion are timed on the calling thread, the four runs interleaved (best of the repeats),
then two threads trace at once (with the CPU time the process took over that time: two cores' worth where
they run side by side). Each scene's build time and
memory are printed: the process's resident memory grown by building it (Linux, after malloc_trim), and for
the native scenes the bytes Embree's own memory monitor counts (a separate build, which the monitor slows).
"""

import argparse
import gc
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from photon_engine.core.kernels import native  # noqa: E402
from photon_engine.core.rays import embree  # noqa: E402


def rss():
    """Resident bytes of this process (Linux), or None."""
    try:
        with open("/proc/self/statm") as statm:
            return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        return None


def settled_rss():
    gc.collect()
    trim = native.malloc_trim()
    if trim is not None:
        trim(0)
    return rss()


def megabytes(n):
    return "n/a" if n is None else f"{n / 2 ** 20:.0f} MB"


def random_soup(rng, n):
    centers = rng.uniform(-1, 1, (n, 1, 3))
    corners = (centers + rng.normal(0, 0.02, (n, 3, 3))).astype(np.float32)
    return corners.reshape(-1, 3), np.arange(3 * n, dtype=np.int32).reshape(n, 3)


def uv_sphere(segments=40, rings=26):
    """2 * segments * (rings - 1) triangles (2,000 by default), radius 1."""
    theta = np.linspace(0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([np.sin(theta)[:, None] * np.cos(phi), np.sin(theta)[:, None] * np.sin(phi),
                     np.repeat(np.cos(theta)[:, None], segments, 1)], -1).reshape(-1, 3)
    v = np.concatenate([[[0, 0, 1]], ring, [[0, 0, -1]]])
    faces = []
    s = segments
    for j in range(s):
        faces.append((0, 1 + j, 1 + (j + 1) % s))
    for r in range(rings - 2):
        for j in range(s):
            a, b = 1 + r * s + j, 1 + r * s + (j + 1) % s
            faces += [(a, a + s, b + s), (a, b + s, b)]
    south = len(v) - 1
    for j in range(s):
        faces.append((1 + (rings - 2) * s + j, south, 1 + (rings - 2) * s + (j + 1) % s))
    return v.astype(np.float32), np.array(faces, np.int32)


def random_matrices(rng, n, field):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    rotation = np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                         np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                         np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], 1)
    scale = rng.uniform(0.5, 1.5, (n, 1, 3))
    translation = np.stack([rng.uniform(-field, field, n), rng.uniform(-field, field, n), rng.uniform(0.5, 2.0, n)], 1)
    return np.concatenate([rotation * scale, translation[:, :, None]], axis=2).astype(np.float32)


def best(function, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def embreex_scene(positions, triangles):
    rtcore_scene, TriangleMesh = native.embree()
    before = settled_rss()
    start = time.perf_counter()
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, positions, triangles)
    scene.run(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32), query="OCCLUDED")  # commits
    seconds = time.perf_counter() - start
    grown = settled_rss()
    return scene, seconds, None if before is None else grown - before


def native_scene(repeat_for_memory=True, **arguments):
    before = settled_rss()
    start = time.perf_counter()
    scene = embree.Scene(**arguments)
    seconds = time.perf_counter() - start
    grown = settled_rss()
    counted = None
    if repeat_for_memory:
        with embree.Scene(memory=True, **arguments) as measured:
            counted = measured.embree_bytes
    return scene, seconds, None if before is None else grown - before, counted


def two_threads(query, o, d, tmax):
    """(seconds, the process's CPU seconds over them) for two threads each running query over all the rays
    at once: about 2 where both run side by side on free cores, at most 1 were they taking turns."""
    import threading
    threads = [threading.Thread(target=query, args=(o, d, tmax)) for _ in range(2)]
    start, cpu = time.perf_counter(), time.process_time()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    seconds = time.perf_counter() - start
    return seconds, (time.process_time() - cpu) / seconds


def compare(title, rays, repeat, old, new):
    o, d, tmax = rays
    n = len(o)
    ex_scene, ex_build, ex_memory = old
    nat_scene, nat_build, nat_memory, nat_counted = new
    nat_scene.intersect(o[:16], d[:16], tmax[:16])     # compiled or loaded before timing
    nat_scene.occluded(o[:16], d[:16], tmax[:16])
    runs = {
        "embreex intersect": lambda: ex_scene.run(o, d, dists=tmax.copy(), output=1),
        "native intersect": lambda: nat_scene.intersect(o, d, tmax),
        "embreex occluded": lambda: ex_scene.run(o, d, dists=tmax.copy(), query="OCCLUDED"),
        "native occluded": lambda: nat_scene.occluded(o, d, tmax),
    }
    # interleaved, best of the runs: other processes come and go on a shared machine
    seconds = {name: np.inf for name in runs}
    for _ in range(repeat):
        for name, run in runs.items():
            seconds[name] = min(seconds[name], best(run, 1))
    both, busy = min(two_threads(nat_scene.intersect, o, d, tmax) for _ in range(repeat))
    hits = ex_scene.run(o, d, dists=tmax.copy(), output=1)
    prim = nat_scene.intersect(o, d, tmax)[0]
    same = np.array_equal(prim >= 0, hits["primID"] >= 0)
    rate = {name: n / s / 1e6 for name, s in seconds.items()}
    print(f"\n{title}: {n} rays, {np.mean(hits['primID'] >= 0):.0%} hit; same hits and misses: {same}")
    print(f"  {'':10s} {'intersect':>14s} {'occluded':>14s} {'build':>8s} {'RSS growth':>11s} {'Embree counted':>15s}")
    print(f"  {'embreex':10s} {rate['embreex intersect']:9.3f} Mray/s {rate['embreex occluded']:9.3f} Mray/s "
          f"{ex_build:7.2f}s {megabytes(ex_memory):>11s} {'':>15s}")
    print(f"  {'native':10s} {rate['native intersect']:9.3f} Mray/s {rate['native occluded']:9.3f} Mray/s "
          f"{nat_build:7.2f}s {megabytes(nat_memory):>11s} {megabytes(nat_counted):>15s}")
    print(f"  native / embreex: intersect {seconds['embreex intersect'] / seconds['native intersect']:.2f}x, "
          f"occluded {seconds['embreex occluded'] / seconds['native occluded']:.2f}x; native intersect on two "
          f"threads at once: {2 * n / both / 1e6:.3f} Mray/s ({2 * seconds['native intersect'] / both:.2f}x one, "
          f"{busy:.2f} cores busy)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rays", type=int, default=200_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--triangles", type=int, default=100_000)
    parser.add_argument("--instances", type=int, default=10_000)
    args = parser.parse_args()
    rng = np.random.default_rng(7)
    library = embree.library()
    print(f"Embree library: {library.path}")

    # 1. flat soup
    positions, triangles = random_soup(rng, args.triangles)
    n = args.rays
    o = rng.uniform(-1.5, 1.5, (n, 3)).astype(np.float32)
    d = rng.normal(size=(n, 3))
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    tmax = np.full(n, 1e30, np.float32)
    old = embreex_scene(positions, triangles)
    new = native_scene(positions=positions, triangles=triangles, world=(0, len(triangles)))
    compare(f"flat soup of {args.triangles} triangles", (o, d, tmax), args.repeat, old, new)
    del old, new

    # 2. instances of a 2,000-triangle sphere on a ground quad
    sphere_v, sphere_f = uv_sphere()
    field = 100.0
    ground_v = np.array([[-field, -field, 0], [field, -field, 0], [field, field, 0], [-field, field, 0]], np.float32)
    ground_f = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    positions = np.concatenate([sphere_v, ground_v])
    triangles = np.concatenate([sphere_f, ground_f + len(sphere_v)])
    matrices = random_matrices(rng, args.instances, field)
    o = np.stack([rng.uniform(-field, field, n), rng.uniform(-field, field, n), rng.uniform(3, 10, n)], 1)
    o = o.astype(np.float32)
    d = rng.normal(size=(n, 3))
    d[:, 2] = -np.abs(d[:, 2]) - 0.2
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    # the flattened equivalent: every instance's triangles in world space (float64 transforms)
    local = sphere_v.astype(np.float64)
    m = matrices.astype(np.float64)
    flat_v = np.concatenate([(local @ m[k, :, :3].T + m[k, :, 3]).astype(np.float32) for k in range(len(m))]
                            + [ground_v])
    count = len(sphere_v)
    flat_f = np.concatenate([sphere_f + k * count for k in range(len(m))] + [ground_f + len(m) * count])
    print(f"\ninstanced: {args.instances} instances of {len(sphere_f)} triangles ({len(flat_f)} flattened)")
    old = embreex_scene(flat_v, flat_f)
    new = native_scene(positions=positions, triangles=triangles, world=(len(sphere_f), 2),
                       prototypes=[(0, len(sphere_f))], instances=(np.zeros(len(m), np.int32), matrices))
    compare("instanced (embreex: flattened)", (o, d, tmax), args.repeat, old, new)


if __name__ == "__main__":
    main()
