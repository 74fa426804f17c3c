"""Camera rays to passes: the light terms I1..I4 and emission, each into its own pass.

The image is rendered in batches of whole pixels in raster order; each batch
draws its random numbers from its own stream (sampling.rng), so the image
depends on the seed alone, not on threads or timing. Per batch, arrays of
samples flow through: camera rays -> nearest hits -> shading -> per-pixel means.
"""

import time
from dataclasses import dataclass, field

import numpy as np

from . import film, sampling
from .camera import RayGenerator
from .geometry import Geometry
from .lights import build_lights
from . import materials
from .parallel import WORKERS, run_batches
from .photons import trace_maps
from .sampling import gather, scatter
from .scene import validate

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


def render(scene, settings, progress=None):
    """Render every pass of `scene`. progress(fraction, message) may return False to cancel."""
    started = time.perf_counter()
    settings = settings.validate()
    scene, warnings = validate(scene)
    report = progress or (lambda fraction, message: True)

    t = time.perf_counter()
    geometry = Geometry(scene.positions, scene.triangles, scene.corner_normals)
    lights = build_lights(scene, geometry)
    stats = {"triangles": scene.triangle_count, "lights": len(lights), "seconds_bvh": time.perf_counter() - t}

    # --- Stage 1: photon tracing into the maps ---------------------------------------
    t = time.perf_counter()
    maps, map_stats, notes = trace_maps(scene, geometry, lights, settings,
                                        lambda f, message: report(PHOTON_SHARE * f, message))
    if maps is None:
        raise Cancelled()
    stats.update(map_stats, seconds_photons=time.perf_counter() - t)

    # --- Stage 2: camera rays, reading the maps --------------------------------------
    t = time.perf_counter()
    passes, nonfinite = _camera_pass(scene, settings, geometry, lights, maps,
                                     lambda f, message: report(PHOTON_SHARE + (1.0 - PHOTON_SHARE) * f, message))
    stats["seconds_camera"] = time.perf_counter() - t
    if nonfinite:
        warnings.append(f"{nonfinite} camera samples had NaN or infinite values and were set to zero")

    film.combine(passes)
    stats.update(seconds_total=time.perf_counter() - started, seconds_embree=geometry.seconds,
                 threads=WORKERS, rays=geometry.rays, samples_per_pixel=settings.samples,
                 width=scene.camera.width, height=scene.camera.height)
    return RenderResult(passes=passes, stats=stats, warnings=warnings, log=notes)


def _camera_pass(scene, settings, geometry, lights, maps, report):
    cam = scene.camera
    width, height, spp = cam.width, cam.height, settings.samples
    generator = RayGenerator(cam)
    passes = film.new_passes(width, height)
    flat = {name: image.reshape(width * height, -1) for name, image in passes.items()}
    pixels = width * height
    per_batch = max(1, BATCH_SAMPLES // spp)
    batches = -(-pixels // per_batch)
    nonfinite = [0]
    done_pixels = [0]

    def batch(b):
        p0, p1 = b * per_batch, min(pixels, (b + 1) * per_batch)
        rng = sampling.rng(settings.seed, sampling.STREAM_CAMERA, b)
        pixel = np.repeat(np.arange(p0, p1, dtype=np.int64), spp)
        u = sampling.uniform(rng, 2, len(pixel))
        x = (pixel % width).astype(np.float32) + (0.5 + film.filter_offsets(u[0], settings.filter_width))
        y = (pixel // width).astype(np.float32) + (0.5 + film.filter_offsets(u[1], settings.filter_width))
        first = (np.arange(len(pixel)) % spp) < MAP_SAMPLES_PER_PIXEL
        samples = shade_camera_rays(scene, geometry, lights, maps, generator, generator.rays(x, y), first, rng)
        means, bad_count = {}, 0
        for name, values in samples.items():
            if not np.isfinite(values.sum()):
                bad = ~np.isfinite(values)
                bad_count += int(np.count_nonzero(np.any(bad, axis=0)))
                values = np.where(bad, np.float32(0.0), values)
            if name == "Depth":
                # not a light quantity: the first sample's, as in Blender
                means[name] = values[:, ::spp].T
            elif name == "Photon Map":
                m = min(spp, MAP_SAMPLES_PER_PIXEL)
                means[name] = film.pixel_means(values.reshape(3, -1, spp)[:, :, :m].reshape(3, -1), m)
            else:
                means[name] = film.pixel_means(values, spp)
        return p0, p1, means, bad_count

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


def shade_camera_rays(scene, geometry, lights, maps, generator, rays, map_samples, rng):
    """Per-sample values (c, n) float32 of the passes a camera ray fills, by pass name.

    map_samples (n,) marks the samples that look the photon map up for the
    Photon Map pass.

    "Alpha" is the Combined pass's alpha; Combined's colour is the sum of the
    light terms, formed once per pixel by film.combine.
    """
    n = rays.origins.shape[1]
    hits = geometry.intersect(rays.origins, rays.directions, rays.tmax)
    hit = hits.hit
    emission = np.zeros((3, n), np.float32)
    direct = np.zeros((3, n), np.float32)
    depth = np.full((1, n), film.DEPTH_OF_BACKGROUND, np.float32)
    normal = np.zeros((3, n), np.float32)
    albedo = np.zeros((3, n), np.float32)
    photon_view = np.zeros((3, n), np.float32)
    alpha = hit.astype(np.float32) if scene.film_transparent else np.ones(n, np.float32)

    # Lights seen directly add their radiance and let the ray pass, as in Cycles.
    t_first = None
    for light in lights:
        if not light.camera_visible:
            continue
        if t_first is None:
            t_first = np.where(hit, hits.t, rays.tmax)
        mask, radiance = light.visible(rays.origins, rays.directions, t_first)
        emission += np.where(mask, radiance, np.float32(0.0))

    if not scene.film_transparent and np.any(scene.world > 0.0):
        emission += np.where(hit, np.float32(0.0), sampling.column(scene.world))

    idx = np.flatnonzero(hit)
    if len(idx):
        prim = hits.prim[idx]
        surface = geometry.surface(prim, hits.u[idx], hits.v[idx], gather(rays.directions, idx))
        m = np.take(scene.material_index, prim)
        wo = -gather(rays.directions, idx)
        c = materials.coefficients(scene.materials, m, np.maximum(sampling.dot(wo, surface.ns), 0.0))
        kd = c.diffuse
        if scene.emissive_triangles_any:
            emission[:, hit] += gather(scene.materials.emission_t, m)
        scatter(direct, hit, kd * (direct_irradiance(geometry, lights, surface, rng) * np.float32(1.0 / np.pi)))
        depth[0, hit] = generator.depth(surface.points)
        scatter(normal, hit, surface.ns)
        scatter(albedo, hit, kd)
        if maps.irradiance is not None:
            look = np.flatnonzero(map_samples[idx] & (kd.max(axis=0) > 0.0))
            e = maps.irradiance.lookup(gather(surface.points, look), gather(surface.ns, look), maps.max_radius)
            photon_view[:, idx[look]] = gather(kd, look) * (e * np.float32(1.0 / np.pi))

    return {"Emission": emission, "Direct": direct, "Depth": depth, "Normal": normal, "Albedo": albedo,
            "Photon Map": photon_view, "Alpha": alpha[None, :]}


def direct_irradiance(geometry, lights, surface, rng):
    """Irradiance E (3, k) float32 from every light at the surface points, with shadow rays.

    One sample per light per point; the shadow rays of all lights go to Embree
    in one batch.
    """
    k = surface.points.shape[1]
    if not lights or k == 0:
        return np.zeros((3, k), np.float32)
    samples = [light.sample_li(surface.points, surface.ns, rng) for light in lights]
    count = len(samples)
    wi = np.concatenate([s.wi for s in samples], axis=1) if count > 1 else samples[0].wi
    tmax = np.concatenate([s.tmax for s in samples]) if count > 1 else samples[0].tmax
    li = np.concatenate([np.broadcast_to(s.li, (3, k)) for s in samples], axis=1) if count > 1 else samples[0].li
    tile = (lambda a: np.tile(a, (1, count)) if a.ndim == 2 else np.tile(a, count)) if count > 1 else (lambda a: a)
    cos = sampling.dot(tile(surface.ns), wi)
    # Light must arrive on the side the surface is seen from by both normals:
    # the geometric test stops light leaking through thin walls.
    act = np.flatnonzero((cos > 0.0) & (sampling.dot(tile(surface.ng), wi) > 0.0) & (li.max(axis=0) > 0.0))
    contrib = np.zeros((3, k * count), np.float32)
    if len(act):
        w = gather(wi, act)
        origins = geometry.offset_origins(gather(tile(surface.points), act), tile(surface.prim)[act], w)
        free = act[~geometry.occluded(origins, w, tmax[act])]
        contrib[:, free] = gather(np.broadcast_to(li, (3, k * count)), free) * cos[free]
    return contrib.reshape(3, count, k).sum(axis=1) if count > 1 else contrib
