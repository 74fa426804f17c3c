"""Error against time, Photon Map against Cycles, on the diffuse Cornell box and the glass-and-mirror box.

    ./dev python bench/error_vs_time.py [--size 128] [--reference-samples 4096] [--scenes cornell_box cornell_spheres]

In one run on one machine: each scene is rendered by Cycles at a ladder of
samples and by Photon Map at a ladder of (photons, gather rays, samples); each
image's Combined is compared with a converged reference, Cycles at
--reference-samples (made on the first run and kept in bench/reference/ as a
small float EXR, keyed by scene, size and samples). Wall time is that of
Blender's render call for both engines. Writes bench/error_vs_time.md (the
table) and bench/error_vs_time.png (log-log error against time), and prints
per scene Cycles' error / ours at equal time, interpolated on both curves.
"""

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [ROOT, os.path.join(ROOT, "sample_blends"), os.path.join(ROOT, "tests")]

CYCLES_LADDER = (8, 16, 32, 64, 128, 256)
# (global photons, caustic photons, final gather rays, samples per pixel)
OURS_LADDER = ((25_000, 25_000, 1, 8), (50_000, 50_000, 1, 16), (100_000, 100_000, 1, 32), (200_000, 200_000, 1, 64),
               (400_000, 400_000, 1, 128), (800_000, 800_000, 2, 128))


def render(bpy, scene, engine, path):
    import blend
    start = time.perf_counter()
    passes = blend.render_passes(bpy, scene, path, engine)
    return time.perf_counter() - start, passes["Combined"][..., :3]


def errors(image, reference):
    import blend
    mean = float(reference.mean())
    down = blend.block_means(image, 4), blend.block_means(reference, 4)
    return (float(np.sqrt(np.mean((image - reference) ** 2))) / mean,
            float(np.sqrt(np.mean((down[0] - down[1]) ** 2))) / mean,
            float(image.mean()) / mean)


def reference_image(bpy, scene, name, size, samples, tmp):
    from photon_engine.core import film
    import blend
    path = os.path.join(HERE, "reference", f"{name}_{size}px_{samples}spp.exr")
    if os.path.exists(path):
        return film.passes_from_channels(film.read_exr(path))["Combined"]
    blend.use_cycles(scene, samples, seed=12345, bounces=64)
    seconds, image = render(bpy, scene, "CYCLES", os.path.join(tmp, "reference.exr"))
    print(f"  reference: Cycles {samples} samples in {seconds:.0f} s -> {os.path.relpath(path, ROOT)}")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    film.write_exr(path, {"Combined": image})
    return image


def equal_time_ratio(cycles, ours):
    """Cycles' error / ours at the geometric middle of the times both ladders cover (log-log interpolation)."""
    tc, ec = np.log([r[0] for r in cycles]), np.log([r[1] for r in cycles])
    to, eo = np.log([r[0] for r in ours]), np.log([r[1] for r in ours])
    lo, hi = max(tc.min(), to.min()), min(tc.max(), to.max())
    if lo >= hi:
        return None, None
    t = 0.5 * (lo + hi)
    oc, oo = np.argsort(tc), np.argsort(to)
    ratio = float(np.exp(np.interp(t, tc[oc], ec[oc]) - np.interp(t, to[oo], eo[oo])))
    return ratio, float(np.exp(t))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--reference-samples", type=int, default=4096)
    parser.add_argument("--scenes", nargs="+", default=["cornell_box", "cornell_spheres"])
    args = parser.parse_args()

    import tempfile
    import bpy
    import blend
    import make_samples
    import photon_engine
    photon_engine.register()
    tmp = tempfile.mkdtemp()
    results = {}
    for name in args.scenes:
        print(f"{name} at {args.size} x {args.size}")
        scene = make_samples.SAMPLES[name](resolution=args.size)
        reference = reference_image(bpy, scene, name, args.size, args.reference_samples, tmp)
        rows = []
        for spp in CYCLES_LADDER:
            blend.use_cycles(scene, spp, seed=1, bounces=64)
            seconds, image = render(bpy, scene, "CYCLES", os.path.join(tmp, "cycles.exr"))
            rows.append(("Cycles", f"{spp} samples", seconds) + errors(image, reference))
            print(f"  Cycles {spp:4d} samples: {seconds:6.2f} s, relative RMSE {rows[-1][3]:.4f}")
        for global_photons, caustic_photons, gather, spp in OURS_LADDER:
            pm = scene.photon_map
            pm.global_photons, pm.caustic_photons, pm.final_gather_rays, pm.samples = (global_photons, caustic_photons,
                                                                                         gather, spp)
            seconds, image = render(bpy, scene, "PHOTON_MAP", os.path.join(tmp, "ours.exr"))
            label = f"{global_photons // 1000}k+{caustic_photons // 1000}k photons, {gather} gather, {spp} samples"
            rows.append(("Photon Map", label, seconds) + errors(image, reference))
            print(f"  Photon Map {label}: {seconds:6.2f} s, relative RMSE {rows[-1][3]:.4f}")
        results[name] = rows

    lines = [f"Scene size {args.size} x {args.size}; reference: Cycles {args.reference_samples} samples, 64 bounces. "
             "Errors relative to the reference's mean.", "",
             "| scene | engine | settings | wall s | rel. RMSE | rel. RMSE 4x4 | mean / reference |",
             "|---|---|---|---|---|---|---|"]
    summary = []
    for name, rows in results.items():
        for engine, label, seconds, rmse, rmse4, ratio in rows:
            lines.append(f"| {name} | {engine} | {label} | {seconds:.2f} | {rmse:.4f} | {rmse4:.4f} | {ratio:.4f} |")
        cycles = [(r[2], r[3]) for r in rows if r[0] == "Cycles"]
        ours = [(r[2], r[3]) for r in rows if r[0] == "Photon Map"]
        ratio, at = equal_time_ratio(cycles, ours)
        if ratio is None:
            summary.append(f"{name}: the two ladders' times do not overlap")
        else:
            summary.append(f"{name}: at {at:.1f} s, Cycles' RMSE / ours = {ratio:.2f} "
                           f"(mean squared error ratio {ratio ** 2:.1f})")
    lines += [""] + [f"- {line}" for line in summary]
    with open(os.path.join(HERE, "error_vs_time.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    plot(results, os.path.join(HERE, "error_vs_time.png"))
    print("\n".join(summary))
    print("wrote bench/error_vs_time.md and bench/error_vs_time.png")


def plot(results, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 5))
    styles = {"Cycles": "o--", "Photon Map": "s-"}
    for name, rows in results.items():
        for engine in ("Cycles", "Photon Map"):
            pts = sorted((r[2], r[3]) for r in rows if r[0] == engine)
            ax.loglog([p[0] for p in pts], [p[1] for p in pts], styles[engine], label=f"{engine}, {name}")
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("relative RMSE against the reference")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
