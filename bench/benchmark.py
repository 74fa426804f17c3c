"""Error against time, Photon Map against Cycles, on five scenes; and where Photon Map's time goes.

    ./dev python bench/benchmark.py [--quick] [--repeat 2] [--size 128] [--scenes NAME ...]

In one run on one machine, each scene is rendered by Cycles at a ladder of
samples and by Photon Map at a ladder of (photons, gather rays, samples), all
through Blender's render call, whose wall time is the one compared. Each
image's Combined is compared with a converged reference: the closed-form
value for the white furnace; for the other scenes Cycles at many samples,
made once by bench/make_references.py and kept in bench/reference/ as small
float EXRs. Writes

    bench/results.md          per render: wall seconds, relative RMSE, relative RMSE of 4 x 4 block means,
                              mean brightness / the reference's; per Photon Map render, where the time went
    bench/error_vs_time.png   log-log error against time, one panel per scene, one curve per engine
    bench/images.png          per scene: the reference, and each engine's image at the top of its ladder

and prints, per scene, Cycles' error / ours at equal wall time (both curves
interpolated in log-log at the same time, within the span both ladders
cover). Each point is rendered --repeat times and the fastest counts (the
same seed gives the same image). --quick runs three rungs of each ladder, to
check the script. The full run takes about 12 minutes on 2 cores.

Scenes (128 x 128):
    cornell_box      the diffuse Cornell box sample
    cornell_spheres  the box with a mirror and a glass sphere (caustic under the glass)
    metal_ring       the mirror ring under a low sun, the sun widened from 0.5 to 15 degrees: under the
                     sample's 0.5-degree sun a floor point finds the caustic's light through the mirror
                     with a probability of about 1e-5 per path, so no affordable Cycles render converges
    metal_ring_sharp the same ring under a 3-degree sun, the sharpest whose Cycles reference converges in
                     minutes here (a path finds the caustic's light 25 times less often than at 15 degrees)
    furnace          a closed diffuse sphere (albedo 0.8, radius 1 m) with a 10 W point light at its
                     centre, seen from inside: every pixel is rho P / (4 pi^2 R^2 (1 - rho)) exactly
                     (direct light is uniform, and inside a sphere every surface element sees every other
                     one alike, so each bounce multiplies the irradiance by rho)
"""

import argparse
import math
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [ROOT, os.path.join(ROOT, "sample_blends"), os.path.join(ROOT, "tests"),
               os.path.join(ROOT, "tests", "blender")]

SIZE = 128
# Light bounces for both engines: Cycles' bounce limits and Photon Map's max_depth (the camera's mirror and
# glass chain; photon paths end by roulette).
BOUNCES = 64
# Each ladder climbs, doubling, until a rung takes at least this long (wall seconds).
LADDER_SECONDS = 60.0
CYCLES_FIRST = 8                    # samples of Cycles' first rung
# Photon Map: (global photons, caustic photons, final gather rays, samples per pixel, passes). Two single
# passes for the times below a second, then progressive renders of PASS's settings in 1, 2, 4, ... passes.
OURS_SINGLE = ((25_000, 25_000, 1, 4, 1), (50_000, 50_000, 1, 8, 1))
# (Chosen on the glass and mirror box, ladders to 16 s, both maps' radii then shrinking with alpha 2/3:
# per pass 50k + 50k photons and 32 samples gave
# Cycles/ours mean squared error 3.9 to 6.4; 100k + 100k with 32 samples 3.6 to 4.7, with 64 samples 3.0 to
# 4.3, with 16 samples 2.4 to 3.0; 200k + 200k with 16 samples 1.8 to 2.1; 50k + 50k with 4 samples 1.3 to
# 1.7. Its error is mostly in the few pixels of the light's reflections, which take camera samples.)
PASS = (50_000, 50_000, 1, 32)
# The times at which the two engines' errors are compared (within what both ladders cover).
COMPARED_SECONDS = (2.0, 4.0, 8.0, 16.0, 32.0, 60.0)
QUICK_SECONDS = 1.5                 # --quick: ladders up to this

RING_SUN_ANGLE = 15.0                          # degrees
SHARP_SUN_ANGLE = 3.0                          # degrees: the sharp sun a user would set
FURNACE = dict(albedo=0.8, power=10.0, radius=1.0)


# --- scenes --------------------------------------------------------------------------

def furnace_value(albedo, power, radius):
    """Radiance of every wall point of the closed sphere (Blender's point light: intensity P / (4 pi))."""
    return albedo * power / (4.0 * math.pi ** 2 * radius ** 2 * (1.0 - albedo))


def build_furnace(resolution, albedo, power, radius):
    import bpy
    import make_samples
    scene = make_samples.reset()
    scene.name = "White Furnace"
    wall = make_samples.diffuse_material("Wall", (albedo,) * 3)
    # 20,480 flat facets: their centres lie 2e-4 R inside the sphere, far below the noise measured
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=5, radius=radius, location=(0.0, 0.0, 0.0))
    sphere = bpy.context.active_object
    sphere.name = "Sphere"
    sphere.data.materials.append(wall)
    light_data = bpy.data.lights.new("Lamp", "POINT")
    light_data.energy = power
    light_data.shadow_soft_size = 0.0     # a point: nothing for the camera to see
    light = bpy.data.objects.new("Lamp", light_data)
    scene.collection.objects.link(light)
    make_samples.add_camera(scene, (0.0, -0.5 * radius, 0.1 * radius), (math.radians(80.0), 0.0, 0.0), lens=24.0)
    return make_samples.finish(scene, resolution)


def build(name, resolution):
    """The bpy scene of benchmark scene `name`."""
    import bpy
    import make_samples
    if name == "furnace":
        return build_furnace(resolution, **FURNACE)
    sample = "metal_ring" if name == "metal_ring_sharp" else name
    scene = make_samples.SAMPLES[sample](resolution=resolution)
    if name == "metal_ring":
        bpy.data.lights["Sun"].angle = math.radians(RING_SUN_ANGLE)
    elif name == "metal_ring_sharp":
        bpy.data.lights["Sun"].angle = math.radians(SHARP_SUN_ANGLE)
    return scene


SCENES = {
    "cornell_box": "diffuse Cornell box",
    "cornell_spheres": "glass and mirror spheres",
    "metal_ring": f"caustic ring ({RING_SUN_ANGLE:g} degree sun)",
    "metal_ring_sharp": f"caustic ring ({SHARP_SUN_ANGLE:g} degree sun)",
    "furnace": "white furnace (closed sphere, albedo 0.8)",
    "window_room": "room lit through a window (sun and sky)",
}


def reference_path(name, size, samples):
    return os.path.join(HERE, "reference", f"{name}_{size}px_{samples}spp.exr")


def find_reference(name, size):
    """(image (h, w, 3), words saying what it is, its own relative RMSE or None) for scene `name`."""
    if name == "furnace":
        value = furnace_value(**FURNACE)
        return np.full((size, size, 3), value, np.float32), f"closed form {value:.5f}", 0.0
    import json
    from photon_engine.core.rendering import film
    folder = os.path.join(HERE, "reference")
    index_path = os.path.join(folder, "references.json")
    index = json.load(open(index_path)) if os.path.exists(index_path) else {}
    entry = index.get(f"{name}_{size}px")
    if entry is None or not os.path.exists(os.path.join(folder, entry["file"])):
        raise SystemExit(f"error: no reference image for {name} at {size} x {size} in {folder}; "
                         f"make it with: ./dev python bench/make_references.py --scenes {name} --size {size}")
    image = film.passes_from_channels(film.read_exr(os.path.join(folder, entry["file"])))["Combined"][..., :3]
    return image, f"Cycles {entry['samples']} samples", entry.get("relative_rmse")


# --- rendering -------------------------------------------------------------------------

class CoreStats:
    """Stands in for photon_engine.core.render: keeps each render's stats, and has every render trace its own
    photon maps (the engine would reuse maps kept from an earlier render with the same photon settings)."""

    def __init__(self):
        import photon_engine.core as core
        self._render = core.render
        core.render = self
        self.last = None

    def __call__(self, *args, **kwargs):
        kwargs.pop("map_cache", None)
        kwargs.pop("map_directory", None)
        out = self._render(*args, **kwargs)
        self.last = out.stats.as_dict()
        return out


def use_cycles(scene, samples):
    import blend
    blend.use_cycles(scene, samples, seed=1, bounces=BOUNCES)


def use_ours(scene, global_photons, caustic_photons, gather, samples, passes):
    pm = scene.photon_map
    pm.global_photons, pm.caustic_photons, pm.final_gather_rays, pm.samples = (global_photons, caustic_photons,
                                                                                 gather, samples)
    pm.passes, pm.time_limit = passes, 0.0
    pm.max_depth = BOUNCES


def fastest(run, repeat):
    """The fastest of `repeat` runs of run() -> (seconds, ...); a run of 10 s or more is made once."""
    best = run()
    for _ in range(repeat - 1):
        if best[0] >= 10.0:
            break
        best = min(best, run(), key=lambda r: r[0])
    return best


def render(bpy, scene, engine, path):
    import blend
    start = time.perf_counter()
    passes = blend.render_passes(bpy, scene, path, engine)
    return time.perf_counter() - start, passes["Combined"][..., :3]


def errors(image, reference):
    """(relative RMSE, relative RMSE of 4 x 4 block means, mean / reference mean, relative RMSE without the
    worst 1% of pixels: whether the error is everywhere or in a few pixels)."""
    from scenes import block_means
    mean = float(reference.mean())
    down = block_means(image, 4), block_means(reference, 4)
    if not np.all(np.isfinite(image)):
        raise SystemExit("error: a rendered image has NaN or infinite pixels")
    squared = ((image - reference) ** 2).mean(axis=-1).ravel()
    best = np.sort(squared)[:int(0.99 * squared.size)]
    return (float(np.sqrt(np.mean((image - reference) ** 2))) / mean,
            float(np.sqrt(np.mean((down[0] - down[1]) ** 2))) / mean,
            float(image.mean()) / mean, float(np.sqrt(best.mean())) / mean)


def true_error(rmse, reference_rmse):
    """The error against the exact image: the measured relative RMSE with the reference's own noise taken out
    (the two are independent, so their mean squares add); None where what is left is below the reference's
    own error, too little to tell from its noise."""
    own = reference_rmse or 0.0
    left = rmse * rmse - own * own
    return math.sqrt(left) if left > own * own else None


def curve(rows):
    """log time, log error of one engine's rungs (those with a true error), sorted by time."""
    points = sorted((r[0], r[1]) for r in rows if r[1] is not None)
    return np.log([p[0] for p in points]), np.log([p[1] for p in points])


def error_at(rows, seconds):
    """An engine's error at `seconds`, interpolated in log-log between its rungs; None outside them."""
    t, e = curve(rows)
    x = math.log(seconds)
    if len(t) < 2 or x < t[0] - 1e-9 or x > t[-1] + 1e-9:
        return None
    return float(np.exp(np.interp(x, t, e)))


def equal_time(cycles, ours, at=COMPARED_SECONDS):
    """Cycles' mean squared error / ours at each of the times `at` both ladders cover (None elsewhere), and
    the smallest such ratio over all times from the first to the last of them both cover."""
    ratios = {}
    for seconds in at:
        a, b = error_at(cycles, seconds), error_at(ours, seconds)
        ratios[seconds] = None if a is None or b is None else (a / b) ** 2
    covered = [s for s, r in ratios.items() if r is not None]
    worst = None
    if covered:
        grid = np.exp(np.linspace(math.log(min(covered)), math.log(max(covered)), 60))
        worst = min((error_at(cycles, t) / error_at(ours, t)) ** 2 for t in grid)
    return ratios, worst


def four_times(rows):
    """The largest error(4 t) / error(t) over the ladder's span (an unbiased method's is 0.5), and at
    which t."""
    t, _ = curve(rows)
    if len(t) < 2 or t[-1] - t[0] < math.log(4.0):
        return None
    grid = np.exp(np.linspace(t[0], t[-1] - math.log(4.0), 30))
    worst = max(grid, key=lambda x: error_at(rows, 4 * x) / error_at(rows, x))
    return error_at(rows, 4 * worst) / error_at(rows, worst), float(worst)


def ours_label(settings, has_caustics):
    g, c, gather, spp, passes = settings
    photons = f"{g // 1000}k+{c // 1000}k" if has_caustics else f"{g // 1000}k"
    each = f"{photons} photons, {gather} gather, {spp} spp"
    return each if passes == 1 else f"{passes} passes of {each}"


def breakdown(stats, wall):
    """Where a Photon Map render's time went, from the core's stats (see photon_engine/core/kernels/timing.py)."""
    s = lambda key: float(stats.get(key, 0.0))
    threads = int(stats.get("threads", 1))
    core = s("seconds_total")
    tracing = s("global_seconds") + s("caustic_seconds")
    # the builds run on every thread: their counter is thread-seconds, their wall time that over the threads
    build_tree = s("seconds_photons_kdtree_build") / max(int(stats.get("threads", 1)), 1)
    precompute = max(s("seconds_photons") - tracing - build_tree, 0.0)
    phases = {"blender": max(wall - core, 0.0), "setup": max(core - s("seconds_photons") - s("seconds_camera"), 0.0),
              "tracing": tracing, "kd_build": build_tree, "precompute": precompute, "camera": s("seconds_camera")}
    cpu = s("seconds_photons_cpu") + s("seconds_camera_cpu")
    embree = s("seconds_photons_embree") + s("seconds_camera_embree")
    kdtree = sum(s(f"seconds_{p}_kdtree_{k}") for p in ("photons", "camera") for k in ("build", "query"))
    shading = s("seconds_photons_shading") + s("seconds_camera_shading")
    capacity = max(core * threads, 1e-12)
    camera_cpu = max(s("seconds_camera_cpu"), 1e-12)
    camera_reads = s("seconds_camera_map_lookup") + s("seconds_camera_map_estimate")
    shares = {"embree": embree / capacity, "kdtree": kdtree / capacity, "shading": shading / capacity,
              "own": max(cpu - embree - kdtree - shading, 0.0) / capacity,
              "idle": max(capacity - cpu, 0.0) / capacity,
              "camera_embree": s("seconds_camera_embree") / camera_cpu, "camera_reads": camera_reads / camera_cpu,
              "camera_compiled": s("seconds_camera_shading") / camera_cpu,
              "camera_own": max(camera_cpu - s("seconds_camera_embree") - camera_reads - s("seconds_camera_shading"),
                                0.0) / camera_cpu}
    return phases, shares, threads


# --- the run ---------------------------------------------------------------------------

def source_version():
    """The commit the engine's code is at, and whether photon_engine/ differs from it."""
    import subprocess
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                                check=True).stdout.strip()
        changed = subprocess.run(["git", "status", "--porcelain", "--", "photon_engine"], cwd=ROOT,
                                 capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "code outside git"
    return f"commit {commit}" + (" with uncommitted changes in photon_engine/" if changed else "")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=SIZE)
    parser.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    parser.add_argument("--quick", action="store_true", help="three rungs of each ladder, to check the script")
    parser.add_argument("--out", default=HERE, help="folder for results.md and error_vs_time.png")
    parser.add_argument("--repeat", type=int, default=2,
                        help="renders of each point under 10 s; the fastest counts (the same seed gives the same "
                             "image)")
    parser.add_argument("--seconds", type=float, default=LADDER_SECONDS,
                        help="each ladder climbs until a rung takes this long")
    parser.add_argument("--pass", dest="each_pass", default=",".join(str(v) for v in PASS),
                        help="the settings of each progressive pass: global photons, caustic photons, "
                             "gather rays, samples")
    args = parser.parse_args()
    top = args.seconds = QUICK_SECONDS if args.quick else args.seconds
    each = tuple(int(v) for v in args.each_pass.split(","))
    if len(each) != 4:
        raise SystemExit(f"error: --pass takes four numbers (global photons, caustic photons, gather rays, "
                         f"samples), not {args.each_pass!r}")

    import bpy
    import photon_engine
    photon_engine.register()
    core_stats = CoreStats()
    tmp = tempfile.mkdtemp()
    references = {name: find_reference(name, args.size) for name in args.scenes}

    # the first render of each engine in a process loads kernels and caches: not measured
    scene = build(args.scenes[0], 32)
    use_cycles(scene, 1)
    render(bpy, scene, "CYCLES", os.path.join(tmp, "warm.exr"))
    use_ours(scene, 10_000, 10_000, 1, 1, 1)
    render(bpy, scene, "PHOTON_MAP", os.path.join(tmp, "warm.exr"))

    started = time.perf_counter()
    results, timing, images = {}, {}, {}
    for name in args.scenes:
        reference, what, _ = references[name]
        print(f"{name} at {args.size} x {args.size}, against {what}", flush=True)
        scene = build(name, args.size)
        rows = []
        spp = CYCLES_FIRST
        while True:
            use_cycles(scene, spp)
            seconds, image = fastest(lambda: render(bpy, scene, "CYCLES", os.path.join(tmp, "cycles.exr")),
                                     args.repeat)
            rows.append(("Cycles", f"{spp} spp", seconds) + errors(image, reference))
            images[name] = {"reference": reference, "Cycles": (rows[-1][1], image)}
            print(f"  Cycles {rows[-1][1]}: {seconds:6.2f} s, relative RMSE {rows[-1][3]:.4f}", flush=True)
            if seconds >= top:
                break
            spp *= 2
        timing[name] = []
        ladder = list(OURS_SINGLE) + [each + (1,)]
        while ladder:
            settings = ladder.pop(0)
            use_ours(scene, *settings)

            def run():
                core_stats.last = None
                out = render(bpy, scene, "PHOTON_MAP", os.path.join(tmp, "ours.exr")) + (core_stats.last,)
                if core_stats.last is None:
                    raise SystemExit("error: the Photon Map render's stats were not seen (does the engine still "
                                     "call photon_engine.core.render?)")
                return out

            seconds, image, stats = fastest(run, args.repeat)
            core_stats.last = stats
            label = ours_label(settings, "caustic_stored" in core_stats.last)
            rows.append(("Photon Map", label, seconds) + errors(image, reference))
            timing[name].append((label, seconds, core_stats.last))
            images[name]["Photon Map"] = (label, image)
            print(f"  Photon Map {label}: {seconds:6.2f} s, relative RMSE {rows[-1][3]:.4f}", flush=True)
            if settings[:4] == each and seconds < top:
                ladder.append(each + (2 * settings[4],))
        results[name] = rows
    total = time.perf_counter() - started

    os.makedirs(args.out, exist_ok=True)
    summary = write_results(args, results, timing, references, total)
    plot(results, os.path.join(args.out, "error_vs_time.png"), args.size,
         {name: references[name][2] for name in results})
    contact_sheet(images, os.path.join(args.out, "images.png"))
    print("\n".join(summary))
    print(f"wrote results.md, error_vs_time.png and images.png in {os.path.relpath(args.out, ROOT)} "
          f"({total:.0f} s of renders)")


def write_results(args, results, timing, references, total):
    import platform
    from photon_engine.core.kernels import threads as parallel
    command = " ".join(["./dev python bench/benchmark.py"] + (["--quick"] if args.quick else []) +
                       ([f"--repeat {args.repeat}"] if args.repeat != 2 else []) +
                       ([f"--seconds {args.seconds:g}"] if args.seconds != LADDER_SECONDS and not args.quick else []) +
                       ([f"--pass {args.each_pass}"] if args.each_pass != ",".join(str(v) for v in PASS) else []))
    lines = [f"Made by `{command}` ({total:.0f} s of renders; {os.cpu_count()} cores, Photon Map on "
             f"{parallel.WORKERS} threads, Python {platform.python_version()}; each point under 10 s rendered "
             f"{args.repeat} time(s), the fastest counted; each ladder up to a rung of {args.seconds:g} s; "
             f"{source_version()}).", "",
             f"Each scene at {args.size} x {args.size}; Cycles with {BOUNCES} bounces, Photon Map with max_depth "
             f"{BOUNCES} (its photon paths end by roulette). Photon Map's ladder is two single passes, then "
             f"progressive renders of 1, 2, 4, ... passes of the same settings. Wall seconds are Blender's render call (export, render, passes, EXR) for both engines. "
             "Errors are relative to the reference's mean; *4x4* compares means of 4 x 4 pixel blocks; *best 99%* "
             "leaves out each image's 1% of pixels with the largest error (fireflies, or a highlight an engine "
             "misses), to show whether the error is everywhere or in a few pixels.", ""]
    lines += ["| scene | reference | the reference's own relative RMSE |", "|---|---|---|"]
    for name in results:
        _, what, own = references[name]
        lines.append(f"| {name} | {what} | {'unknown' if own is None else f'{own:.4f}'} |")
    lines += ["", "## Error against time", "",
              "*true rel. RMSE* takes the reference's own noise out of the measured error (their mean squares "
              "add); it is left blank where the measured error is within a factor sqrt(2) of the reference's own, "
              "too close to its noise to tell.", "",
              "| scene | engine | settings | wall s | rel. RMSE | true rel. RMSE | rel. RMSE 4x4 | mean / reference "
              "| rel. RMSE, best 99% of pixels |",
              "|---|---|---|---|---|---|---|---|---|"]
    summary, table = [], []
    for name, rows in results.items():
        own = references[name][2]
        for engine, label, seconds, rmse, rmse4, ratio, rmse99 in rows:
            true = true_error(rmse, own)
            lines.append(f"| {name} | {engine} | {label} | {seconds:.2f} | {rmse:.4f} | "
                         f"{'' if true is None else f'{true:.4f}'} | {rmse4:.4f} | {ratio:.4f} | {rmse99:.4f} |")
        cycles = [(r[2], true_error(r[3], own)) for r in rows if r[0] == "Cycles"]
        ours = [(r[2], true_error(r[3], own)) for r in rows if r[0] == "Photon Map"]
        ratios, worst = equal_time(cycles, ours)
        cells = " | ".join("" if ratios[t] is None else f"{ratios[t]:.2f}" for t in COMPARED_SECONDS)
        steps = [four_times(cycles), four_times(ours)]
        step_cells = " | ".join("" if x is None else f"{x[0]:.2f} (at {x[1]:.1f} s)" for x in steps)
        table.append(f"| {name} | {cells} | {'' if worst is None else f'{worst:.2f}'} | {step_cells} |")
        covered = [f"{t:g} s: {ratios[t]:.2f}" for t in COMPARED_SECONDS if ratios[t] is not None]
        summary.append(f"{name}: Cycles' mean squared error / ours at equal time " +
                       (", ".join(covered) + f" (smallest over that span {worst:.2f})" if covered else
                        "not measured (the ladders' true errors do not overlap)") +
                       (f"; error at 4x the time: ours x{steps[1][0]:.2f}" if steps[1] else ""))
    lines += ["", "Equal time: Cycles' mean squared error / ours (the true errors, both curves interpolated in "
              "log-log at the same wall time; blank where a ladder does not reach); then the smallest such ratio "
              "over every time between the first and last compared, and each engine's largest error(4 t) / "
              "error(t) over its ladder (0.5 for an unbiased method whose error is its noise).", "",
              "| scene | " + " | ".join(f"{t:g} s" for t in COMPARED_SECONDS) + " | smallest | Cycles: error at 4x "
              "the time | Photon Map: error at 4x the time |",
              "|---|" + "---|" * len(COMPARED_SECONDS) + "---|---|---|"] + table
    lines += ["", "In words:", ""] + [f"- {line}" for line in summary]

    lines += ["", "## Where Photon Map's time goes", "",
              "Wall seconds of each phase: *Blender* = the render call outside the core (export, passes, EXR); "
              "*setup* = validation, Embree BVH, lights; *tracing* = photon paths; *kd-tree* = building the maps' "
              "kd-trees; *precompute* = the irradiance cache and caustic occupancy; *camera* = camera paths with "
              "direct light, final gathering and map reads. Then the share of the cores' time in the core "
              "(core wall x threads): inside Embree, inside the compiled kd-trees (builds, and queries with the "
              "estimates and lookups made in them), inside the compiled shading kernels (surfaces, materials, "
              "roulette, light samples, next rays: photon_engine/core/surfaces/shading.py and lights/direct.py), in our own numpy "
              "and Python, and idle (serial steps, the interpreter lock). Last, the camera pass's CPU time split "
              "into Embree, map reads (irradiance lookups and caustic estimates, with their kd-tree queries), "
              "compiled shading and our own numpy and Python (the rest). Measured with thread timers around each native call and the process's CPU "
              "clock (photon_engine/core/kernels/timing.py); on a loaded machine the timers also count waiting for a core.",
              "",
              "| scene | settings | wall s | Blender | setup | tracing | kd-tree | precompute | camera "
              "| Embree | kd-tree | compiled shading | own numpy/Python | idle "
              "| camera: Embree / map reads / compiled shading / own |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    native_all, own_all = [], []
    for name, entries in timing.items():
        for label, wall, stats in entries:
            phases, shares, threads = breakdown(stats, wall)
            native_all.append(shares["embree"] + shares["kdtree"] + shares["shading"])
            own_all.append(shares["own"])
            lines.append(
                f"| {name} | {label} | {wall:.2f} | " + " | ".join(f"{phases[k]:.2f}" for k in
                                                                   ("blender", "setup", "tracing", "kd_build",
                                                                    "precompute", "camera")) +
                " | " + " | ".join(f"{100 * shares[k]:.0f}%" for k in ("embree", "kdtree", "shading", "own", "idle"))
                + f" | {100 * shares['camera_embree']:.0f}% / {100 * shares['camera_reads']:.0f}% / "
                f"{100 * shares['camera_compiled']:.0f}% / {100 * shares['camera_own']:.0f}% |")
    if native_all:
        line = (f"native code (Embree, kd-trees, compiled shading) {100 * np.median(native_all):.0f}% of the cores' "
                f"time, our own numpy "
                f"and Python {100 * np.median(own_all):.0f}% (medians over the Photon Map renders)")
        lines += ["", f"Over all: {line}."]
        summary.append(line)
    with open(os.path.join(args.out, "results.md"), "w") as f:
        f.write("# Benchmark: Photon Map against Cycles\n\n" + "\n".join(lines) + "\n")
    return summary


def plot(results, path, size, own):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = len(results)
    cols = 2 if n > 1 else 1
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.0 * rows), squeeze=False)
    styles = {"Cycles": ("o--", "tab:blue"), "Photon Map": ("s-", "tab:red")}
    for ax, (name, data) in zip(axes.ravel(), results.items()):
        for engine, (style, color) in styles.items():
            pts = sorted((r[2], r[3]) for r in data if r[0] == engine)
            true = sorted((r[2], true_error(r[3], own[name])) for r in data if r[0] == engine)
            true = [p for p in true if p[1] is not None]
            if true:
                ax.loglog([p[0] for p in true], [p[1] for p in true], style, color=color, alpha=0.4,
                          label=f"{engine}, reference noise taken out")
            ax.loglog([p[0] for p in pts], [p[1] for p in pts], style, color=color, label=engine)
        ax.set_title(f"{SCENES[name]}, {size} x {size}", fontsize=10)
        ax.set_xlabel("wall time [s]")
        ax.set_ylabel("relative RMSE against the reference")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def contact_sheet(images, path):
    """The reference and the top of each ladder per scene, all three scaled alike (mean of the reference
    to 0.18, then the sRGB curve, clipped)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(images), 3, figsize=(7.5, 2.6 * len(images)), squeeze=False)
    for row, (name, entry) in zip(axes, images.items()):
        reference = entry["reference"]
        scale = 0.18 / max(float(reference.mean()), 1e-12)
        panels = [("reference", reference)] + [(f"{engine}, {entry[engine][0]}", entry[engine][1])
                                               for engine in ("Cycles", "Photon Map")]
        for ax, (title, image) in zip(row, panels):
            x = np.clip(image * scale, 0.0, 1.0)
            srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
            ax.imshow(srgb, interpolation="nearest")
            ax.set_title(f"{name}: {title}", fontsize=7)
            ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


if __name__ == "__main__":
    main()
