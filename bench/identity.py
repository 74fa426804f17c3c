"""Digests of every sample scene's passes, to show that a change leaves the images bit for bit the same.

    ./dev python bench/identity.py [--size 96] [--seeds 1 2] [--threads 1 2] [--out digests.json]
    ./dev python bench/identity.py --compare before.json after.json

Renders each .blend of sample_blends/ through the command line's code (the
bpy module, the engine's export and render), at a small size and two
progressive passes, for each seed and each thread count (a fresh process per
thread count: PHOTON_MAP_THREADS is read at start-up), and prints a SHA-256
of every pass's float32 pixels as the engine hands them to Blender, and of the
written EXR's channels. `--compare` lists the passes whose digests differ
between two such files (exit 1 when any does).
"""

import argparse
import glob
import hashlib
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if "--root" in sys.argv:     # the checkout to render (another worktree): its engine and its samples
    ROOT = os.path.abspath(sys.argv[sys.argv.index("--root") + 1])


def _digest(array):
    import numpy as np
    return hashlib.sha256(np.ascontiguousarray(array, np.float32).tobytes()).hexdigest()[:16]


def _digests(path):
    """{channel: sha256} of a multilayer EXR's channels."""
    import OpenEXR
    digests = {}
    with OpenEXR.File(path, separate_channels=True) as exr:
        for name, channel in sorted(exr.channels().items()):
            digests[name] = _digest(channel.pixels)
    return digests


def _render_all(size, seeds, out_dir):
    """Renders every sample at every seed in this process; {scene/seed: {channel: digest}}."""
    sys.path.insert(0, ROOT)
    from photon_engine.__main__ import main
    from photon_engine.blender import engine
    written = []
    write_passes = engine.write_passes

    def digesting(result, passes):
        """The engine's own write of the passes into Blender's result, with a digest of every pass kept."""
        written.append({f"pass {name}": _digest(value) for name, value in sorted(passes.items())})
        return write_passes(result, passes)

    engine.write_passes = digesting
    results = {}
    for blend in sorted(glob.glob(os.path.join(ROOT, "sample_blends", "*.blend"))):
        name = os.path.splitext(os.path.basename(blend))[0]
        for seed in seeds:
            out = os.path.join(out_dir, f"{name}_{seed}")
            code = main(["render", blend, "-o", out, "-q", "--set", f"render.resolution_x={size}",
                         "--set", f"render.resolution_y={size}", "--set", "render.resolution_percentage=100",
                         "--set", f"photon_map.seed={seed}", "--set", "photon_map.passes=2",
                         "--set", "photon_map.time_limit=0"])
            # every pass as the core made it (the last write is the render's image), and the EXR's channels
            results[f"{name}/seed {seed}"] = ({**written[-1], **_digests(out + ".exr")} if code == 0
                                              else {"failed": str(code)})
    return results


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=96)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--out", default=None, help="write the digests to this JSON file")
    parser.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"))
    parser.add_argument("--root", default=ROOT, help="the checkout whose engine renders (default: this one)")
    parser.add_argument("--child", type=str, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()

    if args.compare:
        before, after = (json.load(open(path)) for path in args.compare)
        for key in sorted(set(before) ^ set(after)):     # a sample added or removed since: nothing to compare
            print(f"only in {'the first' if key in before else 'the second'}: {key}")
        common = sorted(set(before) & set(after))
        differ = [(key, channel) for key in common
                  for channel in sorted(set(before[key]) | set(after[key]))
                  if before[key].get(channel) != after[key].get(channel)]
        for key, channel in differ:
            print(f"differs: {key} {channel}")
        print(f"{len(differ)} of {sum(len(after[key]) for key in common)} channels differ")
        return 1 if differ else 0

    if args.child:
        with tempfile.TemporaryDirectory() as out_dir:
            results = _render_all(args.size, args.seeds, out_dir)
        with open(args.child, "w") as handle:
            json.dump(results, handle)
        from photon_engine.blender import compat
        compat.exit_before_finalizing(0)
        return 0

    everything = {}
    for threads in args.threads:
        with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as handle:
            child = handle.name
        env = dict(os.environ, PHOTON_MAP_THREADS=str(threads))
        subprocess.run([sys.executable, __file__, "--child", child, "--root", ROOT, "--size", str(args.size),
                        "--seeds", *map(str, args.seeds)], env=env, check=True)
        for key, value in json.load(open(child)).items():
            everything[f"{key}/threads {threads}"] = value
        os.unlink(child)
    for key, value in everything.items():
        print(key, " ".join(f"{c}={d}" for c, d in value.items()))
    # a seed's image does not depend on the thread count
    for key in everything:
        if key.endswith("/threads 1"):
            for other in args.threads[1:]:
                twin = key[:-len("1")] + str(other)
                if everything.get(twin) != everything[key]:
                    print(f"note: {key[:-len('/threads 1')]} differs between 1 and {other} threads")
    if args.out:
        with open(args.out, "w") as handle:
            json.dump(everything, handle, indent=1, sort_keys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
