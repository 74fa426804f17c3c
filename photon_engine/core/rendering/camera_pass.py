"""The camera pass: camera rays to passes, the light terms I1..I4 and emission, each into its own pass.

The image is rendered in batches of whole pixels in raster order. The numbers a
pixel's samples share a use of (the filter's offset, light samples, gather
rays, specular bounces) are stratified across the pixel (qmc.PixelSampler);
the rest come from the batch's own stream (sampling.rng). Both depend on the
seed alone, not on threads or timing. Per batch, arrays of
samples flow through: camera rays -> nearest hits -> shading -> per-pixel means.
"""

from dataclasses import dataclass

import numpy as np

from ..kernels import timing
from ..kernels.threads import run_batches
from ..lights import direct
from ..rays import qmc, sampling
from ..rays.camera import RayGenerator
from ..rays.geometry import FAR
from ..rays.sampling import put_columns, take_columns
from ..surfaces import materials, programs, shading
from ..surfaces.tables import SpecularRays, Surfaces
from . import film
from .context import Context, add_distinct, at_hits
from .final_gather import final_gather
from .result import Cancelled
from .volume import CameraMedia, add_seen_through

# Camera samples per batch. Measured on the Cornell box (2 cores): 2^14 was
# fastest of 2^12..2^16; larger batches overflow the caches with their
# (3, n) temporaries, smaller ones pay numpy's per-call overhead. A batch
# takes about 10 ms, so a cancel is seen at once.
BATCH_SAMPLES = 1 << 14

# Photon-map lookups for the Photon Map pass are made for this many samples
# of each pixel at most (a lookup costs as much as several rays; the pass is
# a view of the map, and a few samples anti-alias it).
MAP_SAMPLES_PER_PIXEL = 4

# The camera sampler's uses of numbers (qmc.PixelSampler.pairs): the pixel filter's offset and the point
# on the lens, then at each depth of a camera path the specular bounce, the gather rays and each light's
# sample.
USE_FILTER, USE_LENS = 0, 1
USE_SPECULAR, USE_GATHER, USE_LIGHTS = 1, 3, 5


@dataclass(frozen=True)
class CameraPass:
    """What a camera pass hands on: its passes, and how many of its samples had non-finite values (set to 0)."""

    passes: dict           # name -> (h, w, c) float32, row 0 at the top
    nonfinite: int


def camera_pass(scene, settings, geometry, lights, maps, report, total_samples=None, media=None):
    """The camera's samples of one pass into new passes (CameraPass). report(fraction, message) may return
    False to cancel (Cancelled is raised). total_samples: how many samples per pixel the whole render takes
    (this pass's are the pixel sequence's settings.pass_index x samples on). media: the scene's
    (media.crossings.MediaScene), or None."""
    cam = scene.camera
    width, height, spp = cam.width, cam.height, settings.samples
    generator = RayGenerator(cam)
    ctx = Context(scene, geometry, lights, maps, settings, generator, min(spp, MAP_SAMPLES_PER_PIXEL))
    if media is not None:
        ctx.media = CameraMedia(media, np.asarray(cam.to_world, np.float64)[:3, 3], maps, settings)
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
    return CameraPass(passes, nonfinite[0])


def shade_camera_rays(ctx, rays, map_sample, rng):
    """Per-sample values (c, n) float32 of every pass, by pass name, for a batch of camera rays.

    The path follows the specular part of each surface (mirrors, glass, glossy
    lobes) up to max_depth bounces; at the diffuse part of every surface it
    meets, the four terms are computed as at a first hit: into their own
    passes at the first hit, into Specular behind a specular bounce. map_sample
    (n,) marks the samples that evaluate the photon-map terms.
    """
    scene, geometry, settings = ctx.scene, ctx.geometry, ctx.settings
    n = rays.origins.shape[1]
    out = {name: np.zeros((3, n), np.float32) for name in
           ("Emission", "Direct", "Specular", "Caustics", "Indirect", "Photon Map", "Normal", "Albedo",
            "Volume Direct", "Volume Indirect")}
    out["Depth"] = np.full((1, n), film.DEPTH_OF_BACKGROUND, np.float32)
    alpha = np.ones(n, np.float32)
    map_weight = np.float32(settings.samples / ctx.map_samples)

    sample = np.arange(n)                    # the camera sample each live path belongs to
    o, d, tmax = rays.origins, rays.directions, rays.tmax
    beta = np.ones((3, n), np.float32)       # path throughput
    sees_emission = np.ones(n, bool)         # the last bounce was a delta: light seen directly counts
    rays = np.full(n, programs.RAY_CAMERA, np.int64)   # what kind of ray each is (shader programs read it)
    media = ctx.media
    masks = None                             # the media each path is in
    if media is not None:
        # (an orthographic camera's rays start all over its plane: each ray's own)
        masks = (media.scene.masks_at(o) if getattr(scene.camera, "orthographic", False)
                 else np.full(n, media.camera_mask, np.int64))
    for depth in range(settings.max_depth + 1):
        first = depth == 0
        hits = geometry.intersect(o, d, tmax)
        hit = hits.hit
        if first:
            if scene.film_transparent:
                alpha = hit.astype(np.float32)
        through = None                      # (crossings, masks, throughput) at the rays' starts, with media
        if media is not None:
            through = (masks, beta)
            # (a ray that meets nothing goes on through the media for ever, whatever the clip distance)
            beta, masks, crossings = _through_media(ctx, first, o, d, np.where(hit, hits.t, FAR), masks, beta,
                                                    sample, rng, out, map_sample, map_weight)
            through = (crossings,) + through

        # --- light seen along the ray: shaped lights, the world where nothing is hit
        seen_target = out["Emission"] if first else out["Specular"]
        _add_light_seen(ctx, first, o, d, hits, sees_emission, beta, sample, seen_target, through)

        idx = np.flatnonzero(hit)
        if len(idx) == 0:
            break
        prim, wo, surface, m, c, roughness = at_hits(ctx, hits, idx, d, rays)
        b = take_columns(beta, idx)
        at = sample[idx]
        point_masks = None if media is None else masks[idx]    # the media at the hits
        if scene.emissive_triangles_any:
            add_distinct(seen_target, at, b * _emission_at_hits(ctx, hits, idx, prim, m, sees_emission, d, rays))
        if first:
            out["Depth"][0, at] = ctx.generator.depth(surface.points)
            put_columns(out["Normal"], at, surface.ns)
            put_columns(out["Albedo"], at, np.minimum(c.diffuse + c.specular + c.transmission, 1.0))

        # --- the four terms at the diffuse part, and glossy direct light
        terms = surface_terms(ctx, surface, m, c, roughness, wo, map_sample[at], first, rng, at, depth, point_masks)
        # every camera ray met a surface (at is then 0..n-1): added whole
        _add_terms(out, terms, first, None if first and len(at) == n else at, b, map_weight)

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
        go, lobe, o_next, d_next, beta = step
        if media is not None:
            hit_index = idx[go]
            masks = media.scene.through_surfaces(masks[hit_index], hits.prim[hit_index],
                                                 take_columns(d, hit_index).astype(np.float64),
                                                 d_next.astype(np.float64))
        o, d = o_next, d_next
        smooth = roughness[go] < materials.SMOOTH_ROUGHNESS
        # light reached through a delta bounce, or through glass (never light-sampled), counts when seen
        sees_emission = smooth | (lobe == materials.LOBE_TRANSMISSION)
        tmax = np.full(len(go), FAR, np.float32)
        sample = at[go]
        rays = np.where(lobe == materials.LOBE_TRANSMISSION, programs.RAY_TRANSMISSION,
                        programs.RAY_GLOSSY).astype(np.int64) + 8 * (depth + 1)
    out["Alpha"] = alpha[None, :]
    return out


def _through_media(ctx, first, o, d, tmax, masks, beta, sample, rng, out, map_sample, map_weight):
    """The light the media along rays o, d (to tmax (n,), from the media masks (n,)) send towards their
    starts, times the paths' throughput beta, into the passes (their emission into Emission, light scattered
    once into Volume Direct, the volume map's into Volume Indirect, on the map samples only as the caustic
    map is read; all into Specular behind a specular bounce). Returns the throughput through them and the
    masks at their ends and their crossings."""
    media = ctx.media
    crossings, tr, after = media.segments(o, d, tmax, masks)
    emitted = media.emitted(crossings, o, d, tmax, masks, beta)
    add_distinct(out["Emission"] if first else out["Specular"], sample, emitted)
    once = media.single_scattering(ctx, crossings, o, d, tmax, masks, rng)
    add_distinct(out["Volume Direct"] if first else out["Specular"], sample, beta * once)
    if media.beams is not None:
        look = np.flatnonzero(map_sample[sample])
        if len(look):
            sub = media.scene.crossings(np.ascontiguousarray(take_columns(o, look)),
                                        np.ascontiguousarray(take_columns(d, look)), tmax[look])
            photons = media.scattered_photons(sub, take_columns(o, look), take_columns(d, look), tmax[look],
                                              masks[look], True)
            add_distinct(out["Volume Indirect"] if first else out["Specular"], sample[look],
                         take_columns(beta, look) * photons * map_weight)
    return beta * tr, after, crossings


def _add_light_seen(ctx, first, o, d, hits, sees_emission, beta, sample, target, through=None):
    """Add to target (3, n) the light that rays o, d (their hits) see on their way: shaped lights (those
    the camera sees, at the first hit), and the world where they meet nothing. sees_emission (k,): the
    rays whose last bounce lets light seen count; beta their throughput (through the media to their hits),
    sample their camera samples; through, in a scene with media: (crossings, masks, throughput) of the rays
    at their starts, by which a light is dimmed as far as it is."""
    hit, world = hits.hit, ctx.world
    use = ctx.light_table.shaped & (ctx.light_table.camera_visible | (not first))
    if np.any(use) and through is not None:
        crossings, masks, before = through
        with timing.timed("shading"):
            add_seen_through(ctx.light_table.kinds, ctx.light_table.rows, use, ctx.media.scene.tables, crossings,
                             masks, np.ascontiguousarray(o, np.float32), np.ascontiguousarray(d, np.float32),
                             np.ascontiguousarray(np.where(hit, hits.t, FAR), np.float32), sees_emission,
                             np.ascontiguousarray(before, np.float32), np.ascontiguousarray(sample, np.int64), target)
    elif np.any(use):
        with timing.timed("shading"):
            direct.add_seen(ctx.light_table.kinds, ctx.light_table.rows, use, np.ascontiguousarray(o, np.float32),
                            np.ascontiguousarray(d, np.float32),
                            # a ray that meets nothing leaves the scene (and may see a sun's disc)
                            np.ascontiguousarray(np.where(hit, hits.t, FAR), np.float32), sees_emission,
                            np.ascontiguousarray(beta, np.float32), np.ascontiguousarray(sample, np.int64),
                            target)
    if world and not (first and ctx.scene.film_transparent):
        at = np.flatnonzero(~hit & sees_emission)
        add_distinct(target, sample[at], world.radiance_from(take_columns(d, at)) * take_columns(beta, at))


def _emission_at_hits(ctx, hits, idx, prim, m, sees_emission, d, rays):
    """Emitted radiance (3, k) of the emissive triangles at the hits idx (materials m) of rays along d of
    kinds rays (programs.RAY_*), where it counts."""
    e = take_columns(ctx.scene.materials.emission_t, m) * sees_emission[idx]
    if ctx.emission_textured:
        factor = np.empty((3, len(idx)), np.float32)
        with timing.timed("shading"):
            shading.emission_factors(ctx.geometry.tables, ctx.tables, np.ascontiguousarray(m, np.int32), prim,
                                     np.ascontiguousarray(hits.u[idx]), np.ascontiguousarray(hits.v[idx]),
                                     np.ascontiguousarray(take_columns(d, idx), np.float32),
                                     np.ascontiguousarray(rays[idx], np.int64), factor)
        e = e * factor
    return e


def _add_terms(out, terms, first, into, b, map_weight):
    """Add a hit's Terms, times the paths' throughput b, into their passes (into: the camera samples, None for
    all in order): each into its own at the first hit, into Specular behind a specular bounce."""
    targets = ("Direct", "Caustics", "Indirect") if first else ("Specular",) * 3
    caustics = None if terms.caustics is None else terms.caustics * map_weight
    for name, value in zip(targets, (terms.direct, caustics, terms.indirect)):
        if value is not None:
            add_distinct(out[name], into, b * value)
    if terms.glossy is not None:
        add_distinct(out["Specular"], into, b * terms.glossy)
    if first and terms.photon_view is not None:
        add_distinct(out["Photon Map"], into, terms.photon_view * map_weight)


def _specular_bounce(ctx, on, prim, wo, surface, m, roughness, c, b, u):
    """Russian roulette and a new direction from the specular part (s, t) of the hits `on` (those whose
    material has one, at least one), with the numbers u (4, len(on)) (as shading.scatter_at takes them).

    Returns (go, lobe, origins, directions, throughput) of the paths that go
    on (go indexes the hits), or None when none does.
    """
    k = len(on)
    go, lobe = np.empty(k, np.int64), np.empty(k, np.int8)
    o, d, beta = (np.empty((3, k), np.float32) for _ in range(3))
    at = Surfaces(surface.points, surface.ng, surface.ns, surface.front, m, c.diffuse, c.specular, c.transmission,
                  roughness)
    with timing.timed("shading"):
        count = shading.specular_scatter(ctx.geometry.tables, ctx.tables, np.ascontiguousarray(on, np.int64), prim,
                                         at, np.ascontiguousarray(wo), np.ascontiguousarray(b, np.float32), u,
                                         SpecularRays(go, lobe, o, d, beta))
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


def surface_terms(ctx, surface, m, c, roughness, wo, map_sample, first, rng, columns, depth, masks=None):
    """The light terms at surface points with coefficients c and specular roughness (k,), seen from wo
    (first: seen by the camera).

    rng is the batch's PixelSampler; columns (k,) are the points' camera samples in the batch, and depth
    the path's bounces so far (which of the sampler's uses they draw). masks (k,): the media the points are
    in (with ctx.media)."""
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
        wi, li, point = direct.sample_direct(ctx.geometry, ctx.light_table, _subset(surface, need), rng, u,
                                             _shadows_through_media(ctx, masks, need))
        terms.direct = np.zeros((3, k), np.float32)
        g = np.zeros((3, k), np.float32)
        alpha = np.square(roughness).astype(np.float32)
        with timing.timed("shading"):
            at = direct.LitPoints(kd, c.specular, alpha, glossy, np.ascontiguousarray(wo), surface.ns, surface.ng,
                                  np.ascontiguousarray(m, np.int64))
            direct.reflect_samples(need, point, wi, li, at, ctx.tables, terms.direct, g)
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
            found = final_gather(ctx, _subset(surface, at), r, rng, u, None if masks is None else masks[at])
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


def _shadows_through_media(ctx, masks, need):
    """sample_direct's `through` for shadow rays from the surface points `need` of the batch's hits, in the
    media masks (all the hits'), or None in a scene without media."""
    if ctx.media is None or masks is None:
        return None
    masks = masks[need]
    return lambda origins, directions, tmax, point: ctx.media.transmittance(origins, directions,
                                                                            tmax.astype(np.float64), masks[point])


def _subset(surface, index):
    """surface.take(index) for the sorted distinct indices of a flatnonzero; the surface itself when they
    are all of it (most hits, in most scenes: no copy)."""
    return surface if len(index) == surface.points.shape[1] else surface.take(index)


def _reflected(k, kd, at, irradiance):
    """Diffuse radiance (3, k): albedo / pi x irradiance at the columns `at`, zero elsewhere."""
    out = np.zeros((3, k), np.float32)
    put_columns(out, at, take_columns(kd, at) * irradiance * np.float32(1.0 / np.pi))
    return out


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
