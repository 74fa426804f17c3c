"""What each render preset costs and gives on the sample scenes.

    ./dev python bench/presets.py [--scenes NAME ...]

For each preset (Render Properties > Photons > Presets) and sample scene:
the wall time of a render through Blender at the sample's own resolution
(512 x 512, photon maps traced afresh), and, rendered at 128 x 128 with the
same preset, the error of Combined against the stored converged reference
of bench/benchmark.py (relative RMSE per pixel and of 4 x 4 block means,
and mean brightness / the reference's). Writes bench/presets.md.
"""

import argparse
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import benchmark  # noqa: E402  (puts the repository on sys.path)

SCENES = ("cornell_box", "cornell_spheres")
FULL, SMALL = 512, 128


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=list(SCENES), choices=sorted(benchmark.SCENES))
    args = parser.parse_args()

    import bpy
    import photon_engine
    photon_engine.register()
    from photon_engine.blender import engine
    from photon_engine.blender.properties import PRESETS

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.scenes:
            reference, what, _ = benchmark.find_reference(name, SMALL)
            for key, (label, _, values) in PRESETS.items():
                measured = {}
                for size in (FULL, SMALL):
                    scene = benchmark.build(name, size)
                    for setting, value in values.items():
                        setattr(scene.photon_map, setting, value)
                    engine.map_cache().clear()
                    measured[size] = benchmark.render(bpy, scene, "PHOTON_MAP", os.path.join(tmp, f"{name}.exr"))
                rmse, rmse4, brightness = benchmark.errors(measured[SMALL][1], reference)[:3]
                rows.append((name, label, measured[FULL][0], measured[SMALL][0], rmse, rmse4, brightness, what))
                print(f"{name:16s} {label:11s} {measured[FULL][0]:7.2f} s at {FULL}^2   "
                      f"rel. RMSE {rmse:.4f} (4x4: {rmse4:.4f}), brightness {brightness:.4f} at {SMALL}^2",
                      flush=True)
    write(rows, PRESETS)


def write(rows, presets):
    lines = ["# Render presets: time and error", "",
             "Made by `./dev python bench/presets.py` on the development machine (2 cores). Time: wall seconds of "
             f"a render through Blender at {FULL} x {FULL}, photon maps traced afresh. Error: the same preset at "
             f"{SMALL} x {SMALL}, Combined against the converged reference of `bench/benchmark.py`.", "",
             "| preset | settings |", "|---|---|"]
    for label, _, values in presets.values():
        lines.append(f"| {label} | " + ", ".join(f"{k} {v:,}" for k, v in values.items()) + " |")
    lines += ["", f"| scene | preset | seconds at {FULL}² | seconds at {SMALL}² | relative RMSE | "
              "relative RMSE, 4x4 means | brightness / reference | reference |", "|---|---|---|---|---|---|---|---|"]
    for name, label, full, small, rmse, rmse4, brightness, what in rows:
        lines.append(f"| {name} | {label} | {full:.2f} | {small:.2f} | {rmse:.4f} | {rmse4:.4f} | {brightness:.4f} "
                     f"| {what} |")
    with open(os.path.join(HERE, "presets.md"), "w") as out:
        out.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
