"""Camera rays to passes: the light terms I1..I4 and emission, each into its own pass.

The image is rendered in batches of whole pixels in raster order. The numbers a
pixel's samples share a use of (the filter's offset, light samples, gather
rays, specular bounces) are stratified across the pixel (qmc.PixelSampler);
the rest come from the batch's own stream (sampling.rng). Both depend on the
seed alone, not on threads or timing. Per batch, arrays of
samples flow through: camera rays -> nearest hits -> shading -> per-pixel means.
"""

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..photons import aiming
from ..lights import direct
from . import film
from ..photons import importance
from ..rays import qmc
from ..rays import sampling
from ..surfaces import shading
from ..surfaces.shading import GATHER_SPECULAR_DEPTH
from ..kernels import timing, warm_up
from ..rays.camera import RayGenerator
from ..rays.geometry import FAR, Geometry, Surface
from ..lights.build import build_lights
from ..surfaces import materials
from ..kernels import threads
from ..kernels.threads import run_batches
from ..maps.map_cache import maps_key, scene_key
from ..photons.tracing import can_focus, search_radius, trace_maps
from . import progressive
from ..rays.sampling import take_columns, put_columns
from ..scene.records import validate

# Camera samples per batch. Measured on the Cornell box (2 cores): 2^14 was
# fastest of 2^12..2^16; larger batches overflow the caches with their
# (3, n) temporaries, smaller ones pay numpy's per-call overhead. A batch
# takes about 10 ms, so a cancel is seen at once.
BATCH_SAMPLES = 1 << 14

# The share of the progress bar given to photon tracing.
PHOTON_SHARE = 0.3

# Photon-map lookups for the Photon Map pass are made for this many samples
# of each pixel at most (a lookup costs as much as several rays; the pass is
# a view of the map, and a few samples anti-alias it).
MAP_SAMPLES_PER_PIXEL = 4


class Cancelled(Exception):
    """The user stopped the render."""


@dataclass
class RenderResult:
    passes: dict                                 # name -> (h, w, c) float32, row 0 at the top
    stats: dict = field(default_factory=dict)    # measured figures: seconds per phase, rays, counts
    warnings: list = field(default_factory=list)
    log: list = field(default_factory=list)      # what was traced and what was skipped, in words


def render(scene, settings, progress=None, map_cache=None, map_directory=None, on_pass=None):
    """Render every pass of `scene`. progress(fraction, message) may return False to cancel.

    map_cache (a map_cache.MapCache) keeps the photon maps between renders:
    when nothing they depend on changed, they are read from it, not traced
    again. map_directory: also save them there, one file per key, and read a
    file whose key matches.

    With settings.passes other than 1 the render is progressive
    (core/progressive.py): after each pass that another follows,
    on_pass(passes, done, seconds) is given the mean of the passes so far
    (Combined made), and may return False to stop there (the result is then
    those passes). A cancel after the first pass ends the render with the
    passes done (stats["cancelled"] says so); a cancel in the first raises
    Cancelled.
    """
    started = time.perf_counter()
    report = progress or (lambda fraction, message: True)
    settings = progressive.check(settings.validate())
    scene, warnings = validate(scene)
    settings.check_against(scene)
    kernels = prepare_kernels(lambda message: report(0.0, message))
    probe = timing.Probe()

    t = time.perf_counter()
    geometry = Geometry(scene.positions, scene.triangles, scene.corner_normals)
    cut_out(geometry, scene)
    lights = build_lights(scene, geometry)
    stats = {"triangles": scene.triangle_count, "lights": len(lights), "seconds_bvh": time.perf_counter() - t,
             "images": len(scene.textures), "texture_bytes": scene.textures.nbytes if len(scene.textures) else 0}
    notes_textures = []
    if len(scene.textures):
        names = ", ".join(scene.textures.names[:4]) + (", ..." if len(scene.textures) > 4 else "")
        notes_textures.append(f"textures: {len(scene.textures)} image(s) held in "
                              f"{stats['texture_bytes'] / 2 ** 20:.2f} MiB ({names})")

    # Photons where they are seen: the camera paths' marks, made once for every pass (and every frame of
    # the views the scene holds); the lights' aims, learned from pilot photons at the first tracing.
    focus_of, focus_digest, made = None, None, []
    if settings.importance and lights and (settings.global_photons > 0 or settings.caustic_photons > 0):
        marks, checked = _marks(scene, geometry, lights, settings, stats)
        settings = replace(settings, max_radius=marks.radius)
        focus_digest = marks.digest()
        notes_textures.append(marks.describe())

        def make_focus():
            if not made:
                t = time.perf_counter()
                made.append(aiming.focus(scene, geometry, lights, settings, marks, checked))
                stats["seconds_aiming"] = stats.get("seconds_aiming", 0.0) + time.perf_counter() - t
            return made[0]
        focus_of = make_focus

    plan = progressive.Plan(settings, started)
    if map_cache is not None:
        map_cache.begin_render()
    if plan.warning:
        warnings.append(plan.warning)
    radius = search_radius(scene, settings)
    # what the maps depend on in the scene, hashed once for all the passes' keys
    scene_digest = scene_key(scene) if map_cache is not None else None
    total = film.Sum()
    notes, sources, cancelled, nonfinite = [], [], False, 0
    previous = None     # the last pass's global map: its photons place this pass's irradiance bins
    while plan.more():
        pass_started = time.perf_counter()
        s = progressive.pass_settings(settings, plan.done, radius)
        status = plan.status() + ": " if plan.passes > 1 else ""

        def pass_report(start, share):
            """progress for one stage of the pass, which takes `share` of it from `start` on"""
            return lambda f, message: report(plan.fraction(start + share * f), status + message)

        try:
            # --- Stage 1: photon tracing into the maps -------------------------------------------
            t = time.perf_counter()
            maps, map_stats, pass_notes = _photon_maps(scene, geometry, lights, s, pass_report(0.0, PHOTON_SHARE),
                                                       map_cache, map_directory, warnings, scene_digest, previous,
                                                       focus_of, focus_digest)
            previous = maps.global_map      # (the pass before's is let go)
            pass_stats = dict(map_stats, seconds_photons=time.perf_counter() - t)
            pass_stats.update(probe.mark("photons"))   # with the BVH build and validation before it

            # --- Stage 2: camera rays, reading the maps (never a bin across a wall of this scene) ---
            t = time.perf_counter()
            with maps.tested_against(geometry):
                passes, bad = _camera_pass(scene, s, geometry, lights, maps,
                                           pass_report(PHOTON_SHARE, 1.0 - PHOTON_SHARE),
                                           plan.passes * settings.samples)
            pass_stats["seconds_camera"] = time.perf_counter() - t
            pass_stats.update(probe.mark("camera"))
        except Cancelled:
            if plan.done == 0:
                raise
            cancelled = True
            break
        # only a pass that is in the image counts in the figures
        _add_stats(stats, pass_stats)
        nonfinite += bad
        sources.append(map_stats.get("maps_source"))
        if plan.done == 0:
            notes = pass_notes
        total.add(passes)
        plan.finished(time.perf_counter() - pass_started)
        if on_pass is not None and plan.more():
            if on_pass(total.mean(), plan.done, plan.elapsed()) is False:
                cancelled = True
                break

    if nonfinite:
        warnings.append(f"{nonfinite} camera samples had NaN or infinite values and were set to zero")
    passes = total.mean(last=True)
    stats["maps_source"] = sources[0] if len(set(sources)) == 1 else "+".join(sorted(set(sources)))
    if made:
        notes = [made[0].describe()] + notes
    if plan.passes > 1 or cancelled:
        notes = notes + [progressive_note(settings, plan, radius, cancelled)]
    stats.update(seconds_total=time.perf_counter() - started, seconds_embree=geometry.seconds,
                 threads=threads.WORKERS, rays=geometry.rays, samples_per_pixel=settings.samples * plan.done,
                 passes=plan.done, seconds_passes=list(plan.pass_seconds), cancelled=cancelled,
                 width=scene.camera.width, height=scene.camera.height)
    return RenderResult(passes=passes, stats=stats, warnings=warnings,
                        log=([kernels] if kernels else []) + notes_textures + notes)


def _marks(scene, geometry, lights, settings, stats):
    """(the render's Importance, the lights' aiming.Check or None). Where the global map alone is traced and
    every light's check photons land where a first look of importance.FIRST_PATHS camera paths marks nearly
    all (a lamp in a closed room), that look is the importance: its global map keeps every photon, untested,
    and the camera paths to aim by are not needed. Else the full count of camera paths marks the scene."""
    views = _views(scene)
    checked = None
    t = time.perf_counter()
    if settings.global_photons > 0:
        checked = aiming.check(scene, geometry, lights, settings)
    stats["seconds_aiming"] = time.perf_counter() - t
    t = time.perf_counter()
    marks = None
    if checked is not None and not (settings.caustic_photons > 0 and can_focus(scene)):
        marks = importance.build(scene, geometry, settings, views=views, paths=importance.FIRST_PATHS)
        if not checked.everywhere(marks):
            marks = None
    if marks is None:
        marks = importance.build(scene, geometry, settings, views=views)
    stats["seconds_importance"] = time.perf_counter() - t
    return marks, checked


def _views(scene):
    """The cameras photons are placed for: every frame's (scene.views, in their order, so that each frame of
    an animation has the same: this frame's camera is among them, if perhaps a rounding apart), or the
    scene's camera alone."""
    return tuple(scene.views) or (scene.camera,)


def progressive_note(settings, plan, radius, cancelled):
    """What the passes were, in words."""
    last = progressive.pass_settings(settings, plan.done - 1, radius)
    ended = ("cancelled" if cancelled else "the time limit" if plan.done < plan.passes else "the pass count")
    return (f"progressive: {plan.done} pass(es) in {plan.elapsed():.2f} s (ended by {ended}), "
            f"{settings.samples * plan.done} samples per pixel; the last pass gathered {last.global_gather} "
            f"global and {last.caustic_gather} caustic photons per estimate within {last.max_radius:.4g}")


def _add_stats(stats, new):
    """Add a pass's figures to the render's: counts and seconds summed, the maps' bytes the largest pass's
    (one pass's maps are held at a time), anything else kept from the first pass."""
    for key, value in new.items():
        if key not in stats:
            stats[key] = value
        elif key.endswith("_bytes"):
            stats[key] = max(stats[key], value)
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            stats[key] += value


def cut_out(geometry, scene):
    """Let every ray through the holes that the scene's materials' alpha makes (Geometry.cut_out)."""
    cut = scene.materials.cut_out
    if not np.any(cut):
        return
    tables = shading.scene_material_tables(scene)

    def passes(prim, u, v):
        through = np.empty(len(prim), bool)
        with timing.timed("shading"):
            shading.passes_through(tables, scene.material_index, np.ascontiguousarray(prim, np.int32),
                                   np.ascontiguousarray(u, np.float32), np.ascontiguousarray(v, np.float32), through)
        return through

    geometry.cut_out(cut[scene.material_index], passes)


def prepare_kernels(report=None):
    """Compile the render kernels, or load them from their cache, unless this process has: a sentence on
    what was done and how long it took, or None. report(message) is told before and after a compile."""
    return warm_up.warm_up(report)


def _photon_maps(scene, geometry, lights, settings, report, cache, directory, warnings, scene_digest=None,
                 bins_from=None, focus_of=None, focus_digest=None):
    """Stage 1: the maps from the cache when their key matches, else traced (and kept there). bins_from: the
    previous pass's global map (see photons.trace_maps); a pass's maps are still fixed by its key, since the
    previous pass's are. focus_of() gives the render's aiming.Focus, made only when photons are traced;
    focus_digest is its importance's digest."""

    def saved(write):
        """Notes on a write of the maps to `directory`; a folder that cannot be written is a warning."""
        try:
            path = write()
        except OSError as error:
            warnings.append(f"the photon maps could not be saved in {directory} ({error}); the render goes on")
            return []
        return [f"photon maps saved to {path}"] if path else []

    key = found = None
    if cache is not None:
        key = maps_key(scene, settings, scene_digest, focus_digest)
        try:
            found = cache.get(key, directory)
        except ValueError as error:
            warnings.append(f"{error}; tracing the photon maps again")
    if found is not None:
        maps, map_stats, notes, source = found
        report(1.0, f"Photon maps read from {source}")
        notes = [f"photon maps reused from {source} (nothing they depend on changed): " + "; ".join(notes)]
        if source == "memory" and directory:
            notes += saved(lambda: cache.ensure_saved(key, directory))
        return maps, dict(map_stats, maps_source=source, maps_key=key), notes
    maps, map_stats, notes = trace_maps(scene, geometry, lights, settings, report, bins_from,
                                        focus_of() if focus_of is not None else None)
    if maps is None:
        raise Cancelled()
    if cache is not None:
        notes = notes + saved(lambda: cache.put(key, maps, map_stats, notes, directory, settings.pass_index))
    return maps, dict(map_stats, maps_source="traced", maps_key=key), notes


@dataclass
class Context:
    """What shading reads: the scene, its Embree geometry, the lights and the maps."""

    scene: object
    geometry: object
    lights: list
    maps: object
    settings: object
    generator: object
    # Photon-map terms (Caustics, Photon Map) are evaluated on this many of a
    # pixel's samples, each weighted by spp / that many.
    map_samples: int = 1
    tables: tuple = None      # the material table as the compiled kernels read it (shading.material_tables)
    light_table: object = None  # the lights as the compiled kernels read them (direct.LightTable)
    has_specular: np.ndarray = None   # per material: has it a specular part (scene.Materials.has_specular)
    specular: bool = None     # whether any material has (else no path goes on from a hit)
    emission_textured: bool = None    # whether any material's emission has a texture

    def __post_init__(self):
        if self.emission_textured is None:
            self.emission_textured = bool(np.any(self.scene.materials.emission_texture >= 0))
        if self.has_specular is None:
            self.has_specular = self.scene.materials.has_specular
        if self.specular is None:
            self.specular = bool(np.any(self.has_specular))
        if self.tables is None:
            self.tables = shading.scene_material_tables(self.scene)
        if self.light_table is None:
            self.light_table = direct.LightTable.build(self.lights)

    @property
    def world(self):
        """The light rays that leave the scene see (the world: Light.background), or None for a black world."""
        return next((light for light in self.lights if light.background), None)



def _camera_pass(scene, settings, geometry, lights, maps, report, total_samples=None):
    """The camera's samples of one pass into new passes: (passes, samples with non-finite values).
    total_samples: how many samples per pixel the whole render takes (this pass's are the pixel sequence's
    settings.pass_index x samples on)."""
    cam = scene.camera
    width, height, spp = cam.width, cam.height, settings.samples
    generator = RayGenerator(cam)
    ctx = Context(scene, geometry, lights, maps, settings, generator, min(spp, MAP_SAMPLES_PER_PIXEL))
    passes = film.new_passes(width, height)
    flat = {name: image.reshape(width * height, -1) for name, image in passes.items()}
    pixels = width * height
    per_batch = max(1, BATCH_SAMPLES // spp)
    batches = -(-pixels // per_batch)
    nonfinite = [0]
    done_pixels = [0]

    def batch(b):
        p0, p1 = b * per_batch, min(pixels, (b + 1) * per_batch)
        rng = qmc.PixelSampler(settings.seed, p0, spp,
                               sampling.rng(settings.seed, sampling.STREAM_CAMERA, b, settings.pass_index),
                               first=settings.pass_index * spp, total=total_samples)
        pixel = np.repeat(np.arange(p0, p1, dtype=np.int64), spp)
        u = rng.pairs(USE_FILTER, np.arange(len(pixel)), 2)
        x = (pixel % width).astype(np.float32) + (0.5 + film.filter_offsets(u[0], settings.filter_width))
        y = (pixel // width).astype(np.float32) + (0.5 + film.filter_offsets(u[1], settings.filter_width))
        map_sample = (np.arange(len(pixel)) % spp) < ctx.map_samples
        lens = rng.pairs(USE_LENS, np.arange(len(pixel)), 2) if generator.has_lens else None
        samples = shade_camera_rays(ctx, generator.rays(x, y, lens), map_sample, rng)
        means, bad_samples = {}, np.zeros(len(pixel), bool)
        for name, values in samples.items():
            if not np.isfinite(values.sum()):
                bad = ~np.isfinite(values)
                bad_samples |= np.any(bad, axis=0)
                values = np.where(bad, np.float32(0.0), values)
            if name == "Depth":
                # not a light quantity: the first sample's, as in Blender
                means[name] = values[:, ::spp].T
            else:
                means[name] = film.pixel_means(values, spp)
        return p0, p1, means, int(np.count_nonzero(bad_samples))

    def store(b, result):
        p0, p1, means, bad_count = result
        for name, mean in means.items():
            if name == "Alpha":
                flat["Combined"][p0:p1, 3:4] = mean
            else:
                flat[name][p0:p1] = mean
        nonfinite[0] += bad_count
        done_pixels[0] += p1 - p0
        return report(done_pixels[0] / pixels, f"Rendering {done_pixels[0]} / {pixels} pixels") is not False

    if not run_batches(batch, batches, store):
        raise Cancelled()
    return passes, nonfinite[0]


def _add(target, columns, values):
    """target[:, columns] += values (3, j), where columns (j,) may repeat (several light samples of one point)."""
    k = target.shape[1]
    for row in range(target.shape[0]):
        target[row] += np.bincount(columns, weights=values[row], minlength=k).astype(np.float32)


def _add_unique(target, columns, values):
    """target[:, columns] += values for distinct columns (None: every column, in order)."""
    if columns is None:
        target += values
        return
    for row in range(target.shape[0]):
        target[row, columns] += values[row]


def shade_camera_rays(ctx, rays, map_sample, rng):
    """Per-sample values (c, n) float32 of every pass, by pass name, for a batch of camera rays.

    The path follows the specular part of each surface (mirrors, glass, glossy
    lobes) up to max_depth bounces; at the diffuse part of every surface it
    meets, the four terms are computed as at a first hit: into their own
    passes at the first hit, into Specular behind a specular bounce. map_sample
    (n,) marks the samples that evaluate the photon-map terms.
    """
    scene, geometry, settings = ctx.scene, ctx.geometry, ctx.settings
    mats = scene.materials
    n = rays.origins.shape[1]
    out = {name: np.zeros((3, n), np.float32) for name in
           ("Emission", "Direct", "Specular", "Caustics", "Indirect", "Photon Map", "Normal", "Albedo")}
    out["Depth"] = np.full((1, n), film.DEPTH_OF_BACKGROUND, np.float32)
    alpha = np.ones(n, np.float32)
    map_weight = np.float32(settings.samples / ctx.map_samples)

    sample = np.arange(n)                    # the camera sample each live path belongs to
    o, d, tmax = rays.origins, rays.directions, rays.tmax
    beta = np.ones((3, n), np.float32)       # path throughput
    sees_emission = np.ones(n, bool)         # the last bounce was a delta: light seen directly counts
    world = ctx.world
    for depth in range(settings.max_depth + 1):
        first = depth == 0
        hits = geometry.intersect(o, d, tmax)
        hit = hits.hit
        if first:
            if scene.film_transparent:
                alpha = hit.astype(np.float32)

        # --- light seen along the ray: shaped lights, the world where nothing is hit
        seen_target = out["Emission"] if first else out["Specular"]
        use = ctx.light_table.shaped & (ctx.light_table.camera_visible | (not first))
        if np.any(use):
            with timing.timed("shading"):
                direct.add_seen(ctx.light_table.kinds, ctx.light_table.rows, use, np.ascontiguousarray(o, np.float32),
                                np.ascontiguousarray(d, np.float32),
                                # a ray that meets nothing leaves the scene (and may see a sun's disc)
                                np.ascontiguousarray(np.where(hit, hits.t, FAR), np.float32), sees_emission,
                                np.ascontiguousarray(beta, np.float32), np.ascontiguousarray(sample, np.int64),
                                seen_target)
        if world and not (first and scene.film_transparent):
            at = np.flatnonzero(~hit & sees_emission)
            _add_unique(seen_target, sample[at], world.radiance_from(take_columns(d, at)) * take_columns(beta, at))

        idx = np.flatnonzero(hit)
        if len(idx) == 0:
            break
        prim, wo, surface, m, c, roughness = _at_hits(ctx, hits, idx, d)
        b = take_columns(beta, idx)
        at = sample[idx]
        if scene.emissive_triangles_any:
            e = take_columns(mats.emission_t, m) * sees_emission[idx]
            if ctx.emission_textured:
                factor = np.empty((3, len(idx)), np.float32)
                with timing.timed("shading"):
                    shading.emission_factors(ctx.tables, np.ascontiguousarray(m, np.int32), prim,
                                             np.ascontiguousarray(hits.u[idx]), np.ascontiguousarray(hits.v[idx]),
                                             factor)
                e = e * factor
            _add_unique(seen_target, at, b * e)
        if first:
            out["Depth"][0, at] = ctx.generator.depth(surface.points)
            put_columns(out["Normal"], at, surface.ns)
            put_columns(out["Albedo"], at, np.minimum(c.diffuse + c.specular + c.transmission, 1.0))

        # --- the four terms at the diffuse part, and glossy direct light
        terms = surface_terms(ctx, surface, m, c, roughness, wo, map_sample[at], first, rng, at, depth)
        targets = ("Direct", "Caustics", "Indirect") if first else ("Specular",) * 3
        caustics = None if terms.caustics is None else terms.caustics * map_weight
        # every camera ray met a surface (at is then 0..n-1): added whole
        into = None if first and len(at) == n else at
        for name, value in zip(targets, (terms.direct, caustics, terms.indirect)):
            if value is not None:
                _add_unique(out[name], into, b * value)
        if terms.glossy is not None:
            _add_unique(out["Specular"], into, b * terms.glossy)
        if first and terms.photon_view is not None:
            _add_unique(out["Photon Map"], into, terms.photon_view * map_weight)

        # --- on through the specular part
        if depth == settings.max_depth:
            break
        on = np.flatnonzero(np.take(ctx.has_specular, m)) if ctx.specular else idx[:0]
        if len(on) == 0:
            break
        # the lobe's direction from one pair of stratified numbers, the roulette and Fresnel's choice from another
        step = _specular_bounce(ctx, on, prim, wo, surface, m, roughness, c, b,
                                rng.pairs(_use(depth, USE_SPECULAR), at[on], 4)[[2, 0, 1, 3]])
        if step is None:
            break
        go, lobe, o, d, beta = step
        smooth = roughness[go] < materials.SMOOTH_ROUGHNESS
        # light reached through a delta bounce, or through glass (never light-sampled), counts when seen
        sees_emission = smooth | (lobe == materials.LOBE_TRANSMISSION)
        tmax = np.full(len(go), FAR, np.float32)
        sample = at[go]
    out["Alpha"] = alpha[None, :]
    return out


def _at_hits(ctx, hits, idx, d):
    """(prim, wo, Surface, material, Coefficients, roughness) at the hits idx of rays with directions d."""
    k = len(idx)
    prim = hits.prim[idx]
    columns = [np.empty((3, k), np.float32) for _ in range(6)]
    front, m, roughness = np.empty(k, bool), np.empty(k, np.int32), np.empty(k, np.float32)
    with timing.timed("shading"):
        shading.surfaces(ctx.geometry.tables, ctx.tables, ctx.scene.material_index, hits.prim, hits.u, hits.v,
                         np.ascontiguousarray(d, np.float32), np.ascontiguousarray(idx, np.int64), *columns[:3],
                         front, m, *columns[3:], roughness)
    points, ng, ns, diffuse, specular, transmission = columns
    wo = -take_columns(d, idx)
    surface = Surface(prim=prim, points=points, ng=ng, ns=ns, front=front)
    return prim, wo, surface, m, materials.Coefficients(diffuse, specular, transmission), roughness


def _specular_bounce(ctx, on, prim, wo, surface, m, roughness, c, b, u):
    """Russian roulette and a new direction from the specular part (s, t) of the hits `on` (those whose
    material has one, at least one), with the numbers u (4, len(on)) (as shading.scatter_at takes them).

    Returns (go, lobe, origins, directions, throughput) of the paths that go
    on (go indexes the hits), or None when none does.
    """
    k = len(on)
    go, lobe = np.empty(k, np.int64), np.empty(k, np.int8)
    o, d, beta = (np.empty((3, k), np.float32) for _ in range(3))
    with timing.timed("shading"):
        count = shading.specular_scatter(ctx.geometry.tables, ctx.tables, np.ascontiguousarray(on, np.int64),
                                         prim, m, roughness, c.specular, c.transmission, np.ascontiguousarray(wo),
                                         surface.ns, surface.ng, surface.front, surface.points,
                                         np.ascontiguousarray(b, np.float32), u, go, lobe, o, d, beta)
    if count == 0:
        return None
    return go[:count], lobe[:count], o[:, :count], d[:, :count], beta[:, :count]


@dataclass
class Terms:
    """Radiance towards wo (3, k) of each term at a set of surface points (None: nothing there)."""

    direct: np.ndarray = None      # I1 off the diffuse part
    caustics: np.ndarray = None    # I3 (for map samples only; the caller weights it)
    indirect: np.ndarray = None    # I4
    glossy: np.ndarray = None      # direct light off rough specular lobes (part of I2)
    photon_view: np.ndarray = None  # the global map read directly (for map samples only)


def surface_terms(ctx, surface, m, c, roughness, wo, map_sample, first, rng, columns, depth):
    """The light terms at surface points with coefficients c and specular roughness (k,), seen from wo
    (first: seen by the camera).

    rng is the batch's PixelSampler; columns (k,) are the points' camera samples in the batch, and depth
    the path's bounces so far (which of the sampler's uses they draw)."""
    maps, settings = ctx.maps, ctx.settings
    k = surface.points.shape[1]
    terms = Terms()
    kd = c.diffuse
    diffuse = kd.max(axis=0) > 0.0
    rough = roughness >= materials.SMOOTH_ROUGHNESS
    glossy = rough & (c.specular.max(axis=0) > 0.0)
    need = np.flatnonzero(diffuse | glossy)
    if len(need) == 0:
        return terms

    # I1 and glossy direct light: one light sample per light, shared by both lobes
    if ctx.lights:
        u = np.stack([_light_numbers(rng, kind, _use(depth, USE_LIGHTS + 2 * light), columns[need])
                      for light, kind in enumerate(ctx.light_table.kinds)], axis=1)
        wi, li, point = direct.sample_direct(ctx.geometry, ctx.light_table, _subset(surface, need), rng, u)
        terms.direct = np.zeros((3, k), np.float32)
        g = np.zeros((3, k), np.float32)
        alpha = np.square(roughness).astype(np.float32)
        with timing.timed("shading"):
            direct.reflect_samples(need, point, wi, li, kd, c.specular, alpha, glossy, np.ascontiguousarray(wo),
                                   surface.ns, surface.ng, np.ascontiguousarray(m, np.int64),
                                   ctx.tables[shading.MT_FLOATS][shading.F_COAT],
                                   ctx.tables[shading.MT_FLOATS][shading.F_COAT_IOR], ctx.tables[shading.MT_COATS],
                                   ctx.tables[shading.MT_FLOATS][shading.F_MULTISCATTER], terms.direct, g)
        if np.any(glossy):
            terms.glossy = g

    at = np.flatnonzero(diffuse)
    if len(at) == 0:
        return terms

    # I3: the caustic map, where it has photons
    if maps.caustic_map is not None and len(maps.caustic_map):
        look = at[map_sample[at]]
        if len(look):
            e = maps.caustic_map.irradiance(take_columns(surface.points, look), take_columns(surface.ns, look),
                                            settings.caustic_gather, maps.max_radius, kernel="cone",
                                            occupied=maps.caustic_cells)
            terms.caustics = _reflected(k, kd, look, e)

    # I4: final gathering from the global map
    if maps.irradiance is not None:
        indirect = np.zeros((3, k), np.float32)
        if settings.final_gather_rays > 0:
            r = settings.final_gather_rays
            u = rng.pairs(_use(depth, USE_GATHER), columns[at], 2, per=r)
            found = final_gather(ctx, _subset(surface, at), r, rng, u)
            if len(at) == k:
                indirect = kd * found
            else:
                put_columns(indirect, at, take_columns(kd, at) * found)
        else:
            indirect = _reflected(k, kd, at, maps.indirect_irradiance.lookup(
                take_columns(surface.points, at), take_columns(surface.ns, at), maps.max_radius))
        terms.indirect = indirect
        look = at[map_sample[at]] if first else at[:0]
        if len(look):
            e = maps.irradiance.lookup(take_columns(surface.points, look), take_columns(surface.ns, look), maps.max_radius)
            terms.photon_view = _reflected(k, kd, look, e)
    return terms


def _subset(surface, index):
    """surface.take(index) for the sorted distinct indices of a flatnonzero; the surface itself when they
    are all of it (most hits, in most scenes: no copy)."""
    return surface if len(index) == surface.points.shape[1] else surface.take(index)


def _reflected(k, kd, at, irradiance):
    """Diffuse radiance (3, k): albedo / pi x irradiance at the columns `at`, zero elsewhere."""
    out = np.zeros((3, k), np.float32)
    put_columns(out, at, take_columns(kd, at) * irradiance * np.float32(1.0 / np.pi))
    return out


# A gather ray that meets a surface closer than this share of the map's
# estimate radius there would read light blurred over the corner it is in;
# it computes that surface's light itself instead.
CLOSE_SHARE = 1.0


# Gather rays traced at once. A whole batch at once took 240 MB at 64 rays per
# point (measured on the Cornell box), so about 4 GB a batch at 1024; 2^16 is
# a full batch at the default 4 rays (16,384 samples), as before.
GATHER_CHUNK_RAYS = 1 << 16

NO_NUMBERS = np.zeros((4, 0), np.float32)

# The camera sampler's uses of numbers (qmc.PixelSampler.pairs): the pixel filter's offset and the point
# on the lens, then at each depth of a camera path the specular bounce, the gather rays and each light's
# sample.
USE_FILTER, USE_LENS = 0, 1
USE_SPECULAR, USE_GATHER, USE_LIGHTS = 1, 3, 5


def _use(depth, use):
    return ((depth + 1) << 24) | use


def _light_numbers(rng, kind, use, columns):
    """(3, k) numbers for one light's samples (direct.sample_light): the point on its shape from one
    stratified pair; for emissive triangles the pair places the point in the triangle, and the third number
    picks the triangle."""
    if kind != direct.EMISSIVE:
        # the third number is the emissive triangles' pick alone
        return np.concatenate([rng.pairs(use, columns, 2), np.zeros((1, len(columns)), np.float32)])
    return rng.pairs(use, columns, 3)[[2, 0, 1]]


def final_gather(ctx, surface, rays_per_point, rng, u=None):
    """Indirect light (3, k): the mean of what `rays_per_point` cosine rays from each point find.

    What a ray finds at a diffuse surface is that surface's reflected light as
    the precomputed irradiance gives it (albedo / pi x E); a specular surface
    passes the ray on; light sources and the world found along the way are
    direct light or caustics, counted by their own terms, and add nothing.
    The result times the first surface's albedo is its indirect radiance.
    """
    geometry, maps = ctx.geometry, ctx.maps
    k = surface.points.shape[1]
    r = rays_per_point
    per = max(1, GATHER_CHUNK_RAYS // r)
    if k > per:
        # in chunks of points: a batch's memory is bounded whatever the number of gather rays
        return np.concatenate([final_gather(ctx, surface.take(np.arange(a, min(k, a + per))), r, rng,
                                            None if u is None else u[:, a * r:min(k, a + per) * r])
                               for a in range(0, k, per)], axis=1)
    g, n = geometry.tables, k * r
    f32 = np.float32
    o, d = np.empty((n, 3), f32), np.empty((n, 3), f32)
    if u is None:
        u = sampling.uniform(rng, 2, n)
    with timing.timed("shading"):
        shading.gather_rays(g, surface.prim, np.ascontiguousarray(surface.points, f32),
                            np.ascontiguousarray(surface.ns, f32), r, u, o, d)
    beta, path = np.ones((n, 3), f32), np.arange(n, dtype=np.int64)
    next_o, next_d, next_beta, next_path = np.empty_like(o), np.empty_like(d), np.empty_like(beta), np.empty_like(path)
    found = np.zeros((3, n), f32)
    specular = ctx.specular
    for depth in range(GATHER_SPECULAR_DEPTH + 1):
        if n == 0:
            break
        hits = geometry.intersect_rows(o[:n], d[:n], np.full(n, FAR, f32))
        # roulette's numbers, where a ray may go on through a specular surface
        u = sampling.uniform(rng, 4, n) if specular and depth < GATHER_SPECULAR_DEPTH else NO_NUMBERS
        q_points, q_ng, q_ns, q_weight = (np.empty((3, n), f32) for _ in range(4))
        q_prim, q_path, q_t = np.empty(n, np.int32), np.empty(n, np.int64), np.empty(n, f32)
        with timing.timed("shading"):
            n, count = shading.gather_bounce(g, ctx.tables, ctx.scene.material_index, hits.prim, hits.t, hits.u,
                                             hits.v, d[:n], beta[:n], path[:n], u, depth == GATHER_SPECULAR_DEPTH,
                                             next_o, next_d, next_beta, next_path, q_points, q_ng, q_ns, q_prim,
                                             q_weight, q_path, q_t)
        if count:
            points, ns = q_points[:, :count], q_ns[:, :count]
            e, blur = maps.irradiance.lookup(points, ns, maps.max_radius, with_radius=True)
            close = np.flatnonzero(q_t[:count] < CLOSE_SHARE * blur)
            if len(close):
                near = Surface(prim=q_prim[close], points=take_columns(points, close), ng=take_columns(q_ng, close),
                               ns=take_columns(ns, close), front=np.ones(len(close), bool))
                e[:, close] = _close_irradiance(ctx, near, rng)
            with timing.timed("shading"):
                shading.add_columns(found, q_path[:count], e, np.ascontiguousarray(q_weight[:, :count]))
        o, next_o, d, next_d = next_o, o, next_d, d
        beta, next_beta, path, next_path = next_beta, beta, next_path, path
    return found.reshape(3, k, r).mean(axis=2)


def _close_irradiance(ctx, surface, rng):
    """Irradiance (3, k) at surfaces too close to a gather ray's start for the map: direct light by
    shadow rays and the caustic map's, plus one further gather ray reading the global map.

    (The further ray stops at the first surface it meets; light it would find
    through a mirror or glass there is left out, a small loss in the corners
    this fallback serves.)"""
    geometry, maps = ctx.geometry, ctx.maps
    k = surface.points.shape[1]
    e = np.zeros((3, k), np.float32)
    if ctx.lights:
        wi, li, point = direct.sample_direct(geometry, ctx.light_table, surface, rng)
        _add(e, point, li * np.maximum(sampling.dot(take_columns(surface.ns, point), wi), 0.0))
    if maps.caustic_map is not None and len(maps.caustic_map):
        e += maps.caustic_map.irradiance(surface.points, surface.ns, ctx.settings.caustic_gather, maps.max_radius,
                                         occupied=maps.caustic_cells)
    u = sampling.uniform(rng, 2, k)
    d = sampling.to_world(sampling.cosine_hemisphere(u[0], u[1]), surface.ns)
    hits = geometry.intersect(geometry.offset_origins(surface.points, surface.prim, d), d)
    idx = np.flatnonzero(hits.hit)
    if len(idx):
        _, _, s3, _, c, _ = _at_hits(ctx, hits, idx, d)
        # E = pi x L found by a cosine ray; L = albedo / pi x E there
        _add_unique(e, idx, c.diffuse * maps.irradiance.lookup(s3.points, s3.ns, maps.max_radius))
    return e
