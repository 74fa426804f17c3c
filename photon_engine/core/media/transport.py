"""Light in media, compiled: the coefficients of the media a ray is in, the Henyey-Greenstein phase
function, and along a ray's segment through the media it crosses (crossings.Crossings) its transmittance,
a photon's free flight, and distances sampled for single scattering. A medium whose density varies
(grids.py) scales its coefficients by its density point by point; along a segment its optical depth is
integrated exactly over its lattice's cells, and a scene whose media are all homogeneous takes the
closed forms alone.

A segment is walked as intervals between its crossings; in each, the media the ray is in are the bits of
a mask (bit m: medium m), set where it enters a boundary and cleared where it leaves one, and their
coefficients add. Flights are sampled by one channel picked at random and weighted by the three channels'
mean density (single-sample spectral MIS, as pbrt-v4 does it over wavelengths), so that a coloured medium
gives weights of at most 3 instead of exponentials.
"""

import math
from collections import namedtuple

import numpy as np

from ..kernels.jit import compiled
from ..surfaces.shading import basis
from . import grids
from .grids import density_at

# The media as kernels read them: scattering, extinction and emission (M, 3) float64, anisotropy (M,);
# each medium's density lattice, grid (M,) int64 (-1: homogeneous), and gridded (1,) int64 the mask of
# the media that have one; the lattices (grids.lattice_tables): grid_matrix (G, 12), grid_dims (G, 3),
# grid_base (G,), voxels (V,) float32.
MediaTables = namedtuple("MediaTables", "scattering extinction emission anisotropy grid gridded grid_matrix grid_dims "
                                        "grid_base voxels")
# A batch's segments' crossings (crossings.Crossings): start (n + 1,) int64 into the rest, t (c,) float64
# along the ray, medium (c,) int64 and enter (c,) bool; and the segments' origin and direction (3, n)
# float64 (where a varying density is read along them).
CrossingTables = namedtuple("CrossingTables", "start t medium enter origin direction")

INV_4PI = 1.0 / (4.0 * math.pi)

# Statuses of a photon's flight (flights)
REACHES, SCATTERS, ABSORBED = 0, 1, 2


def tables_of(media, densities=None):
    """scene.media.Media as the kernels read it (MediaTables); densities: per medium a
    scene.media.DensityGrid or None (the media's own grids where not given: a density program is sampled
    into a grid by the caller, crossings.MediaScene)."""
    count = len(media)
    densities = list(densities if densities is not None else media.density)
    densities += [None] * (count - len(densities))
    grid = np.full(count, -1, np.int64)
    lattices = []
    gridded = 0
    for m, density in enumerate(densities[:count]):
        if density is not None and not isinstance(density, (int, np.integer)):
            grid[m] = len(lattices)
            lattices.append(density)
            gridded |= 1 << m
    matrix, dims, base, voxels = grids.lattice_tables(lattices)
    return MediaTables(np.ascontiguousarray(media.scattering, np.float64),
                       np.ascontiguousarray(media.extinction, np.float64),
                       np.ascontiguousarray(media.emission, np.float64),
                       np.ascontiguousarray(media.anisotropy, np.float64), grid, np.array([gridded], np.int64),
                       matrix, dims, base, voxels)


def example_tables():
    one = np.full((1, 3), 0.5)
    return MediaTables(one, one * 2.0, one * 0.0, np.zeros(1), np.full(1, -1, np.int64), np.zeros(1, np.int64),
                       np.zeros((0, 12)), np.ones((0, 3), np.int64), np.zeros(0, np.int64), np.zeros(0, np.float32))


def crossing_tables(start, t, medium, enter, origin, direction):
    """CrossingTables with its arrays in the kernels' types."""
    return CrossingTables(np.ascontiguousarray(start, np.int64), np.ascontiguousarray(t, np.float64),
                          np.ascontiguousarray(medium, np.int64), np.ascontiguousarray(enter, bool),
                          np.ascontiguousarray(origin, np.float64), np.ascontiguousarray(direction, np.float64))


def example_crossings(n=1):
    return crossing_tables(np.zeros(n + 1), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros((3, n)), np.zeros((3, n)))


@compiled(inline="always")
def _summed(media, mask, at_point, x, y, z):
    s0 = s1 = s2 = t0 = t1 = t2 = e0 = e1 = e2 = 0.0
    m = 0
    while mask != 0 and m < media.anisotropy.shape[0]:
        if mask & 1:
            f = density_at(media, m, x, y, z) if at_point else 1.0
            s0 += media.scattering[m, 0] * f
            s1 += media.scattering[m, 1] * f
            s2 += media.scattering[m, 2] * f
            t0 += media.extinction[m, 0] * f
            t1 += media.extinction[m, 1] * f
            t2 += media.extinction[m, 2] * f
            e0 += media.emission[m, 0]
            e1 += media.emission[m, 1]
            e2 += media.emission[m, 2]
        mask >>= 1
        m += 1
    return (s0, s1, s2), (t0, t1, t2), (e0, e1, e2)


@compiled(inline="always")
def coefficients(media, mask):
    """(sigma_s, sigma_t, emission), 3-tuples each, of the media of `mask` together (a varying medium's at
    its density 1)."""
    return _summed(media, mask, False, 0.0, 0.0, 0.0)


@compiled(inline="always")
def coefficients_at(media, mask, x, y, z):
    """coefficients() at the rebased world point (x, y, z): a varying medium's scaled by its density there
    (its emission is not)."""
    return _summed(media, mask, True, x, y, z)


@compiled(inline="always")
def _point(crossings, i, t):
    o, d = crossings.origin, crossings.direction
    return o[0, i] + t * d[0, i], o[1, i] + t * d[1, i], o[2, i] + t * d[2, i]


@compiled(inline="always")
def _stretch_depth(media, crossings, i, mask, a, b):
    """The optical depth per channel over [a, b] of segment i, in the media of `mask` all along it, where
    some of them vary (their densities integrated over their lattices)."""
    varying = mask & media.gridded[0]
    _, st, _ = coefficients(media, mask & ~varying)
    length = b - a
    o0 = st[0] * length if st[0] > 0.0 else 0.0
    o1 = st[1] * length if st[1] > 0.0 else 0.0
    o2 = st[2] * length if st[2] > 0.0 else 0.0
    ox, oy, oz = crossings.origin[0, i], crossings.origin[1, i], crossings.origin[2, i]
    dx, dy, dz = crossings.direction[0, i], crossings.direction[1, i], crossings.direction[2, i]
    m = 0
    while varying != 0:
        if varying & 1:
            f = grids.integral(media, media.grid[m], ox, oy, oz, dx, dy, dz, a, b)
            o0 += media.extinction[m, 0] * f
            o1 += media.extinction[m, 1] * f
            o2 += media.extinction[m, 2] * f
        varying >>= 1
        m += 1
    return o0, o1, o2


@compiled(inline="always")
def _channel(st, channel):
    """One channel of a 3-tuple, or (channel 3) their mean."""
    if channel == 3:
        return (st[0] + st[1] + st[2]) * (1.0 / 3.0)
    return st[channel]


@compiled(inline="always")
def _stretch_reach(media, crossings, i, mask, a, b, channel, want):
    """The t in [a, b] of segment i (in the media of `mask` all along it, some of them varying) at which
    the optical depth of `channel` (3: the channels' mean) from a reaches `want`; inf where it does not."""
    varying = mask & media.gridded[0]
    _, st, _ = coefficients(media, mask & ~varying)
    h = _channel(st, channel)
    ox, oy, oz = crossings.origin[0, i], crossings.origin[1, i], crossings.origin[2, i]
    dx, dy, dz = crossings.direction[0, i], crossings.direction[1, i], crossings.direction[2, i]
    if varying & (varying - 1) == 0:          # one varying medium: walked cell by cell
        m = 0
        while (varying >> m) & 1 == 0:
            m += 1
        s = _channel((media.extinction[m, 0], media.extinction[m, 1], media.extinction[m, 2]), channel)
        return grids.reach(media, media.grid[m], ox, oy, oz, dx, dy, dz, a, b, h, s, want)
    # several: bisection on their sum, within where the depth can still grow
    hi = b
    if h > 0.0:
        hi = min(hi, a + want / h)
    if not math.isfinite(hi):
        hi = a
        m = 0
        bits = varying
        while bits != 0:
            if bits & 1:
                g0, gd, n = grids.line(media, media.grid[m], ox, oy, oz, dx, dy, dz)
                _, end = grids.box_span(g0, gd, n, a, b)
                hi = max(hi, end)
            bits >>= 1
            m += 1
    if _channel(_stretch_depth(media, crossings, i, mask, a, hi), channel) < want:
        return math.inf
    lo = a
    for _ in range(grids.BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        if _channel(_stretch_depth(media, crossings, i, mask, a, mid), channel) < want:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@compiled(inline="always")
def crossed(mask, medium, enter):
    """The mask after a boundary of `medium` is crossed, entering it or not."""
    bit = np.int64(1) << medium
    return (mask | bit) if enter else (mask & ~bit)


@compiled(inline="always")
def hg(g, cos):
    """The Henyey-Greenstein phase function at cos = the cosine between the directions light travels in
    before and after scattering (g > 0 scatters forward)."""
    denom = 1.0 + g * g - 2.0 * g * cos
    return INV_4PI * (1.0 - g * g) / (denom * math.sqrt(denom)) if denom > 0.0 else 0.0


@compiled(inline="always")
def phase(media, mask, cos):
    """The phase function of the media of `mask` together: each medium's weighted by its share of the
    scattering (the channels' mean); 0 where they scatter nothing (a photon's disc reaching out of its
    medium lends the ray no light there)."""
    total = 0.0
    value = 0.0
    m = 0
    while mask != 0 and m < media.anisotropy.shape[0]:
        if mask & 1:
            w = media.scattering[m, 0] + media.scattering[m, 1] + media.scattering[m, 2]
            total += w
            value += w * hg(media.anisotropy[m], cos)
        mask >>= 1
        m += 1
    return value / total if total > 0.0 else 0.0


@compiled(inline="always")
def phase_at(media, mask, cos, x, y, z):
    """phase() at the rebased world point (x, y, z), each medium's share of the scattering read there."""
    if mask & media.gridded[0] == 0:
        return phase(media, mask, cos)
    total = 0.0
    value = 0.0
    m = 0
    while mask != 0 and m < media.anisotropy.shape[0]:
        if mask & 1:
            w = (media.scattering[m, 0] + media.scattering[m, 1] + media.scattering[m, 2]) * density_at(media, m, x, y,
                                                                                                       z)
            total += w
            value += w * hg(media.anisotropy[m], cos)
        mask >>= 1
        m += 1
    return value / total if total > 0.0 else 0.0


@compiled(inline="always")
def sample_phase(media, mask, dx, dy, dz, u0, u1, u2):
    """A direction light travels in after scattering, travelling along unit d before, drawn from the phase
    function of the media of `mask` (u0 picks the medium by its share of the scattering; u1, u2 the
    direction). Its weight, phase / pdf, is 1."""
    total = 0.0
    m = 0
    bits = mask
    while bits != 0 and m < media.anisotropy.shape[0]:
        if bits & 1:
            total += media.scattering[m, 0] + media.scattering[m, 1] + media.scattering[m, 2]
        bits >>= 1
        m += 1
    g = 0.0
    pick = u0 * total
    m = 0
    bits = mask
    while bits != 0 and m < media.anisotropy.shape[0]:
        if bits & 1:
            w = media.scattering[m, 0] + media.scattering[m, 1] + media.scattering[m, 2]
            g = media.anisotropy[m]
            if pick < w:
                break
            pick -= w
        bits >>= 1
        m += 1
    if abs(g) < 1e-4:
        cos = 1.0 - 2.0 * u1
    else:
        s = (1.0 - g * g) / (1.0 - g + 2.0 * g * u1)
        cos = (1.0 + g * g - s * s) / (2.0 * g)
    cos = min(max(cos, -1.0), 1.0)
    sin = math.sqrt(max(0.0, 1.0 - cos * cos))
    phi = 2.0 * math.pi * u2
    t, b = basis(dx, dy, dz)
    x, y = sin * math.cos(phi), sin * math.sin(phi)
    wx = x * t[0] + y * b[0] + cos * dx
    wy = x * t[1] + y * b[1] + cos * dy
    wz = x * t[2] + y * b[2] + cos * dz
    length = math.sqrt(wx * wx + wy * wy + wz * wz)
    return wx / length, wy / length, wz / length


@compiled(inline="always")
def depth_from(media, crossings, i, j, mask, a, t):
    """(the optical depth per channel (3-tuple), the mask at t, the index of the first crossing after t)
    along segment i from a (where the media of `mask` are, and j is the index of its next crossing) to t."""
    o0 = o1 = o2 = 0.0
    last = crossings.start[i + 1]
    while True:
        b = crossings.t[j] if j < last else math.inf
        stop = min(b, t)
        if stop > a:
            if mask & media.gridded[0]:
                s0, s1, s2 = _stretch_depth(media, crossings, i, mask, a, stop)
                o0 += s0
                o1 += s1
                o2 += s2
            else:
                _, st, _ = coefficients(media, mask)
                o0 += st[0] * (stop - a)
                o1 += st[1] * (stop - a)
                o2 += st[2] * (stop - a)
        if b >= t or j >= last:
            break
        mask = crossed(mask, crossings.medium[j], crossings.enter[j])
        a = b
        j += 1
    return (o0, o1, o2), mask, j


@compiled(inline="always")
def optical_depth_to(media, crossings, i, mask, t):
    """(the optical depth per channel (3-tuple), the mask there) from the start of segment i, in the media
    of `mask` there, to t."""
    depth, mask, _ = depth_from(media, crossings, i, crossings.start[i], mask, 0.0, t)
    return depth, mask


@compiled(inline="always")
def transmittance_to(media, crossings, i, mask, t):
    """(T (3-tuple), the mask there) from the start of segment i, in the media of `mask` there, to t."""
    (o0, o1, o2), mask = optical_depth_to(media, crossings, i, mask, t)
    return (math.exp(-o0), math.exp(-o1), math.exp(-o2)), mask


def _transmit_examples():
    return [(example_tables(), example_crossings(), np.zeros(1, np.int64), np.ones(1), np.empty((3, 1), np.float32),
             np.empty(1, np.int64))]


@compiled(examples=_transmit_examples)
def transmit(media, crossings, masks, tmax, out, out_masks):
    """Each segment's transmittance from its start (in the media of masks (n,)) to tmax (n,), into out
    (3, n), and the mask at its end into out_masks (n,)."""
    for i in range(masks.shape[0]):
        tr, mask = transmittance_to(media, crossings, i, masks[i], tmax[i])
        out[0, i], out[1, i], out[2, i] = tr[0], tr[1], tr[2]
        out_masks[i] = mask


def _emitted_examples():
    return [(example_tables(), example_crossings(), np.zeros(1, np.int64), np.ones(1), np.ones((3, 1), np.float32),
             np.zeros((3, 1), np.float32))]


@compiled(examples=_emitted_examples)
def add_emitted(media, crossings, masks, tmax, beta, out):
    """Add to out (3, n) the radiance that the media along each segment emit towards its start (each
    interval's emission e: e (1 - exp(-sigma_t L)) / sigma_t, seen through what lies before it), times
    beta (3, n)."""
    for i in range(masks.shape[0]):
        mask = masks[i]
        a = 0.0
        seen0 = seen1 = seen2 = 1.0
        j = crossings.start[i]
        last = crossings.start[i + 1]
        while True:
            b = min(crossings.t[j] if j < last else math.inf, tmax[i])
            if b > a:
                _, st, e = coefficients(media, mask)
                length = b - a
                if mask & media.gridded[0]:
                    # a varying density: its emission seen through the stretch's mean extinction
                    depth = _stretch_depth(media, crossings, i, mask, a, b)
                    st = (depth[0] / length, depth[1] / length, depth[2] / length)
                for c in range(3):
                    sigma = st[c]
                    if sigma * length > 1e-7:
                        keep = math.exp(-sigma * length)
                        own = e[c] * (1.0 - keep) / sigma
                    else:
                        keep = 1.0 - sigma * length
                        own = e[c] * length if math.isfinite(length) else (0.0 if e[c] == 0.0 else math.inf)
                    seen = seen0 if c == 0 else (seen1 if c == 1 else seen2)
                    out[c, i] += beta[c, i] * seen * own
                    if c == 0:
                        seen0 = seen * keep
                    elif c == 1:
                        seen1 = seen * keep
                    else:
                        seen2 = seen * keep
            if j >= last or crossings.t[j] >= tmax[i]:
                break
            mask = crossed(mask, crossings.medium[j], crossings.enter[j])
            a = b
            j += 1


@compiled(inline="always")
def _scattering_span(media, crossings, i, mask, tmax):
    """(a, b): segment i from the start of its first interval that scatters to the end of its last; (inf,
    -inf) where none does."""
    a = 0.0
    first = math.inf
    end = -math.inf
    j = crossings.start[i]
    last = crossings.start[i + 1]
    while True:
        b = min(crossings.t[j] if j < last else math.inf, tmax)
        if b > a:
            ss, _, _ = coefficients(media, mask)
            if ss[0] + ss[1] + ss[2] > 0.0:
                first = min(first, a)
                end = b
        if j >= last or crossings.t[j] >= tmax:
            break
        mask = crossed(mask, crossings.medium[j], crossings.enter[j])
        a = b
        j += 1
    return first, end


@compiled(inline="always")
def mean_depth_to(media, crossings, i, mask, t):
    """The optical depth of the channels' mean extinction from the start of segment i to t."""
    (o0, o1, o2), _ = optical_depth_to(media, crossings, i, mask, t)
    return (o0 + o1 + o2) * (1.0 / 3.0)


@compiled(inline="always")
def _at_mean_depth(media, crossings, i, mask, depth, tmax):
    """The t at which the channels' mean optical depth from the start of segment i reaches `depth`
    (inf beyond tmax), with the mean extinction and the mask there."""
    a = 0.0
    j = crossings.start[i]
    last = crossings.start[i + 1]
    while True:
        b = min(crossings.t[j] if j < last else math.inf, tmax)
        if b > a:
            if mask & media.gridded[0]:
                total = _channel(_stretch_depth(media, crossings, i, mask, a, b), 3)
                if depth <= total:
                    t = _stretch_reach(media, crossings, i, mask, a, b, 3, depth)
                    if t < math.inf:
                        x, y, z = _point(crossings, i, t)
                        _, st, _ = coefficients_at(media, mask, x, y, z)
                        return t, _channel(st, 3), mask
                depth -= total
            else:
                _, st, _ = coefficients(media, mask)
                sigma = (st[0] + st[1] + st[2]) * (1.0 / 3.0)
                if sigma > 0.0 and depth <= sigma * (b - a):
                    return a + depth / sigma, sigma, mask
                depth -= sigma * (b - a)
        if j >= last or crossings.t[j] >= tmax:
            return math.inf, 0.0, mask
        mask = crossed(mask, crossings.medium[j], crossings.enter[j])
        a = b
        j += 1


@compiled(inline="always")
def scatter_distance(media, crossings, i, mask, tmax, ox, oy, oz, dx, dy, dz, anchored, qx, qy, qz, spread, u, lo,
                     hi):
    """A distance along segment i (from o along unit d, in the media of `mask` at its start, to tmax),
    within [lo, hi] (where the light can arrive), at which to sample light scattered towards the start:
    equiangular about the point q where `anchored` (a lamp; Kulla and Fajardo 2012), as if the ray passed q
    at least `spread` away (a round lamp's radius: its light does not grow as 1 / d^2 nearer than that, and
    a ray through it would draw weights of radius^2 / d near its edge), else in proportion to the channels'
    mean extinction times its transmittance. Returns (t, 1 / pdf), or (-1, 0) where the segment scatters
    nowhere."""
    a, b = _scattering_span(media, crossings, i, mask, tmax)
    a, b = max(a, lo), min(b, hi)
    if not a < b:
        return -1.0, 0.0
    if anchored:
        vx, vy, vz = qx - ox, qy - oy, qz - oz
        along = vx * dx + vy * dy + vz * dz
        px, py, pz = vx - along * dx, vy - along * dy, vz - along * dz
        h = math.sqrt(px * px + py * py + pz * pz)
        h = max(h, spread, 1e-7 * (1.0 + abs(along)))
        theta_a = math.atan((a - along) / h)
        theta_b = math.atan((b - along) / h) if math.isfinite(b) else 0.5 * math.pi
        if not theta_b > theta_a:
            return -1.0, 0.0
        t = along + h * math.tan(theta_a + u * (theta_b - theta_a))
        t = min(max(t, a), b)
        x = t - along
        return t, (theta_b - theta_a) * (h * h + x * x) / h
    start = mean_depth_to(media, crossings, i, mask, a)
    total = mean_depth_to(media, crossings, i, mask, b) - start
    if not total > 0.0:
        return -1.0, 0.0
    kept = -math.expm1(-total)                 # 1 - exp(-total): the share of the span's flights
    depth = -math.log1p(-u * kept)
    t, sigma, _ = _at_mean_depth(media, crossings, i, mask, start + depth, b)
    if not (t < math.inf and sigma > 0.0):
        return -1.0, 0.0
    return t, kept / (sigma * math.exp(-depth))


def _flights_examples():
    n = 1
    return [(example_tables(), example_crossings(n), np.zeros(n, np.int64), np.ones(n, np.float32),
             np.zeros((n, 3), np.float32), np.zeros((n, 3), np.float32), np.ones((n, 3), np.float32),
             np.full((6, n), 0.5, np.float32), np.empty(n, np.int8), np.empty(n, np.float64),
             np.empty(n, np.int64), np.empty((n, 3), np.float32))]


@compiled(examples=_flights_examples)
def flights(media, crossings, masks, tmax, o, d, power, u, status, t_event, masks_out, d_out):
    """Free flights of photons (rows o, d, power (n, 3), in the media of masks (n,)) along their segments
    to tmax (n,), by the numbers u (6, n): each either REACHES the segment's end (its power times
    transmittance over the flight's probability), SCATTERS at t_event (its power times the scattering
    albedo there over the probability of scattering, roulette deciding between scattering and absorption)
    into d_out, or is ABSORBED. power is updated in place; masks_out the mask at the end or the event."""
    for i in range(masks.shape[0]):
        mask = masks[i]
        channel = min(int(u[0, i] * 3.0), 2)
        target = -math.log1p(-min(float(u[1, i]), 1.0 - 1e-12))
        # walk to the optical depth `target` in the picked channel
        a = 0.0
        o0 = o1 = o2 = 0.0
        j = crossings.start[i]
        last = crossings.start[i + 1]
        hit = False
        t = tmax[i]
        while True:
            b = min(crossings.t[j] if j < last else math.inf, tmax[i])
            if b > a and mask & media.gridded[0]:
                own = o0 if channel == 0 else (o1 if channel == 1 else o2)
                t = _stretch_reach(media, crossings, i, mask, a, b, channel, target - own)
                if t < math.inf:
                    depth = _stretch_depth(media, crossings, i, mask, a, t)
                    o0 += depth[0]
                    o1 += depth[1]
                    o2 += depth[2]
                    hit = True
                    break
                t = tmax[i]
                depth = _stretch_depth(media, crossings, i, mask, a, b)
                o0 += depth[0]
                o1 += depth[1]
                o2 += depth[2]
            elif b > a:
                _, st, _ = coefficients(media, mask)
                own = o0 if channel == 0 else (o1 if channel == 1 else o2)
                sigma = st[channel]
                if sigma > 0.0 and own + sigma * (b - a) >= target:
                    t = a + (target - own) / sigma
                    o0 += st[0] * (t - a)
                    o1 += st[1] * (t - a)
                    o2 += st[2] * (t - a)
                    hit = True
                    break
                o0 += st[0] * (b - a)
                o1 += st[1] * (b - a)
                o2 += st[2] * (b - a)
            if j >= last or crossings.t[j] >= tmax[i]:
                break
            mask = crossed(mask, crossings.medium[j], crossings.enter[j])
            a = b
            j += 1
        tr0, tr1, tr2 = math.exp(-o0), math.exp(-o1), math.exp(-o2)
        masks_out[i] = mask
        t_event[i] = t
        if not hit:
            pdf = (tr0 + tr1 + tr2) * (1.0 / 3.0)
            status[i] = REACHES
            if pdf > 0.0:
                power[i, 0] *= tr0 / pdf
                power[i, 1] *= tr1 / pdf
                power[i, 2] *= tr2 / pdf
            continue
        x, y, z = _point(crossings, i, t)
        ss, st, _ = coefficients_at(media, mask, x, y, z)
        pdf = (st[0] * tr0 + st[1] * tr1 + st[2] * tr2) * (1.0 / 3.0)
        if not pdf > 0.0:               # (a flight ended where a varying density is 0: rounding)
            status[i] = ABSORBED
            continue
        f0 = ss[0] * tr0 / pdf
        f1 = ss[1] * tr1 / pdf
        f2 = ss[2] * tr2 / pdf
        p0, p1, p2 = power[i, 0] * f0, power[i, 1] * f1, power[i, 2] * f2
        before = max(power[i, 0], max(power[i, 1], power[i, 2]))
        keep = min(1.0, max(p0, max(p1, p2)) / before) if before > 0.0 else 0.0
        if not u[2, i] < keep:
            status[i] = ABSORBED
            continue
        status[i] = SCATTERS
        power[i, 0], power[i, 1], power[i, 2] = p0 / keep, p1 / keep, p2 / keep
        w = sample_phase(media, mask, d[i, 0], d[i, 1], d[i, 2], u[3, i], u[4, i], u[5, i])
        d_out[i, 0], d_out[i, 1], d_out[i, 2] = w[0], w[1], w[2]
