"""Photon tracing speed on the Cornell box sample: photons emitted, bounced and stored per second.

    ./dev python bench/photon_rate.py [--photons 1000000] [--repeat 3]

Traces the global map only (no camera pass) with both cores and prints, per
run, the wall seconds of tracing and of building the kd-tree, the rates, and
the memory a stored photon takes.
"""

import argparse
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--photons", type=int, default=1_000_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    import bpy
    import photon_engine
    from photon_engine.blender import export, properties
    from photon_engine.core import validate
    from photon_engine.core.kernels import threads as parallel
    from photon_engine.core.rays.geometry import Geometry
    from photon_engine.core.lights.build import build_lights
    from photon_engine.core.photons.tracing import GLOBAL, trace_map

    photon_engine.register()
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "sample_blends", "cornell_box.blend"))
    core_scene, _ = export.scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    core_scene, _ = validate(core_scene)
    settings = properties.to_settings(bpy.context.scene)
    geometry = Geometry(core_scene.positions, core_scene.triangles, core_scene.corner_normals)
    lights = build_lights(core_scene, geometry)
    from photon_engine.core import prepare_kernels
    print(prepare_kernels() or "render kernels ready")
    print(f"Cornell box, {args.photons:,} photons emitted, max depth {settings.max_depth}, "
          f"{parallel.WORKERS} threads")
    for run in range(args.repeat):
        start = time.perf_counter()
        photon_map, s = trace_map(GLOBAL, core_scene, geometry, lights, settings, args.photons)
        # the map's kd-tree is built as the map is made, after the tracing that s.seconds times
        build = time.perf_counter() - start - s.seconds
        print(f"run {run + 1}: tracing {s.seconds:.2f} s: {s.emitted / s.seconds / 1e6:.2f} M emitted/s, "
              f"{s.bounces / s.seconds / 1e6:.2f} M bounces/s, {s.stored / s.seconds / 1e6:.2f} M stored/s "
              f"({s.stored:,} stored); kd-tree {build:.2f} s; "
              f"{photon_map.nbytes / len(photon_map):.0f} bytes per stored photon")


if __name__ == "__main__":
    main()
