"""Wall time of a render of the Cornell box sample, and how much of it Embree takes.

    ./dev python bench/render_time.py [--size 512] [--samples 16] [--repeat 3]

Renders through Blender (export, render, passes into the RenderResult) and
prints, per run, the wall seconds and the share of the cores' time spent
inside Embree calls: Embree thread-seconds / (wall seconds x threads). The
rest is our own numpy work and Python.
"""

import argparse
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    import bpy
    import photon_engine
    from photon_engine import core
    from photon_engine.core.kernels import threads
    from photon_engine.blender import engine, export, properties

    photon_engine.register()
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "sample_blends", "cornell_box.blend"))
    scene = bpy.context.scene
    scene.render.engine = "PHOTON_MAP"
    scene.render.resolution_x = scene.render.resolution_y = args.size
    scene.render.resolution_percentage = 100
    scene.photon_map.samples = args.samples

    print(f"Cornell box, {args.size} x {args.size}, {args.samples} samples, {threads.WORKERS} threads")
    for run in range(args.repeat):
        engine.map_cache().clear()   # every run traces its photons (the engine would reuse the last run's)
        start = time.perf_counter()
        bpy.ops.render.render()
        wall = time.perf_counter() - start
        # the same render in the core alone, for its own stats
        depsgraph = bpy.context.evaluated_depsgraph_get()
        core_scene, _ = export.scene_from_depsgraph(depsgraph)
        out = core.render(core_scene, properties.to_settings(scene))
        s = out.stats.as_dict()   # the figures by name
        share = s["seconds_embree"] / (s["seconds_total"] * s["threads"])
        print(f"run {run + 1}: {wall:.2f} s in Blender (export, render, passes); core render {s['seconds_total']:.2f} s "
              f"= photons {s.get('seconds_photons', 0.0):.2f} s (of which precomputed irradiance "
              f"{s.get('seconds_irradiance', 0.0):.2f} s) + camera pass {s['seconds_camera']:.2f} s; "
              f"Embree {s['seconds_embree']:.2f} thread-s of {s['seconds_total'] * s['threads']:.2f} "
              f"({100 * share:.0f}%)")


if __name__ == "__main__":
    main()
