"""Photon maps: compact storage on their kd-tree, radiance estimates, and which cubes of space hold photons.

A stored photon costs 35 bytes: position and power as float32 triples (24),
the surface normal as three float16 (6), its travel direction as an
octahedral unit vector in two int16 (4), and one byte saying whether its path
had a diffuse bounce (an indirect photon) or not (direct or caustic light). The kd-tree is our compiled one
(kdtree.py); the map keeps its photons in the tree's order, so the tree adds
only its split planes. A query made outside the batch threads runs on numba's
threads, one per core; inside a batch, on the batch's own thread, since the
cores are busy. The estimate is compiled with the query (estimate_kernel):
the k nearest photons never leave the kernel. With walls tested (an
occluder), the kernel also names the photons it counted, and those that a ray
from the point finds behind a wall are taken out of its sum.

The estimate of irradiance at x with normal n gathers the k nearest photons
within the maximum radius, keeps those that lie on a surface facing the same
way (normals within NORMAL_COS; a photon's normal is stored on the side it
arrived from, so this also keeps only photons arriving from the front) and
close to the tangent plane at x (PLANE_SHARE: a disk, not a sphere; bent
with the surface where it curves, see plane_tolerance), and
divides their kernel-weighted power by the kernel's exact integral over the
disk:

    E = sum_p w(d_p / r) Phi_p / (pi r^2 c_w),   c_w = integral of w over the unit disk / pi.

The radius r is the distance to the (k+1)-th nearest photon when the map has
that many within the maximum radius, else the maximum radius: for photons of
uniform density the k photons strictly inside the disk then make an unbiased
estimate (with r at the k-th photon, it is biased by k / (k - 1)).
"""

import functools
import math
from collections import namedtuple

import numpy as np
from numba import prange

from ..kernels import timing
from ..kernels.jit import compiled
from ..rays.geometry import FAR, LIFT_SHARE, OFFSET_SCALE
from .kdtree import KdTree, knn, new_scratch
from ..kernels.threads import compiled_call
from ..rays.sampling import take_columns

# Photons count towards an estimate only on surfaces whose normal is within
# about 25 degrees of the query's: photons of a wall meeting the floor at a
# corner lie inside the gather sphere but not on the floor.
NORMAL_COS = 0.9

# ... and only photons within this share of the estimate's radius of the
# query's tangent plane: the gather sphere squashed to a disk (Jensen), so that
# a parallel surface close by (the floor under a box, a book on a table) lends
# none of its photons. A sphere of radius R strays r^2 / 2R from the tangent
# plane within the disk: below this share wherever r < R / 2.
PLANE_SHARE = 0.25


# A photon map as the estimate reads it, beside its kd-tree (kdtree.KdTables, whose points are the photons'
# positions): normal_bits (3, n) uint16 (the float16 normals' bits), power (3, n) float32 and indirect
# (n,) uint8. (Records are not nested: numba's parallel loops take no record within a record.)
MapTables = namedtuple("MapTables", "normal_bits power indirect")
# An estimate's queries: points and unit normals (3, q) float32, the photons k per estimate, max_radius,
# skips (q,) int64 (each query's own photon) or empty, kernel_id (an index into KERNELS), norm (its
# kernel_norm) and only_indirect (count only photons whose path had a diffuse bounce).
EstimateQuery = namedtuple("EstimateQuery", "points normals k max_radius skips kernel_id norm only_indirect")
# What an estimate writes: irradiance (3, q) float32 and radius (q,) float64; and, unless kept is empty,
# the photons it counted, kept (q, k) int64 (-1 past them), with their kernel weights kept_weight (q, k)
# float32 (for an estimate with walls, which leaves out those behind one).
Estimate = namedtuple("Estimate", "irradiance radius kept kept_weight")


def plane_tolerance(radius, dist, height, cos):
    """How far a point may stand off the tangent plane of a query with the given estimate radius and still lie
    on its surface, at distance dist and height off the plane, its normal at cos to the query's (arrays
    alike or broadcasting).

    PLANE_SHARE of the radius, and on a curved surface what its turn between
    them allows: an arc whose normals turn by theta over a run rho along the
    plane rises rho tan(theta / 2) off its tangent, below rho sin(theta);
    twice that, since a query's normal may be the mean of a bin's photons', not
    the surface's at its point. A parallel surface close by (the floor under a
    box) turns not at all and stays outside. (irradiance._down_hits and
    irradiance._on_plane_of compute it in their kernels.)
    """
    run = np.sqrt(np.maximum(dist * dist - height * height, 0.0))
    turn = np.sqrt(np.maximum(1.0 - cos * cos, 0.0))
    return PLANE_SHARE * radius + 2.0 * run * turn


# The Gaussian kernel's sharpness (Jensen's beta).
GAUSS_BETA = 1.953


# --- unit vectors in 32 bits ------------------------------------------------------

# Vectors encoded per step: the float64 temporaries stay a few MiB, whatever the map's size.
ENCODE_CHUNK = 1 << 16


def encode_octahedral(v):
    """Unit vectors (3, n) -> (2, n) int16 (octahedral map; about 1e-4 rad of error)."""
    n = np.shape(v)[1]
    if n <= ENCODE_CHUNK:
        return _encode_octahedral(v)
    out = np.empty((2, n), np.int16)
    for a in range(0, n, ENCODE_CHUNK):
        out[:, a:a + ENCODE_CHUNK] = _encode_octahedral(v[:, a:a + ENCODE_CHUNK])
    return out


def _encode_octahedral(v):
    v = np.asarray(v, np.float64)
    s = np.abs(v).sum(axis=0)
    s = np.where(s > 0.0, s, 1.0)
    x, y, z = v[0] / s, v[1] / s, v[2] / s
    fold_x = (1.0 - np.abs(y)) * np.where(x >= 0.0, 1.0, -1.0)
    fold_y = (1.0 - np.abs(x)) * np.where(y >= 0.0, 1.0, -1.0)
    x, y = np.where(z < 0.0, fold_x, x), np.where(z < 0.0, fold_y, y)
    return np.round(np.stack([x, y]) * 32767.0).astype(np.int16)


def decode_octahedral(e):
    """(2, n) int16 -> unit vectors (3, n) float32."""
    x = e[0].astype(np.float32) / 32767.0
    y = e[1].astype(np.float32) / 32767.0
    z = 1.0 - np.abs(x) - np.abs(y)
    t = np.maximum(-z, 0.0)
    x = x - np.where(x >= 0.0, t, -t)
    y = y - np.where(y >= 0.0, t, -t)
    v = np.stack([x, y, z])
    return v / np.sqrt((v * v).sum(axis=0))


# --- kernels -----------------------------------------------------------------------

KERNELS = ("box", "cone", "gaussian")


def kernel_weights(s, kernel):
    """Weights of photons at relative distance s = d / r in [0, 1] (same dtype as s)."""
    if kernel == "box":
        return np.ones_like(s)
    if kernel == "cone":
        return np.maximum(0.0, 1.0 - s)
    if kernel == "gaussian":
        edge = float(np.exp(-0.5 * GAUSS_BETA))
        return np.maximum(0.0, np.exp((-0.5 * GAUSS_BETA) * s * s) - edge)
    raise ValueError(f"unknown kernel {kernel!r}")


def kernel_norm(kernel):
    """c_w: the kernel's integral over the unit disk divided by pi (exact)."""
    if kernel == "box":
        return 1.0
    if kernel == "cone":
        return 1.0 / 3.0                       # 2 * integral of (1 - s) s ds
    if kernel == "gaussian":
        e = np.exp(-0.5 * GAUSS_BETA)
        return (2.0 / GAUSS_BETA) * (1.0 - e) - e
    raise ValueError(f"unknown kernel {kernel!r}")


# --- the map -------------------------------------------------------------------------

class PhotonMap:
    """Stored photons of one map, structure-of-arrays, in the order of their kd-tree (built as the map is made:
    the photons' order is the tree's from the start, and any index into the map stays valid)."""

    # Points per estimate with walls, and neighbours (points x k): bound its (points x k) arrays to tens of MB.
    QUERY_CHUNK = 1 << 14
    QUERY_NEIGHBOURS = 1 << 21

    def __init__(self, position, power, direction, normal, emitted, indirect=None):
        n = np.shape(position)[1]
        self._take(np.ascontiguousarray(position, np.float32),           # (3, n)
                   np.ascontiguousarray(power, np.float32),              # (3, n) W
                   encode_octahedral(direction),                         # (2, n) the way the photon travelled
                   np.ascontiguousarray(normal, np.float16),             # (3, n) the surface's, on the photon's side
                   # (n,) 1 where the photon's path had a diffuse bounce before this hit
                   np.zeros(n, np.uint8) if indirect is None else np.asarray(indirect, np.uint8),
                   emitted)

    @classmethod
    def from_stored(cls, position, power, direction, normal, indirect, emitted, probes=None):
        """A map over arrays already in its own types (direction octahedral int16), reordered for its tree;
        probes: the map's sample of its photons, as indices into these arrays (see _take)."""
        m = cls.__new__(cls)
        m._take(np.ascontiguousarray(position, np.float32), np.ascontiguousarray(power, np.float32),
                np.asarray(direction, np.int16), np.ascontiguousarray(normal, np.float16),
                np.asarray(indirect, np.uint8), emitted, probes)
        return m

    # Photons spread evenly over the order they were given in, kept as a sample of the map (see probes).
    PROBES = 2000

    def _take(self, position, power, direction, normal, indirect, emitted, probes=None):
        """Build the kd-tree over `position` and keep every field in the tree's order."""
        n = position.shape[1]
        with compiled_call("kdtree_build") as threads:
            tree = KdTree(position, parallel=threads > 1)
        order = tree.order
        self.position = tree.points                   # the tree's reordered copy is the map's positions
        # row by row (sampling.gather): an index over the second axis copies column by column (and a record
        # per photon, gathered whole, measured six times slower than the rows)
        self.power = take_columns(power, order)
        self.direction = take_columns(direction, order)
        self.normal = take_columns(normal, order)
        self.indirect = np.take(indirect, order)
        # A sample of the photons that the tree's order does not choose (the same photons traced again,
        # rounded differently, in a mirrored scene, give the same sample): evenly spread over the order
        # given, unless given (indices into that order). Their places in the tree's order are found from
        # a mask over the photons, not a whole inverse of the order (a scatter over every photon).
        if probes is None:
            probes = np.linspace(0, n - 1, min(n, self.PROBES)).astype(np.int64)
        probes = np.asarray(probes, np.int64)
        marked = np.zeros(n, bool)
        marked[probes] = True
        places = np.flatnonzero(np.take(marked, order))          # where the probes went, in the tree's order
        given = order[places]                                   # ... and where they came from
        by_given = np.argsort(given)
        tree.order = None                             # the identity now
        self.probes = places[by_given][np.searchsorted(given[by_given], probes)]   # (p,) indices into the map
        self.emitted = int(emitted)                   # photons emitted for this map
        self.tree = tree

    _STORED = ("position", "power", "direction", "normal", "indirect", "emitted", "probes")

    def to_arrays(self):
        """The map as named arrays (for a file). The tree is built again when they are read."""
        return {name: np.asarray(getattr(self, name)) for name in self._STORED}

    @classmethod
    def from_arrays(cls, arrays):
        """The map that to_arrays wrote (KeyError when an array is missing)."""
        a = {name: arrays[name] for name in cls._STORED}
        return cls.from_stored(a["position"], a["power"], a["direction"], a["normal"], a["indirect"],
                               int(a["emitted"]), probes=a["probes"])

    def __len__(self):
        return self.position.shape[1]

    @property
    def tables(self):
        """The map as the estimate's kernels read it, beside its tree's tables (MapTables)."""
        return MapTables(self.normal.view(np.uint16), self.power, self.indirect)

    @property
    def nbytes(self):
        """Bytes of the photons (35 a photon)."""
        return (self.position.nbytes + self.power.nbytes + self.direction.nbytes + self.normal.nbytes
                + self.indirect.nbytes)

    @property
    def tree_nbytes(self):
        """Bytes the kd-tree adds to the photons (its split planes; it shares the positions)."""
        return self.tree.split.nbytes + self.tree.axes.nbytes

    def nearest(self, points, k, max_radius):
        """The k nearest photons of each point (3, q) within max_radius: (dist (q, k), index (q, k)).

        Missing neighbours have distance inf and index len(self).
        """
        with compiled_call("kdtree_query") as threads:
            return self.tree.query(points, k, max_radius, parallel=threads > 1)

    def irradiance(self, points, normals, k, max_radius, kernel="cone", only_indirect=False, radius_out=None,
                   selves=None, occupied=None, occluder=None):
        """Irradiance estimates E (3, q) at points (3, q) on surfaces with unit normals (3, q).

        only_indirect: count only photons that had a diffuse bounce. radius_out,
        an array (q,), receives each estimate's radius. selves (q,): when the
        points are photons of this map, their indices: each is left out of its
        own estimate (it sits at distance 0 with the kernel's largest weight,
        which would bias the estimate by about (k + 2) / (k - 1) with the cone;
        without it, the other photons around a photon are as unbiased a sample
        as around any point). occupied: an Occupancy of this map; points outside
        it have no photon within max_radius and are not searched. occluder: a
        Geometry; photons with a wall between them and the point are left out.
        """
        q = points.shape[1]
        out = np.zeros((3, q), np.float32)
        if len(self) == 0 or q == 0:
            return out
        if occupied is not None:
            near = np.flatnonzero(occupied.contains(points))
            if len(near) < q:
                if len(near):
                    radius = None if radius_out is None else np.zeros(len(near), np.float32)
                    out[:, near] = self.irradiance(points[:, near], normals[:, near], k, max_radius, kernel,
                                                   only_indirect, radius, None if selves is None else selves[near],
                                                   occluder=occluder)
                    if radius_out is not None:
                        radius_out[near] = radius
                return out
        # the compiled estimate keeps no (points x k) arrays: in chunks only when walls are tested (their rays
        # are arrays over the pairs)
        chunk = q if occluder is None else min(self.QUERY_CHUNK, max(1, self.QUERY_NEIGHBOURS // (k + 2)))
        for a in range(0, q, chunk):
            b = min(q, a + chunk)
            e, r = self._irradiance(points[:, a:b], np.asarray(normals[:, a:b], np.float32), k, max_radius, kernel,
                                    only_indirect, None if selves is None else selves[a:b], occluder)
            out[:, a:b] = e
            if radius_out is not None:
                radius_out[a:b] = r
        return out

    def _irradiance(self, points, normals, k, max_radius, kernel, only_indirect, selves, occluder=None):
        with timing.timed("map_estimate"):
            return self._estimate(points, normals, k, max_radius, kernel, only_indirect, selves, occluder)

    def _estimate(self, points, normals, k, max_radius, kernel, only_indirect, selves, occluder=None):
        if occluder is None:
            return self._estimate_compiled(points, normals, k, max_radius, kernel, only_indirect, selves)
        # the compiled estimate names the photons it counts; those behind a wall from the point are let go
        q = points.shape[1]
        kept, weight = np.empty((q, k), np.int64), np.empty((q, k), np.float32)
        out, radius = self._estimate_compiled(points, normals, k, max_radius, kernel, only_indirect, selves,
                                              pairs=(kept, weight))
        # one ray a counted photon, from the query to it, as Geometry.visible makes them (in two kernels, not
        # numpy over the pairs: a lookup's few queries no bin serves pay the call alone)
        m = int(np.count_nonzero(kept >= 0))
        if m:
            o, d, t = np.empty((m, 3), np.float32), np.empty((m, 3), np.float32), np.empty(m, np.float32)
            _wall_rays(np.ascontiguousarray(points, np.float32), np.ascontiguousarray(normals, np.float32),
                       self.position, self.normal.view(np.uint16), kept, np.float32(LIFT_SHARE),
                       np.float32(4 * OFFSET_SCALE), o, d, t)
            blocked = occluder.occluded_rows(o, d, t)
            _sum_visible(kept, weight, blocked, self.power, radius, kernel_norm(kernel), out)
        return out, radius

    def _estimate_compiled(self, points, normals, k, max_radius, kernel, only_indirect, selves, pairs=None):
        """_estimate without an occluder, in one compiled kernel (estimate_kernel); pairs: (kept, weight)
        (q, k) arrays it fills with the photons it counted and their kernel weights."""
        q = points.shape[1]
        skips = np.zeros(0, np.int64) if selves is None else np.ascontiguousarray(selves, np.int64)
        norm = kernel_norm(kernel)          # a kernel of another name is refused here, by name
        query = EstimateQuery(np.ascontiguousarray(points, np.float32), np.ascontiguousarray(normals, np.float32),
                              k, float(max_radius), skips, KERNELS.index(kernel), norm, bool(only_indirect))
        result = Estimate(np.empty((3, q), np.float32), np.empty(q, np.float64), *(pairs or _no_pairs()))
        with compiled_call("kdtree_query") as threads:
            if threads > 1:
                _estimate_parallel(self.tree.tables, self.tables, query, result, ESTIMATE_CHUNK)
            else:
                _estimate_serial(self.tree.tables, self.tables, query, result)
        return result.irradiance, result.radius


def _wall_examples():
    photons = example_map()
    return [(np.zeros((3, 1), np.float32), np.array([[0.0], [0.0], [1.0]], np.float32), photons.position,
             photons.normal.view(np.uint16), np.zeros((1, 2), np.int64), np.float32(LIFT_SHARE),
             np.float32(4 * OFFSET_SCALE), np.empty((2, 3), np.float32), np.empty((2, 3), np.float32),
             np.empty(2, np.float32))]


@compiled(examples=_wall_examples)
def _wall_rays(points, normals, position, normal_bits, kept, lift_share, floor, o, d, t):
    """Rows o, d (m, 3) and lengths t (m,) of the rays between each query of points, normals (3, q) and each
    photon kept (q, k) names (-1 where none), in row order, as Geometry.visible makes them (in float32): both
    ends lifted off their surfaces along their normals by lift_share of the way between them, or by floor
    times the largest coordinate of either."""
    row = 0
    for i in range(kept.shape[0]):
        ax, ay, az = points[0, i], points[1, i], points[2, i]
        nx, ny, nz = normals[0, i], normals[1, i], normals[2, i]
        size_a = max(abs(ax), abs(ay), abs(az))
        for j in range(kept.shape[1]):
            p = kept[i, j]
            if p < 0:
                continue
            bx, by, bz = position[0, p], position[1, p], position[2, p]
            gx, gy, gz = bx - ax, by - ay, bz - az
            gap = np.float32(math.sqrt(gx * gx + gy * gy + gz * gz))
            lift = max(lift_share * gap, floor * max(size_a, max(abs(bx), abs(by), abs(bz))))
            sx, sy, sz = ax + nx * lift, ay + ny * lift, az + nz * lift
            dx = (bx + _half(normal_bits[0, p]) * lift) - sx
            dy = (by + _half(normal_bits[1, p]) * lift) - sy
            dz = (bz + _half(normal_bits[2, p]) * lift) - sz
            length = np.float32(math.sqrt(dx * dx + dy * dy + dz * dz))
            scale = length if length > np.float32(0.0) else np.float32(1.0)
            o[row, 0], o[row, 1], o[row, 2] = sx, sy, sz
            d[row, 0], d[row, 1], d[row, 2] = dx / scale, dy / scale, dz / scale
            t[row] = min(length, np.float32(FAR))
            row += 1


@compiled(examples=lambda: [(np.zeros((1, 2), np.int64), np.ones((1, 2), np.float32), np.zeros(2, bool),
                             example_map().power, np.ones(1, np.float64), 1.0 / 3.0, np.empty((3, 1), np.float32))])
def _sum_visible(kept, weight, blocked, power, radius, norm, out):
    """out (3, q): the estimate over the photons kept (q, k) names (-1 where none), with kernel weights
    weight (q, k), leaving out those blocked (one flag each, in row order), within radius (q,)."""
    row = 0
    for i in range(kept.shape[0]):
        e0 = e1 = e2 = 0.0
        for j in range(kept.shape[1]):
            p = kept[i, j]
            if p < 0:
                continue
            if not blocked[row]:
                w = weight[i, j]
                e0 += power[0, p] * w
                e1 += power[1, p] * w
                e2 += power[2, p] * w
            row += 1
        scale = 1.0 / (math.pi * radius[i] ** 2 * norm)
        out[0, i] = e0 * scale
        out[1, i] = e1 * scale
        out[2, i] = e2 * scale


def _no_pairs():
    """The estimate kernels' kept and kept_weight when only the estimate is wanted."""
    return np.empty((0, 0), np.int64), np.empty((0, 0), np.float32)


# Queries per task of the parallel estimate: small enough to balance the threads, large enough that a task's
# scratch arrays cost nothing.
ESTIMATE_CHUNK = 256


@compiled(inline="always")
def _half(bits):
    """The float32 value of an IEEE half-precision number given by its 16 bits."""
    exponent = (bits >> 10) & 0x1F
    fraction = np.float32(bits & 0x3FF)
    if exponent == 0:
        value = fraction * np.float32(2.0 ** -24)
    elif exponent == 31:
        value = np.float32(np.inf) if fraction == 0 else np.float32(np.nan)
    else:
        value = (np.float32(1.0) + fraction * np.float32(1.0 / 1024.0)) * np.float32(2.0) ** (exponent - 15)
    return -value if bits & 0x8000 else value


@compiled(inline="always")
def _kernel_weight(s, kernel_id):
    """kernel_weights for one photon at relative distance s (float32); kernel_id indexes KERNELS."""
    if kernel_id == 0:
        return np.float32(1.0)
    if kernel_id == 1:
        return max(np.float32(0.0), np.float32(1.0) - s)
    edge = np.float32(math.exp(-0.5 * GAUSS_BETA))
    return max(np.float32(0.0), np.float32(math.exp(np.float32(-0.5 * GAUSS_BETA) * s * s)) - edge)


@functools.cache
def example_map():
    """A map of four photons, for kernels' examples."""
    return PhotonMap(np.zeros((3, 4), np.float32), np.ones((3, 4), np.float32), np.tile([[0.0], [0.0], [-1.0]], 4),
                     np.tile([[0.0], [0.0], [1.0]], 4), emitted=4)


def _estimate_examples(chunk=()):
    """The estimate's arguments, with and without the queries' own photons left out."""
    points, normals = np.zeros((3, 1), np.float32), np.array([[0.0], [0.0], [1.0]], np.float32)
    photons = example_map()
    return [(photons.tree.tables, photons.tables, EstimateQuery(points, normals, 2, 1.0, skips, 1, 1.0 / 3.0, False),
             Estimate(np.empty((3, 1), np.float32), np.empty(1, np.float64), *_no_pairs())) + chunk
            for skips in (np.zeros(0, np.int64), np.zeros(1, np.int64))]


@compiled()
def estimate_kernel(tree, photons, query, result, a, b, scratch):
    """PhotonMap._estimate, walls aside, for queries a..b of query (EstimateQuery) on photons (MapTables)
    and their kd-tree (kdtree.KdTables), into result (Estimate); scratch (kdtree.Scratch) of k + 1 points is
    one query's.
    """
    k, max_radius, skips, only_indirect = query.k, query.max_radius, query.skips, query.only_indirect
    points, normal_bits, power, indirect = tree.points, photons.normal_bits, photons.power, photons.indirect
    out, radius_out, kept, kept_weight = result.irradiance, result.radius, result.kept, result.kept_weight
    dist, index = scratch.dist, scratch.index
    r2max = max_radius * max_radius
    inv = 1.0 / (math.pi * query.norm)
    for i in range(a, b):
        qx, qy, qz = query.points[0, i], query.points[1, i], query.points[2, i]
        nx, ny, nz = query.normals[0, i], query.normals[1, i], query.normals[2, i]
        skip = skips[i] if skips.shape[0] else -1
        count = knn(tree, np.float64(qx), np.float64(qy), np.float64(qz), k + 1, r2max, skip, scratch)
        radius = math.sqrt(dist[k]) if count == k + 1 else max_radius
        radius = max(radius, 1e-12)
        total0 = 0.0
        total1 = 0.0
        total2 = 0.0
        if kept.shape[0]:
            kept[i, :] = -1
        for j in range(min(count, k)):
            p = index[j]
            agree = (_half(normal_bits[0, p]) * nx + _half(normal_bits[1, p]) * ny) + _half(normal_bits[2, p]) * nz
            height = ((points[0, p] - qx) * nx + (points[1, p] - qy) * ny) + (points[2, p] - qz) * nz
            d = math.sqrt(dist[j])
            # plane_tolerance in float64, as numpy made it from the float64 distances
            along = min(d, radius)
            h = np.float64(height)
            run = math.sqrt(max(along * along - h * h, 0.0))
            turn = math.sqrt(max(1.0 - np.float64(agree) * np.float64(agree), 0.0))
            off = PLANE_SHARE * radius + 2.0 * run * turn
            if not (agree > NORMAL_COS and abs(h) <= off):
                continue
            if only_indirect and indirect[p] == 0:
                continue
            w = _kernel_weight(np.float32(d / radius), query.kernel_id)
            if kept.shape[0]:
                kept[i, j] = p
                kept_weight[i, j] = w
            total0 += np.float64(power[0, p] * w)
            total1 += np.float64(power[1, p] * w)
            total2 += np.float64(power[2, p] * w)
        scale = inv / (radius * radius)
        out[0, i] = np.float32(total0 * scale)
        out[1, i] = np.float32(total1 * scale)
        out[2, i] = np.float32(total2 * scale)
        radius_out[i] = radius


@compiled(allocates=True, examples=_estimate_examples)
def _estimate_serial(tree, photons, query, result):
    estimate_kernel(tree, photons, query, result, 0, query.points.shape[1], new_scratch(query.k + 1))


@compiled(parallel=True, examples=lambda: _estimate_examples((ESTIMATE_CHUNK,)))
def _estimate_parallel(tree, photons, query, result, chunk):
    q = query.points.shape[1]
    for c in prange((q + chunk - 1) // chunk):
        estimate_kernel(tree, photons, query, result, c * chunk, min(q, (c + 1) * chunk), new_scratch(query.k + 1))


class Occupancy:
    """Which cubes of space (max_radius across) lie within max_radius of some photon of a map."""

    def __init__(self, photon_map, max_radius):
        self.cell = float(max_radius)
        if len(photon_map) == 0:
            self.origin, self.keys = np.zeros(3), np.zeros(0, np.int64)
            return
        position = photon_map.position
        self.origin = position.min(axis=1).astype(np.float64) - 2.0 * self.cell
        span = np.floor((position.max(axis=1).astype(np.float64) - self.origin) / self.cell).astype(np.int64) + 3
        self.cell = max(self.cell, float(np.max(span)) * self.cell / (1 << 20))   # keys in 63 bits
        # the photons' cells a chunk at a time: float64 copies of every photon would be the largest arrays
        cells = np.unique(np.concatenate([np.unique(self._cells(position[:, a:a + ENCODE_CHUNK]), axis=1)
                                          for a in range(0, len(photon_map), ENCODE_CHUNK)], axis=1), axis=1)
        offsets = np.stack(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij")).reshape(3, -1)
        grown = (cells[:, :, None] + offsets[:, None, :]).reshape(3, -1)
        self.keys = np.unique(self._key(grown))

    def to_arrays(self):
        return {"cell": np.float64(self.cell), "origin": self.origin, "keys": self.keys}

    @classmethod
    def from_arrays(cls, arrays):
        cells = cls.__new__(cls)
        cells.cell, cells.origin, cells.keys = float(arrays["cell"]), arrays["origin"], arrays["keys"]
        return cells

    def _cells(self, points):
        return np.floor((np.asarray(points, np.float64) - self.origin[:, None]) / self.cell).astype(np.int64)

    @staticmethod
    def _key(cells):
        c = np.clip(cells, 0, (1 << 20) - 1)
        return (c[0] << 40) | (c[1] << 20) | c[2]

    def contains(self, points):
        if len(self.keys) == 0:
            return np.zeros(points.shape[1], bool)
        keys = self._key(self._cells(points))
        slot = np.minimum(np.searchsorted(self.keys, keys), len(self.keys) - 1)
        return self.keys[slot] == keys

