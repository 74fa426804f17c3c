"""What the camera's rays see of the media they cross: their transmittance, the media's emission, light
scattered once from the lamps (next-event estimation at a distance sampled along the ray) and the light
the volume map's photons scatter (the beam radiance estimate).

Single scattering takes, per ray and light, one distance: equiangular about a point of the light
(Kulla and Fajardo 2012) for lights with a place, or by the media's extinction for the sun and the world;
then one light sample from there, its shadow ray through the surfaces (Embree) and the media
(crossings), and the phase function between the light's direction and the ray's.
"""

import math
from collections import namedtuple

import numpy as np

from ..kernels import timing
from ..kernels.jit import compiled
from ..lights import direct
from ..lights.direct import AREA, EMISSIVE, POINT, SPOT, SUN, WORLD, light_hit, sample_light
from ..lights.environment import W_MAP
from ..maps.beam import beam_estimate, beam_map
from ..media import transport
from ..media.transport import coefficients_at, phase_at, scatter_distance, transmittance_to
from ..rays.geometry import FAR, example_geometry_tables
from ..rays.sampling import uniform
from .context import add_repeated

# A volume photon's radius is the distance to its VOLUME_GATHER-th nearest (at most the pass's search
# radius). Measured on the fog shaft sample (96 x 96, Cycles' 4096-sample reference, relative MSE at 4 and
# 16 samples): 30 gave 0.0425 in 5.1 s and 0.0183 in 8.5 s, 100 (the global map's gather) 0.0414 in 7.1 s
# and 0.0177 in 11.7 s: the beam estimate's cost grows with the photons a ray passes, its error hardly.
VOLUME_GATHER = 30

# Shadow rays of single scattering: origins, directions (j, 3), lengths (j,) float32, the media at their
# origins (j,) int64, their light / pdf times everything before (3, j) float32 and the ray each is for (j,).
ScatterSamples = namedtuple("ScatterSamples", "origins directions tmax masks value ray")


@compiled(inline="always")
def _cone_inside(row, x, y, z):
    """Whether the point is inside a spot's cone (its outer edge, before the blend)."""
    vx, vy, vz = x - row[direct.R_POSITION], y - row[direct.R_POSITION + 1], z - row[direct.R_POSITION + 2]
    lz = row[direct.R_FRAME + 6] * vx + row[direct.R_FRAME + 7] * vy + row[direct.R_FRAME + 8] * vz
    length = math.sqrt(vx * vx + vy * vy + vz * vz)
    return length > 0.0 and -lz > row[direct.R_COS_HALF] * length


@compiled(inline="always")
def _in_cone(row, ox, oy, oz, dx, dy, dz):
    """(lo, hi): the part of the ray o + t d (t >= 0) inside a spot's cone, where its light can arrive;
    lo > hi where none is. A cone of less than 180 degrees is convex: the part is one interval, found
    among the points where the ray meets the cone's surface or the plane of its apex."""
    cos_half = row[direct.R_COS_HALF]
    if not cos_half > 0.01:
        return 0.0, math.inf
    ax, ay, az = -row[direct.R_FRAME + 6], -row[direct.R_FRAME + 7], -row[direct.R_FRAME + 8]
    wx, wy, wz = ox - row[direct.R_POSITION], oy - row[direct.R_POSITION + 1], oz - row[direct.R_POSITION + 2]
    k = cos_half * cos_half
    wa = wx * ax + wy * ay + wz * az
    da = dx * ax + dy * ay + dz * az
    wd = wx * dx + wy * dy + wz * dz
    ww = wx * wx + wy * wy + wz * wz
    qa = da * da - k
    qb = 2.0 * (wa * da - k * wd)
    qc = wa * wa - k * ww
    # the breakpoints: 0, the roots, the apex plane's crossing (inf where there is none)
    r1 = r2 = r3 = math.inf
    if qa != 0.0:
        disc = qb * qb - 4.0 * qa * qc
        if disc >= 0.0:
            root = math.sqrt(disc)
            r1, r2 = (-qb - root) / (2.0 * qa), (-qb + root) / (2.0 * qa)
    elif qb != 0.0:
        r1 = -qc / qb
    if da != 0.0:
        r3 = -wa / da
    r1 = r1 if r1 > 0.0 else math.inf
    r2 = r2 if r2 > 0.0 else math.inf
    r3 = r3 if r3 > 0.0 else math.inf
    r1, r2 = min(r1, r2), max(r1, r2)
    r2, r3 = min(r2, r3), max(r2, r3)
    r1, r2 = min(r1, r2), max(r1, r2)
    last = r3 if r3 < math.inf else (r2 if r2 < math.inf else (r1 if r1 < math.inf else 0.0))
    far = last + 1.0 + math.sqrt(ww)
    lo, hi = math.inf, -math.inf
    a = 0.0
    for b in (r1, r2, r3, math.inf):
        if b < a:
            continue
        mid = 0.5 * (a + b) if b < math.inf else max(a, last) + far
        if _cone_inside(row, ox + mid * dx, oy + mid * dy, oz + mid * dz):
            lo, hi = min(lo, a), max(hi, b)
        a = b
        if b == math.inf:
            break
    return lo, hi


def _scatter_examples():
    table = direct._samples_examples()[0][0]
    column = lambda: np.zeros((3, 1), np.float32)
    up = np.array([[0.0], [0.0], [1.0]], np.float32)
    n = 6
    out = ScatterSamples(np.empty((n, 3), np.float32), np.empty((n, 3), np.float32), np.empty(n, np.float32),
                         np.empty(n, np.int64), np.empty((3, n), np.float32), np.empty(n, np.int64))
    return [(table, example_geometry_tables(), transport.example_tables(), transport.example_crossings(),
             np.zeros(1, np.int64), column(), up, np.ones(1), np.full((5, 6, 1), 0.5, np.float32), out)]


@compiled(examples=_scatter_examples)
def scatter_samples(lights, g, media, crossings, masks, o, d, tmax, u, out):
    """Per ray o, d (3, n) (in the media masks (n,) at its start, to tmax (n,)) and per light: a distance
    along it and a light sample from there (u (5, lights, n): the light's three numbers, the distance's,
    and one for a direction about which the world is sampled), written in order to out (ScatterSamples)
    where light arrives. Returns how many were written."""
    count = 0
    for light in range(lights.kinds.shape[0]):
        kind, row = lights.kinds[light], lights.rows[light]
        for i in range(o.shape[1]):
            ox, oy, oz = np.float64(o[0, i]), np.float64(o[1, i]), np.float64(o[2, i])
            dx, dy, dz = np.float64(d[0, i]), np.float64(d[1, i]), np.float64(d[2, i])
            numbers = (u[0, light, i], u[1, light, i], u[2, light, i])
            anchored = kind != SUN and kind != WORLD
            qx = qy = qz = spread = 0.0
            if anchored:
                # the light's point these numbers pick (seen from the ray's start; a round light's centre)
                if kind == POINT or kind == SPOT:
                    qx, qy, qz = row[direct.R_POSITION], row[direct.R_POSITION + 1], row[direct.R_POSITION + 2]
                    spread = row[direct.R_RADIUS]
                else:
                    w, dist, _ = sample_light(kind, row, lights, g, (ox, oy, oz), (0.0, 0.0, 1.0), numbers)
                    qx, qy, qz = ox + w[0] * dist, oy + w[1] * dist, oz + w[2] * dist
            lo, hi = 0.0, math.inf
            if kind == SPOT:
                lo, hi = _in_cone(row, ox, oy, oz, dx, dy, dz)
            t, inv_pdf = scatter_distance(media, crossings, i, masks[i], tmax[i], ox, oy, oz, dx, dy, dz,
                                          anchored, qx, qy, qz, spread, u[3, light, i], lo, hi)
            if not inv_pdf > 0.0:
                continue
            tr, mask = transmittance_to(media, crossings, i, masks[i], t)
            px, py, pz = ox + dx * t, oy + dy * t, oz + dz * t
            ss, _, _ = coefficients_at(media, mask, px, py, pz)
            # the world is sampled about a direction drawn uniformly (its cosine lobe then covers half the
            # sphere on average: twice its estimate, for a world of one colour)
            zc = 1.0 - 2.0 * u[4, light, i]
            rc = math.sqrt(max(0.0, 1.0 - zc * zc))
            phi = 2.0 * math.pi * u[2, light, i]     # (u1 is the world's own azimuth about it)
            nx, ny, nz = rc * math.cos(phi), rc * math.sin(phi), zc
            w, dist, li = sample_light(kind, row, lights, g, (px, py, pz), (nx, ny, nz), numbers)
            scale = 2.0 if kind == WORLD and row[W_MAP] == 0.0 else 1.0
            f = phase_at(media, mask, w[0] * dx + w[1] * dy + w[2] * dz, px, py, pz) * inv_pdf * scale
            v0, v1, v2 = tr[0] * ss[0] * li[0] * f, tr[1] * ss[1] * li[1] * f, tr[2] * ss[2] * li[2] * f
            if not max(v0, max(v1, v2)) > 0.0:
                continue
            out.origins[count, 0], out.origins[count, 1], out.origins[count, 2] = px, py, pz
            out.directions[count, 0], out.directions[count, 1], out.directions[count, 2] = w[0], w[1], w[2]
            out.tmax[count] = min(dist, FAR)
            out.masks[count] = mask
            out.value[0, count], out.value[1, count], out.value[2, count] = v0, v1, v2
            out.ray[count] = i
            count += 1
    return count


def _seen_examples():
    table = direct._samples_examples()[0][0]
    column, up, one = np.zeros((3, 1), np.float32), np.array([[0.0], [0.0], [1.0]], np.float32), np.zeros(1, np.int64)
    return [(table.kinds, table.rows, np.ones(6, bool), transport.example_tables(), transport.example_crossings(),
             np.zeros(1, np.int64), column, up, np.ones(1, np.float32), np.ones(1, bool), column.copy(), one,
             column.copy())]


@compiled(examples=_seen_examples)
def add_seen_through(kinds, rows, use, media, crossings, masks, origins, directions, tmax, sees, beta, sample,
                     target):
    """direct.add_seen through media: the light of each light marked `use` that a ray sees, dimmed by the
    media between the ray's start (in the media masks (n,)) and the light, times beta, added to
    target[:, sample]."""
    for light in range(kinds.shape[0]):
        if not use[light]:
            continue
        kind, row = kinds[light], rows[light]
        for i in range(origins.shape[1]):
            if not sees[i]:
                continue
            r0, r1, r2, t = light_hit(kind, row, origins[0, i], origins[1, i], origins[2, i], directions[0, i],
                                      directions[1, i], directions[2, i], tmax[i])
            if r0 == 0.0 and r1 == 0.0 and r2 == 0.0:
                continue
            tr, _ = transmittance_to(media, crossings, i, masks[i], t)
            j = sample[i]
            target[0, j] += r0 * beta[0, i] * tr[0]
            target[1, j] += r1 * beta[1, i] * tr[1]
            target[2, j] += r2 * beta[2, i] * tr[2]


class CameraMedia:
    """The media as a camera pass sees them: the scene's (crossings.MediaScene), the mask the camera is
    in, and the volume map as the beam estimate reads it (None: no photon scattered)."""

    def __init__(self, media, camera_position, maps, settings):
        self.scene = media
        self.camera_mask = int(media.masks_at(np.asarray(camera_position, np.float64).reshape(3, 1))[0])
        self.beams = None
        if maps.volume_map is not None and len(maps.volume_map):
            self.beams = beam_map(maps.volume_map, min(VOLUME_GATHER, settings.global_gather), maps.max_radius)

    def segments(self, o, d, tmax, masks):
        """The crossings of segments o, d (3, n) to tmax (n,) from the media masks (n,): (crossings,
        transmittance (3, n) float32, the masks at their ends (n,))."""
        o, d = np.ascontiguousarray(o, np.float32), np.ascontiguousarray(d, np.float32)
        tmax = np.ascontiguousarray(tmax, np.float64)
        crossings = self.scene.crossings(o, d, tmax)
        tr, after = np.empty((3, len(tmax)), np.float32), np.empty(len(tmax), np.int64)
        with timing.timed("shading"):
            transport.transmit(self.scene.tables, crossings, masks, tmax, tr, after)
        return crossings, tr, after

    def transmittance(self, origins, directions, tmax, masks):
        """(3, j) transmittance of rays given as rows (j, 3), to tmax (j,), from the media masks (j,)."""
        return self.segments(origins.T, directions.T, tmax, np.ascontiguousarray(masks, np.int64))[1]

    def emitted(self, crossings, o, d, tmax, masks, beta):
        """(3, n) radiance the media emit towards the segments' starts, times beta (3, n)."""
        out = np.zeros((3, len(tmax)), np.float32)
        with timing.timed("shading"):
            transport.add_emitted(self.scene.tables, crossings, masks, np.ascontiguousarray(tmax, np.float64),
                                  np.ascontiguousarray(beta, np.float32), out)
        return out

    def single_scattering(self, ctx, crossings, o, d, tmax, masks, rng, u=None):
        """(3, n) radiance scattered once towards the segments' starts from the lights (before any
        throughput); u (5, lights, n): the numbers (scatter_samples), else drawn from rng."""
        n, table = len(tmax), ctx.light_table
        out = np.zeros((3, n), np.float32)
        lights = len(table)
        if lights == 0 or n == 0:
            return out
        if u is None:
            u = uniform(rng, 5 * lights, n).reshape(5, lights, n)
        u = np.ascontiguousarray(u, np.float32)
        j = lights * n
        samples = ScatterSamples(np.empty((j, 3), np.float32), np.empty((j, 3), np.float32), np.empty(j, np.float32),
                                 np.empty(j, np.int64), np.empty((3, j), np.float32), np.empty(j, np.int64))
        with timing.timed("shading"):
            count = scatter_samples(table.tables, ctx.geometry.tables, self.scene.tables, crossings, masks,
                                    np.ascontiguousarray(o, np.float32), np.ascontiguousarray(d, np.float32),
                                    np.ascontiguousarray(tmax, np.float64), u, samples)
        if count == 0:
            return out
        s = ScatterSamples(samples.origins[:count], samples.directions[:count], samples.tmax[:count],
                           samples.masks[:count], samples.value[:, :count], samples.ray[:count])
        free = np.flatnonzero(~ctx.geometry.occluded_rows(np.ascontiguousarray(s.origins),
                                                          np.ascontiguousarray(s.directions), s.tmax.copy()))
        if len(free) == 0:
            return out
        tr = self.transmittance(s.origins[free], s.directions[free], s.tmax[free].astype(np.float64), s.masks[free])
        add_repeated(out, s.ray[free], s.value[:, free] * tr)
        return out

    def scattered_photons(self, crossings, o, d, tmax, masks, only_indirect):
        """(3, n) radiance the volume map's photons scatter towards the segments' starts (the beam estimate;
        only_indirect: of the photons that met something before, as next-event estimation gives the rest)."""
        out = np.zeros((3, len(tmax)), np.float32)
        if self.beams is None:
            return out
        with timing.timed("shading"):
            beam_estimate(self.beams, only_indirect, self.scene.tables, crossings, masks,
                          np.ascontiguousarray(o, np.float32), np.ascontiguousarray(d, np.float32),
                          np.ascontiguousarray(tmax, np.float64), out)
        return out
