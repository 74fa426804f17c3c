"""The RenderEngine: export -> core.render -> result passes; every failure reaches the user through report()."""

import sys
import time
import traceback

import bpy
import numpy as np

from ..core import film

# Blender's pass type for each channel layout.
_PASS_TYPES = {"RGBA": "COLOR", "RGB": "COLOR", "XYZ": "VECTOR", "Z": "VALUE"}


def log(message):
    print(f"Photon Map: {message}", file=sys.stdout, flush=True)


class PhotonMapEngine(bpy.types.RenderEngine):
    bl_idname = "PHOTON_MAP"
    bl_label = "Photon Map"
    bl_use_postprocess = True

    def render(self, depsgraph):
        render_frame(self, depsgraph)

    def update_render_passes(self, scene=None, renderlayer=None):
        for name, channels in film.PASSES:
            self.register_pass(scene, renderlayer, name, len(channels), channels, _PASS_TYPES[channels])


def render_frame(engine, depsgraph):
    # Imported here so that enabling the add-on loads neither numpy code nor Embree.
    from .. import core
    from . import export, properties

    scene = depsgraph.scene
    width, height = export.render_size(scene)
    # Blender needs a result begun and ended whatever happens below.
    result = engine.begin_result(0, 0, width, height, layer=depsgraph.view_layer.name)
    cancelled = False
    try:
        started = time.perf_counter()
        engine.update_stats("", "Exporting scene")
        core_scene, warnings = export.scene_from_depsgraph(depsgraph)
        settings = properties.to_settings(scene)
        stats = {"seconds_export": time.perf_counter() - started}

        def progress(fraction, message):
            engine.update_progress(fraction)
            engine.update_stats("", message)
            return not engine.test_break()

        out = core.render(core_scene, settings, progress)
        for message in warnings + out.warnings:
            engine.report({"WARNING"}, message)
        for line in out.log:
            log(line)
        write_passes(result, out.passes)
        stats.update(out.stats)
        summary = (f"{stats['width']} x {stats['height']}, {stats['samples_per_pixel']} samples: "
                   f"{stats['seconds_total']:.2f} s render ({stats['seconds_embree']:.2f} s in Embree, "
                   f"{stats['rays']:,} rays), {stats['seconds_export']:.2f} s export")
        engine.update_stats("", summary)
        log(summary)
    except core.Cancelled:
        cancelled = True
        log("render cancelled")
    except (core.SceneError, core.SettingsError) as error:
        engine.report({"ERROR"}, f"Photon Map cannot render: {error}")
    except Exception as error:  # an internal failure: the user gets a message, the console the details
        traceback.print_exc()
        engine.report({"ERROR"}, f"Photon Map failed: {type(error).__name__}: {error} (details in the console)")
    finally:
        engine.end_result(result, cancel=cancelled)


def write_passes(result, passes):
    """Copy core passes (row 0 at the top) into the RenderResult (row 0 at the bottom)."""
    layer = result.layers[0]
    for render_pass in layer.passes:
        image = passes.get(render_pass.name)
        if image is None:
            continue
        render_pass.rect.foreach_set(np.ascontiguousarray(image[::-1], dtype=np.float32).ravel())

