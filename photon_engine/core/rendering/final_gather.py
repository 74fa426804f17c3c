"""Final gathering (the indirect term I4): cosine rays from a surface point read the precomputed irradiance
where they meet a diffuse surface, through specular ones; a surface too close for the map is computed."""

import numpy as np

from ..kernels import timing
from ..lights import direct
from ..rays import sampling
from ..rays.geometry import FAR, Surface
from ..rays.sampling import take_columns
from ..surfaces import shading
from ..surfaces.tables import GatherRays, IrradianceQueries
from ..surfaces.programs import RAY_DIFFUSE
from ..surfaces.shading import GATHER_SPECULAR_DEPTH
from .context import add_distinct, add_repeated, at_hits


# A gather ray that meets a surface closer than this share of the map's
# estimate radius there would read light blurred over the corner it is in;
# it computes that surface's light itself instead.
CLOSE_SHARE = 1.0


# Gather rays traced at once. A whole batch at once took 240 MB at 64 rays per
# point (measured on the Cornell box), so about 4 GB a batch at 1024; 2^16 is
# a full batch at the default 4 rays (16,384 samples), as before.
GATHER_CHUNK_RAYS = 1 << 16


NO_NUMBERS = np.zeros((4, 0), np.float32)


def final_gather(ctx, surface, rays_per_point, rng, u=None, masks=None):
    """Indirect light (3, k): the mean of what `rays_per_point` cosine rays from each point find.

    What a ray finds at a diffuse surface is that surface's reflected light as
    the precomputed irradiance gives it (albedo / pi x E); a specular surface
    passes the ray on; light sources and the world found along the way are
    direct light or caustics, counted by their own terms, and add nothing.
    The result times the first surface's albedo is its indirect radiance. masks (k,): the media the points
    are in (with ctx.media): a gather ray's first segment is seen through them, and adds the light the
    volume map's photons scatter along it.
    """
    geometry, maps = ctx.geometry, ctx.maps
    k = surface.points.shape[1]
    r = rays_per_point
    per = max(1, GATHER_CHUNK_RAYS // r)
    if k > per:
        # in chunks of points: a batch's memory is bounded whatever the number of gather rays
        return np.concatenate([final_gather(ctx, surface.take(np.arange(a, min(k, a + per))), r, rng,
                                            None if u is None else u[:, a * r:min(k, a + per) * r],
                                            None if masks is None else masks[a:a + per])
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
    in_media = masks is not None and ctx.media is not None
    # the media each ray is in, by its path (a ray's index at the start: a path goes on as one ray)
    ray_masks = np.repeat(masks, r) if in_media else None
    for depth in range(GATHER_SPECULAR_DEPTH + 1):
        if n == 0:
            break
        hits = geometry.intersect_rows(o[:n], d[:n], np.full(n, FAR, f32))
        if in_media:
            _through_media(ctx, o[:n], d[:n], hits, ray_masks[path[:n]], beta[:n], found, r, rng, depth == 0)
        # roulette's numbers, where a ray may go on through a specular surface
        u = sampling.uniform(rng, 4, n) if specular and depth < GATHER_SPECULAR_DEPTH else NO_NUMBERS
        q_points, q_ng, q_ns, q_weight = (np.empty((3, n), f32) for _ in range(4))
        q_prim, q_path, q_t = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, f32)
        with timing.timed("shading"):
            n, count = shading.gather_bounce(
                g, ctx.tables, ctx.scene.material_index, hits, GatherRays(o[:n], d[:n], beta[:n], path[:n]), u,
                depth == GATHER_SPECULAR_DEPTH, GatherRays(next_o, next_d, next_beta, next_path),
                IrradianceQueries(q_points, q_ng, q_ns, q_prim, q_weight, q_path, q_t))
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
        if in_media and n:
            # a ray passed on through a surface that holds a medium (a liquid's glass) is in it after
            source = np.empty(len(ray_masks), np.int64)
            source[path[:len(hits.prim)]] = np.arange(len(hits.prim))
            went = source[next_path[:n]]
            ray_masks[next_path[:n]] = ctx.media.scene.through_surfaces(
                ray_masks[next_path[:n]], hits.prim[went], np.ascontiguousarray(d[went].T, np.float64),
                np.ascontiguousarray(next_d[:n].T, np.float64))
        o, next_o, d, next_d = next_o, o, next_d, d
        beta, next_beta, path, next_path = next_beta, beta, next_path, path
    return found.reshape(3, k, r).mean(axis=2)


def _through_media(ctx, o, d, hits, masks, beta, found, per_point, rng, first):
    """Gather rays o, d (rows (n, 3)) through the media from masks (n,): their throughput beta (n, 3) times
    the transmittance to their hits; on their first segment (first: the rays of each point in turn,
    per_point a point), the light the volume map's photons scatter along them added to found (3, n).
    That light is gathered along one of each point's rays, drawn at random, counted for all of them: the
    beam estimate costs more than the rest of a gather ray, and its light is part of a mean over the
    point's rays. (Beyond a specular surface the rays are dimmed by the media and gather none of their
    light.)"""
    media = ctx.media
    tmax = np.where(hits.prim >= 0, hits.t, FAR).astype(np.float64)
    crossings, tr, _ = media.segments(o.T, d.T, tmax, masks)
    beta *= tr.T
    if media.beams is None or not first:
        return
    points = len(tmax) // per_point
    pick = np.minimum((sampling.uniform(rng, 1, points)[0] * per_point).astype(np.int64), per_point - 1)
    one = np.arange(points) * per_point + pick
    sub = media.scene.crossings(np.ascontiguousarray(o[one].T), np.ascontiguousarray(d[one].T), tmax[one])
    light = media.scattered_photons(sub, o[one].T, d[one].T, tmax[one], masks[one], False)
    found[:, one] += light * np.float32(per_point)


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
        add_repeated(e, point, li * np.maximum(sampling.dot(take_columns(surface.ns, point), wi), 0.0))
    if maps.caustic_map is not None and len(maps.caustic_map):
        e += maps.caustic_map.irradiance(surface.points, surface.ns, ctx.settings.caustic_gather, maps.max_radius,
                                         occupied=maps.caustic_cells)
    u = sampling.uniform(rng, 2, k)
    d = sampling.to_world(sampling.cosine_hemisphere(u[0], u[1]), surface.ns)
    hits = geometry.intersect(geometry.offset_origins(surface.points, surface.prim, d), d)
    idx = np.flatnonzero(hits.hit)
    if len(idx):
        _, _, s3, _, c, _ = at_hits(ctx, hits, idx, d, np.full(d.shape[1], RAY_DIFFUSE + 8, np.int64))
        # E = pi x L found by a cosine ray; L = albedo / pi x E there
        add_distinct(e, idx, c.diffuse * maps.irradiance.lookup(s3.points, s3.ns, maps.max_radius))
    return e
