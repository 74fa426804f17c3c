"""The noise of each pass: two renders of a benchmark scene that differ only in their seed.

    ./dev python bench/noise.py [--scene cornell_box] [--photons 800000] [--samples 128] [--gather 1]

Renders the scene (bench/benchmark.py's, at 128 x 128) twice through Blender
with seeds 1 and 2, and prints per pass the RMS of the two renders'
difference over sqrt(2) (one render's noise, photons included: the seed
decides both the photons and the camera's samples), as a share of the
reference's mean brightness, and Combined's relative RMSE against the
reference.
"""

import argparse
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import benchmark  # noqa: E402  (sets the paths of the engine and of the test helpers)

PASSES = ("Combined", "Direct", "Indirect", "Specular", "Caustics", "Emission")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="cornell_box", choices=list(benchmark.SCENES))
    parser.add_argument("--photons", type=int, default=800_000, help="photons per map")
    parser.add_argument("--samples", type=int, default=128)
    parser.add_argument("--gather", type=int, default=1, help="final gather rays per sample")
    args = parser.parse_args()

    import bpy
    import blend
    import photon_engine
    photon_engine.register()
    reference, what, _ = benchmark.find_reference(args.scene, benchmark.SIZE)
    scene = benchmark.build(args.scene, benchmark.SIZE)
    benchmark.use_ours(scene, args.photons, args.photons, args.gather, args.samples)
    tmp = tempfile.mkdtemp()
    renders = []
    for seed in (1, 2):
        scene.photon_map.seed = seed
        start = time.perf_counter()
        renders.append(blend.render_passes(bpy, scene, os.path.join(tmp, f"seed{seed}.exr"), "PHOTON_MAP"))
        print(f"seed {seed}: {time.perf_counter() - start:.2f} s", flush=True)
    mean = float(reference.mean())
    print(f"{args.scene}, {args.photons:,} photons, {args.gather} gather, {args.samples} spp; against {what}")
    for name in PASSES:
        a, b = (r[name][..., :3].astype(np.float64) for r in renders)
        if not (a.any() or b.any()):
            continue
        noise = np.sqrt(np.mean((a - b) ** 2) / 2.0) / mean
        print(f"  {name:10s} mean {a.mean() / mean:.4f} of the reference's, noise {noise:.4f}")
    combined = renders[0]["Combined"][..., :3]
    print(f"  Combined's relative RMSE against the reference: {np.sqrt(np.mean((combined - reference) ** 2)) / mean:.4f}")


if __name__ == "__main__":
    main()
