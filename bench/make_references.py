"""Converged Cycles references for bench/benchmark.py, kept small in bench/reference/.

    ./dev python bench/make_references.py [--scenes NAME ...] [--size 128] [--samples N]

Each reference is Cycles at many samples (per scene below, or --samples),
rendered as two halves with different seeds: their mean is stored as a float
EXR (Combined, RGB), and half their difference measures the stored image's own
noise (relative RMSE against its mean), so the benchmark can say how far down
an error can be measured. bench/reference/references.json lists the files.
The white furnace needs none: its value is known in closed form.
"""

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import benchmark  # noqa: E402  (sets up the import paths)

# Samples per reference. The caustic ring's light reaches the floor through the mirror
# with a small probability per path, so it needs the most; under the sharp sun, 25 times smaller in
# solid angle, most of all.
SAMPLES = {"cornell_box": 32768, "cornell_spheres": 16384, "metal_ring": 16384, "metal_ring_sharp": 65536,
           "window_room": 32768}
SEEDS = (1001, 2002)


def make(bpy, name, size, samples, tmp):
    from photon_engine.core.rendering import film
    scene = benchmark.build(name, size)
    halves = []
    started = time.perf_counter()
    for seed in SEEDS:
        benchmark.use_cycles(scene, samples // 2)
        scene.cycles.seed = seed
        _, image = benchmark.render(bpy, scene, "CYCLES", os.path.join(tmp, f"{name}_{seed}.exr"))
        halves.append(image.astype(np.float64))
    seconds = time.perf_counter() - started
    image = (0.5 * (halves[0] + halves[1])).astype(np.float32)
    own = float(np.sqrt(np.mean((halves[0] - halves[1]) ** 2)) / 2.0 / image.mean())
    path = benchmark.reference_path(name, size, samples)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    film.write_exr(path, {"Combined": image})
    return {"file": os.path.basename(path), "samples": samples, "seeds": list(SEEDS), "relative_rmse": own,
            "seconds": round(seconds, 1)}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=list(SAMPLES), choices=list(SAMPLES))
    parser.add_argument("--size", type=int, default=benchmark.SIZE)
    parser.add_argument("--samples", type=int, help="samples of every reference (default: per scene)")
    args = parser.parse_args()

    import bpy
    import photon_engine
    photon_engine.register()
    index_path = os.path.join(HERE, "reference", "references.json")
    index = json.load(open(index_path)) if os.path.exists(index_path) else {}
    tmp = tempfile.mkdtemp()
    for name in args.scenes:
        samples = args.samples or SAMPLES[name]
        key = f"{name}_{args.size}px"
        old = index.get(key)
        entry = make(bpy, name, args.size, samples, tmp)
        if old is not None and old["file"] != entry["file"]:
            stale = os.path.join(HERE, "reference", old["file"])
            if os.path.exists(stale):
                os.remove(stale)
        index[key] = entry
        with open(index_path, "w") as f:
            json.dump(index, f, indent=1, sort_keys=True)
            f.write("\n")
        print(f"{name}: Cycles {samples} samples in {entry['seconds']:.0f} s -> bench/reference/{entry['file']} "
              f"(its own relative RMSE {entry['relative_rmse']:.4f})", flush=True)


if __name__ == "__main__":
    main()
