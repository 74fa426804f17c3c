"""The RenderEngine: export -> core.render -> result passes; every failure reaches the user through report()."""

import sys
import time
import traceback

import bpy
import numpy as np

from ..core.rendering import film

# Blender's pass type for each channel layout.
_PASS_TYPES = {"RGBA": "COLOR", "RGB": "COLOR", "XYZ": "VECTOR", "Z": "VALUE"}


def log(message):
    print(f"Photon Map: {message}", file=sys.stdout, flush=True)


# Photon maps kept between the renders of this Blender session (created at
# the first render, since the core loads numpy and Embree).
_map_cache = None

# What the last render of each view layer said (warnings or the error, what
# was traced or reused, the timings), by (scene name, view layer name): the
# Render Properties panel shows it.
LAST_RENDER = {}

# Callables (fraction, message) -> bool told of every render's progress; one
# returning False cancels the render (the command line's bar and Ctrl+C).
progress_listeners = []

# The cameras of every frame of an animation being rendered, by scene name: {frame: core Camera}. Photons
# are stored where any of them sees (Photons Where Seen), so that the frames share one set of photon maps.
# The command line fills animation_views before its frames (and empties it after); an animation Blender
# renders in the background (blender -b file.blend -a, or -f N: a farm's task, whose maps then match the
# other tasks') fills _job_views at its first frame, by scene and frame range, kept until another file is
# opened.
animation_views = {}
_job_views = {}


def map_cache():
    global _map_cache
    if _map_cache is None:
        from ..core.maps.map_cache import MapCache
        _map_cache = MapCache()
    return _map_cache


@bpy.app.handlers.persistent
def forget_renders(*args):
    """Another .blend was opened: the maps and reports of the last one are of no use."""
    if _map_cache is not None:
        _map_cache.clear()
    LAST_RENDER.clear()
    _job_views.clear()


class PhotonMapEngine(bpy.types.RenderEngine):
    bl_idname = "PHOTON_MAP"
    bl_label = "Photon Map"
    bl_use_postprocess = True
    # Material and light previews render with this engine (at preview settings);
    # the viewport's Material Preview is EEVEE's, drawn from the same node trees.
    bl_use_preview = True
    bl_use_eevee_viewport = True
    bl_use_shading_nodes_custom = False

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.session = None      # the Rendered viewport's (viewport.update)
        self.error = None

    def __del__(self):
        from . import viewport
        try:
            viewport.close(self)
        except ReferenceError:   # Blender has freed the engine's data already
            pass

    def render(self, depsgraph):
        render_frame(self, depsgraph)

    # The Rendered viewport: progressive passes of the view (viewport.py).
    def view_update(self, context, depsgraph):
        from . import viewport
        viewport.update(self, depsgraph)

    def view_draw(self, context, depsgraph):
        from . import viewport
        viewport.draw(self, context, depsgraph)

    def update_render_passes(self, scene=None, renderlayer=None):
        from .properties import enabled_passes
        wanted = set(enabled_passes(renderlayer)) if renderlayer is not None else None
        for name, channels in film.PASSES:
            if wanted is None or name in wanted:
                self.register_pass(scene, renderlayer, name, len(channels), channels, _PASS_TYPES[channels])


def render_frame(engine, depsgraph):
    # Imported here so that enabling the add-on loads neither numpy code nor Embree.
    from .. import core
    from . import export, properties

    scene = depsgraph.scene
    width, height = export.render_size(scene)
    # Blender needs a result begun and ended whatever happens below.
    result = engine.begin_result(0, 0, width, height, layer=depsgraph.view_layer.name)
    record = {"warnings": [], "notes": [], "summary": "", "error": "", "stats": {}}
    try:
        started = time.perf_counter()
        engine.update_stats("", "Exporting scene")
        # (a material preview bakes nothing: it runs in a thread of its own, on data of its own)
        views, view_notes = _views_of_frames(engine, scene)
        core_scene, warnings = export.scene_from_depsgraph(depsgraph, bake=not engine.is_preview, views=views)
        warnings = warnings + view_notes
        if engine.is_preview:
            settings, cache, directory = properties.preview_settings(scene), None, None
        else:
            settings, cache = properties.to_settings(scene), map_cache()
            directory, note = properties.map_directory(scene)
            warnings = warnings + ([note] if note else [])
        stats = {"seconds_export": time.perf_counter() - started}

        def progress(fraction, message):
            engine.update_progress(fraction)
            engine.update_stats("", message)
            go_on = [listener(fraction, message) for listener in progress_listeners]
            return all(go_on) and not engine.test_break()

        def on_pass(passes, done, seconds):
            """A progressive render's image so far, shown in the render window"""
            write_passes(result, passes)
            engine.update_result(result)
            log(f"pass {done} done, {seconds:.1f} s")
            return not engine.test_break()

        kernels = core.prepare_kernels(lambda message: (engine.update_stats("", message), log(message)))
        out = core.render(core_scene, settings, progress, map_cache=cache, map_directory=directory,
                          on_pass=on_pass)
        record.update(warnings=warnings + out.warnings, notes=([kernels] if kernels else []) + out.log)
        for message in record["warnings"] if not engine.is_preview else ():
            engine.report({"WARNING"}, message)
        for line in out.log:
            log(line)
        write_passes(result, out.passes)
        # the Last Render panel, the command line and the benchmarks read the figures by name
        stats.update(out.stats.as_dict())
        s = out.stats
        passes = (f"{s.passes} passes, " if s.passes > 1 else "") + ("cancelled, kept " if s.cancelled else "")
        summary = (f"{s.width} x {s.height}, {passes}{s.samples_per_pixel} samples: {s.seconds_total:.2f} s render "
                   f"({s.seconds_embree:.2f} s in Embree, {s.rays:,} rays), {stats['seconds_export']:.2f} s export")
        engine.update_stats("", summary)
        log(summary)
        record.update(summary=summary, stats=stats)
    except (core.Cancelled, KeyboardInterrupt):
        # KeyboardInterrupt: the command line's second Ctrl+C, which stops at once (__main__); raised on, it
        # would reach Blender, which prints it as a script error, before the command line says it once
        record["summary"] = "cancelled"
        log("render cancelled")
    except (core.SceneError, core.SettingsError) as error:
        record["error"] = f"Photon Map cannot render: {error}"
        engine.report({"ERROR"}, record["error"])
    except Exception as error:  # an internal failure: the user gets a message, the console the details
        traceback.print_exc()
        record["error"] = f"Photon Map failed: {type(error).__name__}: {error} (details in the console)"
        engine.report({"ERROR"}, record["error"])
    finally:
        # Not cancel=True even when cancelled: Blender 5.0 crashes writing a
        # discarded result as a multilayer EXR (write_still, animations).
        # The result stays black where nothing was rendered.
        engine.end_result(result, cancel=False)
        if not engine.is_preview:
            LAST_RENDER[(scene.name, depsgraph.view_layer.name)] = record


def _views_of_frames(engine, scene):
    """(the cameras of the animation's other frames, notes): none for a still or a preview, or with
    Photons Where Seen off."""
    if engine.is_preview or not scene.photon_map.importance:
        return (), []
    key = (scene.name, scene.frame_start, scene.frame_end, max(1, scene.frame_step))
    views = animation_views.get(scene.name) or _job_views.get(key)
    if views is None and engine.is_animation:
        if not bpy.app.background:
            # frames can be evaluated only on the main thread, and Blender renders an animation in a job
            return (), ["Photons Where Seen: an animation rendered from the interface places each frame's "
                        "photons for that frame's camera, so a moving camera traces them again each frame; "
                        "render it from the command line (python -m photon_engine render -a, or blender -b "
                        "-a) to trace them once for all frames"]
        frames = range(scene.frame_start, scene.frame_end + 1, max(1, scene.frame_step))
        from . import export
        views = _job_views[key] = export.animation_views(scene, frames)
    if not views:
        return (), []
    # every frame's camera, in frame order whichever frame this is (the maps' key depends on them)
    return tuple(camera for frame, camera in sorted(views.items())), []


def write_passes(result, passes):
    """Copy core passes (row 0 at the top) into the RenderResult (row 0 at the bottom)."""
    layer = result.layers[0]
    for render_pass in layer.passes:
        image = passes.get(render_pass.name)
        if image is None:
            continue
        render_pass.rect.foreach_set(np.ascontiguousarray(image[::-1], dtype=np.float32).ravel())

