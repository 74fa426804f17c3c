"""Renders the sample scenes and writes, per scene, a sheet of Combined and every light pass: docs/<scene>.png

    ./dev python docs/make_pictures.py [--size 256] [--samples 64]

Each panel is linear radiance through the same exposure (the scene's Combined
99.5th percentile maps to white) and the sRGB curve, so that the passes can be
compared with each other and they add up to Combined.

The window room is rendered at the default settings instead (a user's first
render), and a second sheet, docs/window_room_where_seen.png, sets its
Combined and Photon Map passes with Photons Where Seen off beside them on.

    ./dev python docs/make_pictures.py --scenes mirror_caustic --samples 128 [--cycles-samples 256]

renders docs/mirror_caustic.png alone (as it was made): what a path tracer
cannot render, a point lamp's caustic in a flat mirror
(make_samples.mirror_caustic), Photon Map's Combined and Caustics passes
beside Cycles' Combined of the same scene at 320 x 240 (Cycles on the CPU),
all through Photon Map's exposure.

    ./dev python docs/make_pictures.py --scenes fog_shaft volume_caustic --size 192 --samples 16

renders docs/fog_shaft.png and docs/volume_caustic.png: Photon Map's Combined and its two volume passes
beside Cycles' Combined at equal time (Cycles with as many volume bounces as bounces; its samples chosen
from a short timing render so that its render takes as long as Photon Map's).
"""

import time

import argparse
import os
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [ROOT, os.path.join(ROOT, "sample_blends"), os.path.join(ROOT, "tests"),
               os.path.join(ROOT, "tests", "blender")]

PANELS = ("Combined", "Direct", "Indirect", "Caustics", "Specular", "Emission", "Photon Map")


def srgb(x):
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--scenes", nargs="+",
                        default=["cornell_box", "cornell_spheres", "metal_ring", "depth_of_field", "textured_box",
                                 "glass_in_hdri", "glass_under_sky", "window_room", "mirror_caustic"])
    parser.add_argument("--cycles-samples", type=int, default=256, help="Cycles' samples for mirror_caustic")
    args = parser.parse_args()

    import bpy
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import blend
    import make_samples
    import photon_engine
    photon_engine.register()
    tmp = tempfile.mkdtemp()
    for name in args.scenes:
        if name == "mirror_caustic":
            mirror_caustic(bpy, plt, blend, make_samples, args, tmp)
            continue
        if name in MEDIA:
            media(bpy, plt, blend, make_samples, name, args, tmp)
            continue
        scene = make_samples.SAMPLES[name](resolution=args.size)
        pm = scene.photon_map
        defaults = name == "window_room"
        if not defaults:
            pm.samples = args.samples
            pm.global_photons, pm.caustic_photons, pm.final_gather_rays = 400_000, 400_000, 2
        passes = blend.render_passes(bpy, scene, os.path.join(tmp, f"{name}.exr"))
        white = float(np.percentile(passes["Combined"][..., :3], 99.5)) or 1.0
        what = ("the default settings (16 samples, 200k photons, 4 gather rays, one pass)" if defaults else
                f"{args.samples} samples, 400k + 400k photons, 2 gather rays")
        sheet(plt, [(panel, passes[panel]) for panel in PANELS], white, f"{name}: {args.size} x {args.size}, {what}",
              os.path.join(HERE, f"{name}.png"))
        if defaults:
            pm.importance = False
            off = blend.render_passes(bpy, scene, os.path.join(tmp, f"{name}_off.exr"))
            panels = [(f"{panel}, Photons Where Seen {state}", images[panel])
                      for panel in ("Combined", "Photon Map") for images, state in ((off, "off"), (passes, "on"))]
            sheet(plt, panels, white, f"{name}: the default settings, Photons Where Seen off and on",
                  os.path.join(HERE, f"{name}_where_seen.png"))


def mirror_caustic(bpy, plt, blend, make_samples, args, tmp):
    """docs/mirror_caustic.png: the mirror's caustic in Photon Map's Combined and Caustics, and Cycles' Combined."""
    scene = make_samples.mirror_caustic(resolution=320)
    pm = scene.photon_map
    pm.samples = args.samples
    pm.global_photons, pm.caustic_photons, pm.final_gather_rays = 400_000, 400_000, 2
    ours = blend.render_passes(bpy, scene, os.path.join(tmp, "mirror_caustic.exr"))
    blend.use_cycles(scene, args.cycles_samples, bounces=8)
    cycles = blend.render_passes(bpy, scene, os.path.join(tmp, "mirror_caustic_cycles.exr"), engine="CYCLES")
    white = float(np.percentile(ours["Combined"][..., :3], 99.5)) or 1.0
    panels = [(f"Photon Map, {args.samples} samples: Combined", ours["Combined"]),
              ("Photon Map: Caustics", ours["Caustics"]),
              (f"Cycles, {args.cycles_samples} samples: Combined", cycles["Combined"])]
    sheet(plt, panels, white, "A point lamp's light in a flat mirror: the bright patch on the back wall is its "
          "caustic (the dark square before it is the lamp's shade)",
          os.path.join(HERE, "mirror_caustic.png"), width=3.2)


MEDIA = {"fog_shaft": "a spot's shaft through thin fog, the pillar's shadow cutting it",
         "volume_caustic": "a glass ball focusing a spot into fog: the volume caustic narrows to its focus"}


def media(bpy, plt, blend, make_samples, name, args, tmp):
    """docs/<name>.png for a media sample: Photon Map's Combined and volume passes, and Cycles' Combined at
    equal time."""
    scene = make_samples.SAMPLES[name](resolution=args.size)
    scene.photon_map.samples = args.samples
    blend.render_passes(bpy, scene, os.path.join(tmp, f"{name}_warm.exr"))      # kernels loaded before timing
    started = time.perf_counter()
    ours = blend.render_passes(bpy, scene, os.path.join(tmp, f"{name}.exr"))
    seconds = time.perf_counter() - started
    blend.use_cycles(scene, 16, bounces=16)
    scene.cycles.volume_bounces = 16
    started = time.perf_counter()
    blend.render_passes(bpy, scene, os.path.join(tmp, f"{name}_cycles_probe.exr"), engine="CYCLES")
    per_sample = (time.perf_counter() - started) / 16
    samples = max(1, int(seconds / per_sample))
    blend.use_cycles(scene, samples, bounces=16)
    scene.cycles.volume_bounces = 16
    started = time.perf_counter()
    cycles = blend.render_passes(bpy, scene, os.path.join(tmp, f"{name}_cycles.exr"), engine="CYCLES")
    cycles_seconds = time.perf_counter() - started
    white = float(np.percentile(ours["Combined"][..., :3], 99.5)) or 1.0
    panels = [(f"Photon Map, {args.samples} samples, {seconds:.1f} s: Combined", ours["Combined"]),
              ("Photon Map: Volume Direct", ours["Volume Direct"]),
              ("Photon Map: Volume Indirect", ours["Volume Indirect"]),
              (f"Cycles, {samples} samples, {cycles_seconds:.1f} s: Combined", cycles["Combined"])]
    sheet(plt, panels, white, f"{name}: {args.size} x {args.size}, {MEDIA[name]}", os.path.join(HERE, f"{name}.png"),
          width=3.0)


def sheet(plt, panels, white, title, path, width=2.4):
    """A row of (title, image) panels through one exposure (white), each `width` inches wide, written to path."""
    fig, axes = plt.subplots(1, len(panels), figsize=(width * len(panels), 2.7))
    for ax, (label, image) in zip(axes, panels):
        ax.imshow(srgb(image[..., :3] / white))
        ax.set_title(label, fontsize=10 if len(label) < 12 else 7)
        ax.axis("off")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print("wrote", os.path.relpath(path, ROOT))

if __name__ == "__main__":
    main()
