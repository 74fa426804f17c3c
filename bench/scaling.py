"""Time and memory of a Photon Map render against photon count and against pixel count.

    ./dev python bench/scaling.py [--quick]

Renders the Cornell box sample in the core (no Blender in the measured
process): once per photon count, 1e5 to 1e7 global photons with a small
camera pass (64 x 64, 1 sample, 1 gather ray), and once per image size,
128^2 to 1024^2 pixels with 200,000 photons, 4 samples and 1 gather ray.
Each point runs in a fresh process: after a small first render (which sets
up thread pools and Embree's and the allocator's arenas, reported as the
fixed cost), the render's peak memory is the largest resident memory seen
during it (sampled every millisecond) less the resident memory before it.
Writes bench/scaling.md. --quick stops at 1e6 photons and 256^2 pixels.
"""

import argparse
import json
import os
import pickle
import resource
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

PHOTONS = (100_000, 300_000, 1_000_000, 3_000_000, 10_000_000)
PIXELS = (128, 256, 512, 1024)
QUICK_PHOTONS, QUICK_PIXELS = PHOTONS[:3], PIXELS[:2]
PHOTON_POINT = dict(size=64, samples=1, gather=1)      # per photon count
PIXEL_POINT = dict(photons=200_000, samples=4, gather=1)  # per image size


def rss_mib():
    """Resident memory now, MiB (Linux)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20


def peak_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # KiB on Linux


class Monitor:
    """The largest resident memory seen, sampled every millisecond on a thread of its own."""

    def __init__(self):
        import threading
        self.peak = rss_mib()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.wait(0.001):
            self.peak = max(self.peak, rss_mib())

    def stop(self):
        self._stop.set()
        self._thread.join()
        return max(self.peak, rss_mib())


def export_scene(path):
    """The Cornell box sample as a core Scene, pickled to `path` (the only step that needs Blender)."""
    import bpy
    import photon_engine
    from photon_engine.blender import export
    photon_engine.register()
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "sample_blends", "cornell_box.blend"))
    scene, _ = export.scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    with open(path, "wb") as f:
        pickle.dump(scene, f)


def measure(scene_path, size, photons, samples, gather):
    """One render in this process: its stats and memory, as a dict."""
    from dataclasses import replace

    import numpy as np
    from photon_engine import core
    from photon_engine.core.scene.records import Settings
    with open(scene_path, "rb") as f:
        scene = pickle.load(f)
    # the sample is square, and its projection does not depend on the pixel count
    assert scene.camera.width == scene.camera.height
    scene = replace(scene, camera=replace(scene.camera, width=size, height=size))
    settings = Settings(global_photons=photons, caustic_photons=0, samples=samples, final_gather_rays=gather)
    # A first small render sets up what every render shares (thread pools, Embree's and the allocator's
    # arenas): measured apart, as the fixed cost.
    start_rss = rss_mib()
    core.render(replace(scene, camera=replace(scene.camera, width=16, height=16)),
                replace(settings, global_photons=1000, samples=1))
    fixed = peak_mib() - start_rss
    before = rss_mib()
    monitor = Monitor()
    start = time.perf_counter()
    out = core.render(scene, settings)
    wall = time.perf_counter() - start
    peak = monitor.stop()
    s = out.stats.as_dict()   # the figures by name
    images = sum(image.nbytes for image in out.passes.values())
    return {"size": size, "pixels": size * size, "photons": photons, "samples": samples, "gather": gather,
            "wall": wall, "tracing": s.get("global_seconds", 0.0),
            # the builds run on every thread: their counter is thread-seconds
            "kd_build": s.get("seconds_photons_kdtree_build", 0.0) / s["threads"],
            "photon_stage": s.get("seconds_photons", 0.0), "camera": s.get("seconds_camera", 0.0),
            "stored": int(s.get("global_stored", 0)), "map_mib": s.get("global_bytes", 0) / 2 ** 20,
            "passes_mib": images / 2 ** 20, "rss_before": before, "peak": peak, "fixed": fixed, "rays": s["rays"], "threads": s["threads"],
            "counter_types": {key: type(s[key]).__name__ for key in ("rays", "global_emitted", "global_stored",
                                                                      "global_bounces") if key in s},
            "finite": bool(all(np.isfinite(image).all() for image in out.passes.values()))}


def run_point(scene_path, **point):
    command = [sys.executable, os.path.abspath(__file__), "--point", scene_path, json.dumps(point)]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"error: the point {point} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--point", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.point:
        print(json.dumps(measure(args.point[0], **json.loads(args.point[1]))))
        return

    scene_path = os.path.join(tempfile.mkdtemp(), "cornell_box.pickle")
    export_scene(scene_path)
    photon_counts = QUICK_PHOTONS if args.quick else PHOTONS
    sizes = QUICK_PIXELS if args.quick else PIXELS
    by_photons, by_pixels = [], []
    for photons in photon_counts:
        r = run_point(scene_path, photons=photons, **PHOTON_POINT)
        by_photons.append(r)
        print(f"{photons:>10,} photons: {r['wall']:.2f} s, peak +{r['peak'] - r['rss_before']:.0f} MiB "
              f"(map {r['map_mib']:.0f} MiB)", flush=True)
    for size in sizes:
        r = run_point(scene_path, size=size, **PIXEL_POINT)
        by_pixels.append(r)
        print(f"{size:>5} x {size}: {r['wall']:.2f} s, peak +{r['peak'] - r['rss_before']:.0f} MiB "
              f"(passes {r['passes_mib']:.0f} MiB)", flush=True)
    write(by_photons, by_pixels, args.quick)
    print("wrote bench/scaling.md")


def write(by_photons, by_pixels, quick):
    sys.path.insert(0, HERE)
    from benchmark import source_version
    threads = (by_photons or by_pixels)[0]["threads"]
    fixed = max(r["fixed"] for r in by_photons + by_pixels)
    lines = ["# Scaling: time and memory against photons and pixels", "",
             f"Made by `./dev python bench/scaling.py{' --quick' if quick else ''}` on {os.cpu_count()} cores "
             f"({threads} render threads; {source_version()}): the Cornell box sample in the core, each point in "
             "a fresh process. "
             "*Peak memory* is the largest resident memory seen during the render (sampled every millisecond) "
             "less the resident memory before it, after a small first render in the same process (which sets up "
             f"thread pools and Embree's and the allocator's arenas: {fixed:.0f} MiB at most): it holds the photon "
             "map, the kd-tree, the irradiance cache, the passes and every temporary.", "",
             f"## Against photon count ({PHOTON_POINT['size']} x {PHOTON_POINT['size']} pixels, "
             f"{PHOTON_POINT['samples']} sample, {PHOTON_POINT['gather']} gather ray)", "",
             "| photons emitted | stored | wall s | tracing s | kd-tree build s | photon stage s | camera s "
             "| map MiB | peak memory MiB | peak bytes per stored photon |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in by_photons:
        peak = r["peak"] - r["rss_before"]
        lines.append(f"| {r['photons']:,} | {r['stored']:,} | {r['wall']:.2f} | {r['tracing']:.2f} | "
                     f"{r['kd_build']:.2f} | {r['photon_stage']:.2f} | {r['camera']:.2f} | {r['map_mib']:.0f} | "
                     f"{peak:.0f} | {peak * 2 ** 20 / max(r['stored'], 1):.0f} |")
    lines += ["", f"## Against pixel count ({PIXEL_POINT['photons']:,} photons, {PIXEL_POINT['samples']} samples, "
              f"{PIXEL_POINT['gather']} gather ray)", "",
              "| pixels | wall s | camera s | camera us per pixel sample | rays | passes MiB | peak memory MiB "
              "| peak bytes per pixel |", "|---|---|---|---|---|---|---|---|"]
    for r in by_pixels:
        peak = r["peak"] - r["rss_before"]
        lines.append(f"| {r['size']} x {r['size']} | {r['wall']:.2f} | {r['camera']:.2f} | "
                     f"{1e6 * r['camera'] / (r['pixels'] * r['samples']):.2f} | {r['rays']:,} | "
                     f"{r['passes_mib']:.0f} | {peak:.0f} | {peak * 2 ** 20 / r['pixels']:.0f} |")
    types = sorted({f"{k}: {v}" for r in by_photons + by_pixels for k, v in r["counter_types"].items()})
    finite = all(r["finite"] for r in by_photons + by_pixels)
    lines += ["", f"Counters in the stats: {', '.join(types)} (Python int is unbounded; the core's per-sample and "
              f"per-photon index arrays are int64). Every pass of every point finite: {finite}."]
    with open(os.path.join(HERE, "scaling.md"), "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
