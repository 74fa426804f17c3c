"""How soon the Rendered viewport shows its first image, and how fast its passes come, on the sample scenes.

    ./dev python bench/viewport.py [--region 1280x720] [--passes 8] [--scenes NAME ...]

Each sample .blend is opened, exported as view_update exports it, and a view
session is asked for the scene camera's view at the region's size (which the
viewport renders at most VIEW_PIXELS pixels of). Prints, per scene, the export's
seconds, the seconds to the first image and the time per pass after it. The
kernels are compiled (or loaded) before anything is timed; the first scene's
figures still include the first use of each kernel in the process.
"""

import argparse
import os
import sys
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests")]

SCENES = ("cornell_box", "cornell_spheres", "metal_ring", "textured_box", "depth_of_field", "glass_in_hdri",
          "glass_under_sky", "compositing")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--region", default="1280x720", help="the 3D view's size in pixels, WIDTHxHEIGHT")
    parser.add_argument("--passes", type=int, default=8, help="passes to wait for after the first")
    parser.add_argument("--scenes", nargs="+", default=list(SCENES), choices=SCENES)
    args = parser.parse_args()
    region = tuple(int(v) for v in args.region.lower().split("x"))

    import bpy
    import photon_engine
    photon_engine.register()
    from conftest import sample_path
    from photon_engine.blender import export, properties, viewport
    from photon_engine.core import prepare_kernels
    from photon_engine.core.rendering.viewport import ViewSession
    print(prepare_kernels() or "kernels ready", flush=True)

    width, height = viewport.view_size(*region)
    print(f"a {region[0]} x {region[1]} view renders at {width} x {height}")
    print("| scene | export s | first image s | s per pass after it |")
    print("|---|---|---|---|")
    for name in args.scenes:
        bpy.ops.wm.open_mainfile(filepath=sample_path(name))
        depsgraph = bpy.context.evaluated_depsgraph_get()
        started = time.perf_counter()
        scene, _ = export.scene_from_depsgraph(depsgraph, bake=False)
        exported = time.perf_counter() - started
        cam = bpy.context.scene.camera.evaluated_get(depsgraph)
        camera = viewport.view_camera(cam.matrix_world.normalized().inverted(),
                                      cam.calc_matrix_camera(depsgraph, x=width, y=height), width, height,
                                      cam.data.type != "ORTHO", scene.origin)
        ready = threading.Event()
        session = ViewSession(scene, properties.to_settings(bpy.context.scene), on_image=ready.set)
        started = time.perf_counter()
        session.show(camera)
        first, count = None, 0
        while count < 1 + args.passes:
            ready.wait(60.0)
            ready.clear()
            shown = session.image()
            if session.error:
                raise SystemExit(f"error: {name}: {session.error}")
            if shown is None:
                continue
            if first is None:
                first = time.perf_counter() - started
            count = shown[1]
        seconds = time.perf_counter() - started
        session.close(wait=True)
        print(f"| {name} | {exported:.2f} | {first:.2f} | {(seconds - first) / max(count - 1, 1):.2f} |",
              flush=True)


if __name__ == "__main__":
    main()
