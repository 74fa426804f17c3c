"""The render driver: `render(scene, settings)`, one function whose phases are headed, from a scene to its passes.

The phases: validate the scene and build its runtime (the Embree geometry,
the lights); find where photons are seen (importance, the lights' aims);
then per pass the photon maps (from the map cache, or traced), the camera
pass, and the film's accumulation of the passes; and last the statistics
and warnings. Each stage hands on a named record (pass_maps.PassMaps,
camera_pass.CameraPass, result.RenderStats).
"""

import time
from dataclasses import replace

import numpy as np

from ..kernels import threads, timing, warm_up
from ..lights.build import build_lights
from ..maps.map_cache import scene_key
from ..media.crossings import MediaScene
from ..photons.tracing import search_radius
from ..rays import embree
from ..rays.geometry import Geometry
from ..scene.records import validate
from ..surfaces import shading
from ..surfaces.tables import scene_material_table
from . import film, progressive
from .camera_pass import camera_pass
from .pass_maps import RenderContext, pass_maps
from .result import Cancelled, RenderResult, RenderStats
from .seen import Aiming, where_seen

# The share of the progress bar given to photon tracing.
PHOTON_SHARE = 0.3


def render(scene, settings, progress=None, map_cache=None, map_directory=None, on_pass=None):
    """Render every pass of `scene`: a RenderResult. progress(fraction, message) may return False to cancel.

    map_cache (a map_cache.MapCache) keeps the photon maps between renders, read again when nothing they
    depend on changed; map_directory: also in files there, one per key. on_pass(passes, done, seconds) is
    given the mean of the passes so far after each pass another follows, and may return False to stop there.
    A cancel after the first pass ends the render with the passes done; in the first it raises Cancelled.
    """
    started = time.perf_counter()
    report = progress or (lambda fraction, message: True)

    # --- Validate, and build the scene's runtime: the Embree geometry (with the alpha's holes), the lights
    settings = progressive.check(settings.validate())
    scene, warnings = validate(scene)
    scene = _drawable(scene, warnings)
    settings.check_against(scene)
    kernels = prepare_kernels(lambda message: report(0.0, message))
    probe = timing.Probe()
    geometry, lights, stats = _runtime(scene)
    media = MediaScene(scene, geometry) if scene.media is not None else None
    log = ([kernels] if kernels else []) + _instance_notes(scene) + _texture_notes(scene, stats)
    log += media.notes if media is not None else []

    # --- Where photons are seen: the camera paths' marks, made once for every pass (and every frame of the
    # views the scene holds); the lights' aims, learned from pilot photons at the first tracing
    seen, aims = where_seen(scene, geometry, lights, settings), None
    if seen is not None:
        settings = replace(settings, max_radius=seen.importance.radius)
        aims = Aiming(scene, geometry, lights, settings, seen)
        log.append(seen.importance.describe())

    # --- The passes: as many as progressive.Plan says, each its photon maps, camera pass and film
    plan = progressive.Plan(settings, started)
    warnings += [plan.warning] if plan.warning else []
    if map_cache is not None:
        map_cache.begin_render()
    context = RenderContext(scene, geometry, lights, warnings, map_cache, map_directory,
                            scene_key(scene) if map_cache is not None else None, aims,
                            seen.importance.digest() if seen is not None else None, media)
    radius = search_radius(scene, settings)
    total, notes, cancelled, nonfinite, previous = film.Sum(), [], False, 0, None
    while plan.more():
        pass_started = time.perf_counter()
        s = progressive.pass_settings(settings, plan.done, radius)
        stage = _pass_progress(report, plan)
        try:
            # --- Photon maps: from the map cache when their key matches, else traced (and kept there)
            t = time.perf_counter()
            maps = pass_maps(context, s, stage(0.0, PHOTON_SHARE), bins_from=previous)
            previous = maps.maps.global_map    # its photons place the next pass's irradiance bins
            photons = probe.mark(time.perf_counter() - t)   # with the BVH build and validation before it

            # --- Camera pass: camera rays, reading the maps (never a bin across a wall of this scene)
            t = time.perf_counter()
            with maps.maps.tested_against(geometry):
                image = camera_pass(scene, s, geometry, lights, maps.maps, stage(PHOTON_SHARE, 1.0 - PHOTON_SHARE),
                                    plan.passes * settings.samples, media)
            camera = probe.mark(time.perf_counter() - t)
        except Cancelled:
            if plan.done == 0:
                raise
            cancelled = True
            break

        # --- Film: the mean of the passes; only a pass that is in the image counts in the figures
        total.add(image.passes)
        stats.add_pass(maps, photons, camera)
        nonfinite += image.nonfinite
        notes = notes if plan.done else maps.notes
        plan.finished(time.perf_counter() - pass_started)
        if on_pass is not None and plan.more() and on_pass(total.mean(), plan.done, plan.elapsed()) is False:
            cancelled = True
            break

    # --- Statistics and warnings
    warnings += [f"{nonfinite} camera samples had NaN or infinite values and were set to zero"] if nonfinite else []
    passes = total.mean(last=True)
    if aims is not None and aims.made is not None:
        notes = [aims.made.describe()] + notes
    if plan.passes > 1 or cancelled:
        notes = notes + [progressive_note(settings, plan, radius, cancelled)]
    stats = _whole_render(stats, started, scene, geometry, settings, plan, cancelled, seen, aims)
    return RenderResult(passes=passes, stats=stats, warnings=warnings, log=log + notes)


def _whole_render(stats, started, scene, geometry, settings, plan, cancelled, seen, aims):
    """stats with the figures of the whole render: where photons are seen, its seconds, rays and passes."""
    return replace(stats, seconds_aiming=None if aims is None else aims.seconds,
                   seconds_importance=None if seen is None else seen.seconds_importance,
                   seconds_total=time.perf_counter() - started, seconds_embree=geometry.seconds,
                   threads=threads.WORKERS, rays=geometry.rays, samples_per_pixel=settings.samples * plan.done,
                   passes=plan.done, seconds_passes=list(plan.pass_seconds), cancelled=cancelled,
                   width=scene.camera.width, height=scene.camera.height)


def _drawable(scene, warnings):
    """The scene, its instances copied into the world where Embree's own instances cannot be loaded (the
    library embreex bundles not found where its wheels keep it), with a warning."""
    if scene.instances is None or not len(scene.instances):
        return scene
    try:
        embree.library()
    except (OSError, AttributeError) as error:
        warnings.append(f"Embree's instances could not be loaded ({error}): the scene's {len(scene.instances):,} "
                        "instances are drawn as copies of their meshes, which takes more memory")
        return scene.flattened()
    return scene


def _runtime(scene):
    """(the scene's Geometry, its lights, the RenderStats with the scene's figures)."""
    t = time.perf_counter()
    geometry = Geometry(scene.positions, scene.triangles, scene.corner_normals, scene.instances)
    cut_out(geometry, scene)
    lights = build_lights(scene, geometry)
    stats = RenderStats(triangles=scene.triangle_count, lights=len(lights), seconds_bvh=time.perf_counter() - t,
                        images=len(scene.textures), texture_bytes=scene.textures.nbytes if len(scene.textures) else 0)
    return geometry, lights, stats


def _instance_notes(scene):
    """The scene's instances in words (none when it has none)."""
    inst = scene.instances
    if inst is None or not len(inst):
        return []
    counts = np.asarray(inst.prototypes, np.int64)[:, 1]
    drawn = int(counts[np.asarray(inst.prototype)].sum())
    return [f"instances: {len(inst):,} of {len(counts):,} mesh(es) holding {int(counts.sum()):,} triangles, "
            f"{drawn:,} triangles drawn"]


def _texture_notes(scene, stats):
    """The scene's images in words (none when it has none)."""
    if not len(scene.textures):
        return []
    names = ", ".join(scene.textures.names[:4]) + (", ..." if len(scene.textures) > 4 else "")
    return [f"textures: {len(scene.textures)} image(s) held in {stats.texture_bytes / 2 ** 20:.2f} MiB ({names})"]


def _pass_progress(report, plan):
    """stage(start, share): the progress callback of a stage of the pass under way that takes `share` of the
    pass from `start` on (report is told the whole render's share, the message after the pass's status)."""
    status = plan.status() + ": " if plan.passes > 1 else ""

    def stage(start, share):
        return lambda f, message: report(plan.fraction(start + share * f), status + message)
    return stage


def progressive_note(settings, plan, radius, cancelled):
    """What the passes were, in words."""
    last = progressive.pass_settings(settings, plan.done - 1, radius)
    ended = ("cancelled" if cancelled else "the time limit" if plan.done < plan.passes else "the pass count")
    return (f"progressive: {plan.done} pass(es) in {plan.elapsed():.2f} s (ended by {ended}), "
            f"{settings.samples * plan.done} samples per pixel; the last pass gathered {last.global_gather} "
            f"global and {last.caustic_gather} caustic photons per estimate within {last.max_radius:.4g}")


def cut_out(geometry, scene):
    """Let every ray through the holes that the scene's materials' alpha makes (Geometry.cut_out)."""
    cut = scene.materials.cut_out
    if not np.any(cut):
        return
    tables = scene_material_table(scene)

    def passes(prim, u, v):
        through = np.empty(len(prim), bool)
        with timing.timed("shading"):
            shading.passes_through(geometry.tables, tables, scene.material_index, np.ascontiguousarray(prim, np.int64),
                                   np.ascontiguousarray(u, np.float32), np.ascontiguousarray(v, np.float32), through)
        return through

    geometry.cut_out(cut[scene.material_index], passes)


def prepare_kernels(report=None):
    """Compile the render kernels, or load them from their cache, unless this process has: a sentence on
    what was done and how long it took, or None. report(message) is told before and after a compile."""
    return warm_up.warm_up(report)
