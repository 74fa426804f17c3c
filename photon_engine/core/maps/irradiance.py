"""Precomputed irradiance over the global map (after Christensen 1999): its bins, their estimates, lookups, walls.

See IrradianceCache. A lookup is compiled (lookup_kernel); the tests for
walls between a query and its bin are Embree's (Geometry.visible), made only
for the bins that have a wall near.
"""

import math
from collections import namedtuple
from contextlib import contextmanager

import numpy as np
from numba import prange

from ..kernels import timing
from ..kernels.jit import compiled
from .kdtree import KdTree, knn, new_scratch
from ..kernels.threads import compiled_call
from .photon_map import ENCODE_CHUNK, ESTIMATE_CHUNK, NORMAL_COS, PLANE_SHARE, kernel_weights
from ..rays.geometry import OFFSET_SCALE, example_geometry_tables
from ..rays.instances import normal_at
from ..rays.sampling import abs_max, dot, take_columns, orthonormal_basis


# The bins as the lookup reads them, beside their kd-tree (IrradianceCache.tables): keys (m,) int64 sorted,
# position and normal (3, m) float32, radius (m,) float32, the grid's cell and origin (3,) float64, and the
# tree's order (m,) int64 (its points are a reordered copy).
BinTables = namedtuple("BinTables", "keys position normal radius cell origin order")
# A lookup's queries: points and unit normals (3, q) float32, max_radius, and own (read the query's own
# bin first).
LookupQuery = namedtuple("LookupQuery", "points normals max_radius own")


def _normal_bucket(normals):
    """0..5: the axis and sign of each normal's largest component (3, q) -> (q,)."""
    ax, ay, az = np.abs(normals[0]), np.abs(normals[1]), np.abs(normals[2])
    use_x = (ax >= ay) & (ax >= az)
    use_y = ~use_x & (ay >= az)
    component = np.where(use_x, normals[0], np.where(use_y, normals[1], normals[2]))
    return (2 * (use_y + 2 * (~use_x & ~use_y)) + (component < 0.0)).astype(np.int64)


class IrradianceCache:
    """Irradiance precomputed over the global map's surfaces (after Christensen 1999), for fast lookups.

    The map's photons are binned into a grid of cubes (about an estimate's
    radius across) and six normal directions. Each bin holds one estimate,
    made at the cube's centre projected onto the plane of its photons (the
    plane through the photon nearest to the centre, with their mean normal),
    and, given the scene's geometry, moved along the normal onto the surface
    (on a ball the plane passes under it): a point fixed by the geometry, not
    by where the photons fell. (Estimates at
    points taken from the photons are biased: at their mean position about
    2% high on a white furnace, since it leans to where photons cluster; at
    one of them, itself left out, about 1/k low, since its bin then holds one
    photon fewer than a bin around a fixed point.) Where the projected centre
    falls outside the bin's photons (a bin across the edge of a surface), or
    no surface is near it, the estimate is made at that nearest photon, left
    out of its own estimate. Given the geometry, each estimate is divided by
    the share of its disk that lies on its own surface (disk_share): a bin at
    a wall or at a surface's edge reads the light there, not less. A lookup reads its own bin by a sorted-key
    search; a query whose bin is empty (at the edges of what photons reached)
    takes the nearest like-facing bin whose estimate's radius, or a cell,
    reaches it, by kd-tree. With bins placed by another map (build's
    bins_from), a query no bin serves is estimated where it is, over the map.
    """

    # Bins are this share of the median estimate radius across: smaller bins
    # follow the light more closely, larger ones cost fewer estimates and
    # leave fewer queries to the kd-tree fallback.
    CELL_SHARE = 1.0
    # The kd-tree fallback looks at this many nearest bins for a like-facing one.
    CANDIDATES = 4

    def __init__(self, position, normal, irradiance, radius, cell, origin, keys):
        self.position = position        # (3, m) float32 bin positions
        self.normal = normal            # (3, m) float32
        self.irradiance = irradiance    # (3, m) float32
        self.radius = radius            # (m,) float32: each estimate's gather radius
        self.cell, self.origin, self.keys = cell, origin, keys   # keys (m,) sorted
        self._find_median_radius()
        m = position.shape[1]
        with compiled_call("kdtree_build") as threads:
            # the bins stay in key order (lookups search the keys); the tree keeps its own reordered copy
            self.tree = KdTree(position, parallel=threads > 1) if m else None

    @staticmethod
    def build(photon_map, k, max_radius, kernel="cone", only_indirect=False, geometry=None, same_bins=None,
              shift=None, bins_from=None):
        """The cache over photon_map's photons: estimates of k photons within max_radius at each bin.

        geometry: the scene's Geometry; bins' estimate points are then moved onto
        the surface, and bins with a wall close by estimate without the photons
        across it (see use_geometry). same_bins: a cache built over the same map
        with the same k, max_radius and geometry; its bins and their wall tests
        are taken as they are, and only the estimates are made again (the indirect
        cache beside the full one). shift (3,) in [0, 1): the grid moved by that
        share of a cell along each axis (a progressive render's passes each move
        it at random, so that the cells' edges average out over the passes).
        bins_from: another map of the same scene and settings, independent of
        this one (the previous pass's): the bins and their estimate points are
        found from its photons, the estimates made over this map's (and a
        lookup that no bin serves is estimated at the query over this map).

        (Bins found from the photons they estimate over are biased where an
        estimate holds few photons: a bin exists because photons fell in its
        cube, and its point is kept only when its photons lie around it; over
        a uniformly lit ball the lookups read 0.3% high at k = 20, 2% at 10,
        6% at 5; with the bins of another map within 0.2% at 10 and 20. A
        progressive render's estimates reach such k after some tens of passes.)
        """
        if same_bins is not None and same_bins._selves is not None:
            return same_bins._estimates(photon_map, k, max_radius, kernel, only_indirect, geometry)
        other = bins_from is not None and len(bins_from) > 0
        source = bins_from if other else photon_map
        empty = lambda: IrradianceCache(np.zeros((3, 0), np.float32), np.zeros((3, 0), np.float32),
                                        np.zeros((3, 0), np.float32), np.zeros(0, np.float32), 1.0, np.zeros(3),
                                        np.zeros(0, np.int64))
        if len(photon_map) == 0:
            return empty()
        # the typical estimate radius, from the map's sample of its photons
        dist, _ = source.nearest(source.position[:, source.probes], k + 1, max_radius)
        typical = float(np.median(np.where(np.isfinite(dist[:, k]), dist[:, k], max_radius)))
        maps = (source, photon_map) if other else (photon_map,)
        lo = np.min([m.position.min(axis=1) for m in maps], axis=0).astype(np.float64)
        hi = np.max([m.position.max(axis=1) for m in maps], axis=0).astype(np.float64)
        extent = float(np.max(hi - lo))
        # 2^19 cells per axis at most, so that a key fits in 64 bits
        cell = max(IrradianceCache.CELL_SHARE * typical, extent / (1 << 18), 1e-9)
        origin = lo - cell * (1.0 + (np.zeros(3) if shift is None else np.asarray(shift, np.float64)))
        keys, point, n_bin, selves = _find_bins(source.position, source.normal, cell, origin, geometry)
        if other:
            selves[:] = -1     # (an estimate at a photon of another map leaves none of this one's out)
        m = len(keys)
        cache = IrradianceCache(point, n_bin, np.zeros((3, m), np.float32), np.zeros(m, np.float32), cell, origin,
                                keys)
        cache._selves = selves
        cache._binned_elsewhere = other
        return cache._estimates(photon_map, k, max_radius, kernel, only_indirect, geometry, new=True)

    _selves = None   # (m,) of a cache just built: the photon each bin's estimate left out, or -1
    # With the bins of another map (bins_from): the map this cache estimates over, and the k, kernel and
    # only_indirect of its estimates, for the queries no bin serves (see lookup); else None.
    photons = None
    direct = None
    _binned_elsewhere = False
    _share = None    # (radius (m,), disk_share (m,)) of its estimates, for another cache over the same bins

    def _estimates(self, photon_map, k, max_radius, kernel, only_indirect, geometry, new=False):
        """This cache's estimates made over photon_map (into this cache if new, else into a copy)."""
        selves, cache = self._selves, self
        if not new:
            cache = IrradianceCache.__new__(IrradianceCache)
            cache.__dict__.update(self.__dict__)
            cache.irradiance, cache.radius = np.zeros_like(self.irradiance), np.zeros_like(self.radius)
        point = cache.position
        cache.irradiance[:] = photon_map.irradiance(point, cache.normal, k, max_radius, kernel,
                                                    only_indirect=only_indirect, radius_out=cache.radius,
                                                    selves=selves)
        if geometry is not None:
            if cache.walled is None:
                cache.use_geometry(geometry)
            # bins with geometry close by estimate again, without the photons across a wall
            near = np.flatnonzero(cache.walled)
            if len(near):
                r = np.zeros(len(near), np.float32)
                cache.irradiance[:, near] = photon_map.irradiance(
                    point[:, near], cache.normal[:, near], k, max_radius, kernel, only_indirect=only_indirect,
                    radius_out=r, selves=selves[near], occluder=geometry)
                cache.radius[near] = r
            # and every bin's estimate speaks for its own surface only, where its disk reaches past it (the
            # indirect cache over the same bins and map has the same radii: the share is found once)
            if cache._share is None or not np.array_equal(cache._share[0], cache.radius):
                cache._share = (cache.radius.copy(), disk_share(geometry, point, cache.normal, cache.radius, kernel))
            cache.irradiance /= cache._share[1]
        if self._binned_elsewhere:
            cache.photons, cache.direct = photon_map, (int(k), str(kernel), bool(only_indirect))
        cache._find_median_radius()
        return cache

    # --- storage -----------------------------------------------------------------------------

    _STORED = ("position", "normal", "irradiance", "radius", "cell", "origin", "keys")

    def to_arrays(self):
        """The cache as named arrays (for a file): its bins, and which have a wall near when that is known."""
        arrays = {name: np.asarray(getattr(self, name)) for name in self._STORED}
        if self.walled is not None:
            arrays["walled"] = self.walled
        if self.direct is not None:
            arrays.update(direct_k=np.int64(self.direct[0]), direct_kernel=np.array(self.direct[1]),
                          direct_indirect=np.bool_(self.direct[2]))
        return arrays

    @classmethod
    def from_arrays(cls, arrays):
        """The cache that to_arrays wrote (KeyError when an array is missing)."""
        cache = cls(*(arrays[name] for name in cls._STORED[:4]), float(arrays["cell"]), arrays["origin"],
                    arrays["keys"])
        if "walled" in arrays:
            cache.walled = np.asarray(arrays["walled"], bool)
        if "direct_k" in arrays:
            # (the map to estimate over is the file's global map: see attach)
            cache.direct = (int(arrays["direct_k"]), str(arrays["direct_kernel"]), bool(arrays["direct_indirect"]))
        return cache

    def attach(self, photon_map):
        """Give a cache read from a file the map its estimates were made over (for the queries no bin serves)."""
        if self.direct is not None:
            self.photons = photon_map
        return self

    def __len__(self):
        return self.position.shape[1]

    @property
    def nbytes(self):
        return (self.position.nbytes + self.normal.nbytes + self.irradiance.nbytes + self.radius.nbytes
                + self.keys.nbytes)

    @property
    def tree_nbytes(self):
        """Bytes of the kd-tree over the bins (its own copy of their positions, their order, its planes)."""
        return 0 if self.tree is None else self.tree.nbytes

    def lookup(self, points, normals, max_radius, with_radius=False):
        """Irradiance (3, q) near points (3, q) on like-facing surfaces; 0 where no bin is within max_radius
        (with the bins of another map, an estimate made there over this cache's map instead).

        with_radius: also return the estimate radius (q,) there (how far the map blurs; the median radius
        where the point has no bin of its own).
        """
        with timing.timed("map_lookup"):
            out, radius, found = self._lookup(points, normals, max_radius)
            missed = np.flatnonzero(~found)
            if self.photons is not None and len(missed):
                # Bins placed by another map (a progressive render's previous pass) serve no query where that
                # map had no photon near; such a query, read as 0, would leave a sparsely lit surface (a
                # room's walls, lit by what a patch of sun throws back) low by the chance of it, the more so
                # as the passes' estimates shrink. Which queries those are depends on the other map alone:
                # an estimate made at each of them over this map keeps the lookup's expectation the light's.
                k, kernel, only_indirect = self.direct
                out[:, missed] = self.photons.irradiance(take_columns(points, missed), take_columns(normals, missed), k,
                                                         max_radius, kernel, only_indirect=only_indirect,
                                                         occluder=self.occluder)
            return (out, radius) if with_radius else out

    def _lookup(self, points, normals, max_radius):
        """(irradiance (3, q), radius (q,), found (q,)) of lookup, from the bins alone."""
        q = points.shape[1]
        out = np.zeros((3, q), np.float32)
        if len(self) == 0 or q == 0:
            # no map: nothing blurs, and nothing is near enough to need care
            return out, np.zeros(q, np.float32), np.zeros(q, bool)
        # The bins each query may read, best first (lookup_kernel): its own, then the nearest like-facing
        # bins whose estimate's radius, or a cell, reaches it. A bin's estimate speaks for the disk it
        # gathered from, or a cell around it as it does in its own cube (on a small ball a cell spans
        # more than the disk, and a query whose cube has no photons of its side is a cell's part from its
        # neighbours), no farther: beyond, a bin across a wall (the floor inside a closed box, seen from
        # the floor outside) would lend its light where no photon arrived.
        c = min(self.CANDIDATES, len(self))
        points = np.ascontiguousarray(points, np.float32)
        normals = np.ascontiguousarray(normals, np.float32)
        candidates = self._candidates(points, normals, max_radius, c, own=True)
        chosen = candidates[:, 0].copy()
        if self.occluder is not None:
            # Walls (tested only for bins with a wall near): a query whose own bin is behind one takes
            # the nearest bins instead, the first of them that it sees.
            at = np.flatnonzero(chosen >= 0)
            hidden = at[~self._sees(points, normals, chosen[at], np.ones(len(at), bool), rows=at)]
            if len(hidden):
                chosen[hidden] = -1
                candidates[hidden] = self._candidates(points[:, hidden], normals[:, hidden], max_radius, c,
                                                      own=False)
        pending = np.flatnonzero(chosen < 0)
        for column in range(1, c + 1):
            if len(pending) == 0:
                break
            bins = candidates[pending, column]
            ok = bins >= 0
            if self.occluder is not None:
                ok &= self._sees(points, normals, bins, ok, rows=pending)
            chosen[pending[ok]] = bins[ok]
            pending = pending[~ok]
        found = chosen >= 0
        for row in range(3):
            out[row] = np.where(found, np.take(self.irradiance[row], chosen), 0.0)
        own = found & (chosen == candidates[:, 0])
        return out, np.where(own, np.take(self.radius, chosen), np.float32(self.median_radius)), found

    def _candidates(self, points, normals, max_radius, c, own):
        """(q, c + 1) bins each query may read, best first (lookup_kernel): with `own`, its own bin, and the
        nearest where that is missing; else the nearest alone (column 0 is -1)."""
        candidates = np.empty((points.shape[1], c + 1), np.int64)
        query = LookupQuery(np.ascontiguousarray(points, np.float32), np.ascontiguousarray(normals, np.float32),
                            float(max_radius), own)
        with compiled_call("kdtree_query") as threads:
            if threads > 1:
                _lookup_parallel(self.tables, self.tree.tables, query, candidates, ESTIMATE_CHUNK)
            else:
                _lookup_serial(self.tables, self.tree.tables, query, candidates)
        return candidates

    @property
    def tables(self):
        """The bins as the lookup's kernels read them, beside their tree's tables (BinTables)."""
        return BinTables(self.keys, self.position, self.normal, self.radius, float(self.cell),
                         np.asarray(self.origin, np.float64), self.tree.order)

    # --- walls between a query and its bin ----------------------------------------------
    # A bin near a wall that stands on its surface (a room's floor, continued
    # outside as the ground) serves queries on both sides of the wall: within
    # a cube, or within a bin's radius for the fallback. Given the scene's
    # geometry (use_geometry), a lookup reads a bin only if nothing lies
    # between the query and the bin's estimate point (visible()), and a bin's
    # estimate leaves out the photons across a wall from it (build). Both are
    # tested only for bins with geometry close by: WALL_RAYS rays from the bin,
    # along its plane just above it, as far as WALL_REACH cells or its radius.
    WALL_RAYS = 8
    WALL_REACH = 2.0

    occluder = None   # the Geometry, once use_geometry is called
    walled = None     # (m,) bool: bins with geometry close by

    # Bins tested for walls per step: their rays' arrays stay tens of MiB, whatever the number of bins.
    WALL_CHUNK = 1 << 15

    @contextmanager
    def tested_against(self, geometry):
        """Within the block, lookups test for walls of `geometry` between a query and its bin (finding which
        bins have a wall near, if not known yet); after it, the cache holds on to no Embree scene."""
        if self.walled is None:
            self.use_geometry(geometry)
        else:
            self.occluder = geometry
        try:
            yield self
        finally:
            self.occluder = None

    def use_geometry(self, geometry):
        """Make lookups test for walls between a query and its bin (see above); returns self."""
        self.occluder = geometry
        m = len(self)
        self.walled = np.zeros(m, bool)
        for a in range(0, m, self.WALL_CHUNK):
            b = min(m, a + self.WALL_CHUNK)
            self.walled[a:b] = self._walled(geometry, self.position[:, a:b], self.normal[:, a:b], self.radius[a:b])
        return self

    def _walled(self, geometry, position, normal, radius):
        """(m,) True for the bins at position, normal (3, m), radius (m,) that have a wall close by."""
        m = position.shape[1]
        t, b = orthonormal_basis(normal)
        angle = (2.0 * np.pi / self.WALL_RAYS) * np.arange(self.WALL_RAYS)
        directions = (np.cos(angle)[None, :, None] * t[:, None, :] + np.sin(angle)[None, :, None] * b[:, None, :])
        lift = np.maximum(np.float32(0.05 * self.cell), np.float32(4 * OFFSET_SCALE) * np.abs(position).max(axis=0))
        origins = np.broadcast_to((position + normal * lift)[:, None, :], directions.shape)
        reach = np.broadcast_to(np.maximum(radius, np.float32(self.WALL_REACH * self.cell)), directions.shape[1:])
        o = origins.reshape(3, -1).astype(np.float32)
        d = directions.reshape(3, -1).astype(np.float32)
        hits = geometry.intersect(o, d, reach.ravel())
        # A wall that merely ends the surface (a room's floor at its walls) hides nothing: only a wall
        # the surface runs on under (it continues on the far side) needs the test. Just past the wall,
        # a short ray down finds that continuation.
        wall = np.flatnonzero(hits.hit)
        under = np.zeros(hits.hit.shape, bool)
        if len(wall):
            normal = np.broadcast_to(normal[:, None, :], directions.shape).reshape(3, -1)[:, wall]
            drop = np.broadcast_to(lift, (self.WALL_RAYS, m)).ravel()[wall]
            past = o[:, wall] + d[:, wall] * (hits.t[wall] + 2.0 * drop)
            under[wall] = geometry.occluded(past, -normal, 2.0 * drop)
        return under.reshape(self.WALL_RAYS, m).any(axis=0)

    def _sees(self, points, normals, slot, candidate, rows=None):
        """(q,) False where a wall lies between points (3, q) and the estimate points of bins `slot` (q,);
        tested for the candidates (q,) bool whose bins have geometry close by. rows (q,): the queries are
        those columns of points and normals (which are then not copied whole)."""
        out = np.ones(len(slot), bool)
        if self.occluder is None:
            return out
        at = np.flatnonzero(candidate & np.take(self.walled, slot))
        if len(at) == 0:
            return out
        s = slot[at]
        columns = at if rows is None else rows[at]
        out[at] = self.occluder.visible(take_columns(points, columns), take_columns(normals, columns), take_columns(self.position, s),
                                        take_columns(self.normal, s))
        return out

    def _find_median_radius(self):
        # kept, not found at each lookup: every lookup with_radius reads it
        self.median_radius = float(np.median(self.radius)) if len(self.radius) else float("inf")


def _find_bins(position, normals, cell, origin, geometry):
    """The bins of photons at position (3, n) with normals (3, n) (float32 or float16) in the grid of `cell`
    from `origin`: (keys (m,) sorted, estimate points (3, m) float32, normals (3, m) float32, selves (m,): the
    photon an estimate at a photon leaves out, by its index here, or -1). See IrradianceCache.build."""
    n = position.shape[1]
    # Arrays over every photon are the largest of the build: the keys are made in chunks (their float64
    # temporaries stay a few MiB), the bins found in key order a chunk at a time (np.unique would sort the
    # keys again, with copies), and the per-bin sums, minima and maxima taken one axis at a time from the
    # map's own float32 and float16 arrays (the same sums: reduceat adds each bin's values in order, in
    # float64).
    keys = np.empty(n, np.int64)
    for a in range(0, n, ENCODE_CHUNK):
        keys[a:a + ENCODE_CHUNK] = _bin_keys(position[:, a:a + ENCODE_CHUNK],
                                             normals[:, a:a + ENCODE_CHUNK].astype(np.float32), cell, origin)
    order = np.argsort(keys, kind="stable")
    # the first photon of each bin in key order, found a chunk at a time (no sorted copy of the keys)
    starts = np.zeros(n, bool)
    starts[0] = True
    for a in range(0, n - 1, ENCODE_CHUNK):
        sorted_keys = keys[order[a:a + ENCODE_CHUNK + 1]]
        starts[a + 1:a + len(sorted_keys)] = sorted_keys[1:] != sorted_keys[:-1]
    first = np.flatnonzero(starts)
    del starts
    unique = keys[order[first]]
    del keys
    n_sum = np.stack([np.add.reduceat(normals[axis, order], first, dtype=np.float64) for axis in range(3)])
    n_bin = n_sum / np.maximum(np.sqrt((n_sum ** 2).sum(axis=0)), 1e-12)
    lo_bin = np.stack([np.minimum.reduceat(position[axis, order], first) for axis in range(3)]).astype(np.float64)
    hi_bin = np.stack([np.maximum.reduceat(position[axis, order], first) for axis in range(3)]).astype(np.float64)
    cells = unique // 6
    index3 = np.stack([cells >> 38, (cells >> 19) & ((1 << 19) - 1), cells & ((1 << 19) - 1)])
    centre = origin[:, None] + (index3 + 0.5) * cell
    # the cube's centre, projected onto the plane through the bin's photon nearest to it: on a curved
    # surface the plane strays from the surface by the square of the way from that photon
    rep = _nearest_in_bins(position, order, first, centre.astype(np.float32))
    del order
    p0 = position[:, rep].astype(np.float64)
    point = centre - n_bin * ((centre - p0) * n_bin).sum(axis=0)
    margin = 0.25 * cell
    inside = np.all((point >= lo_bin - margin) & (point <= hi_bin + margin), axis=0)
    n_bin = n_bin.astype(np.float32)
    if geometry is not None:
        # On a surface curved within a cell (a ball) the plane through one photon leaves the point
        # below the surface (or above it), farther than the wall tests lift their rays: those would
        # meet the surface itself from inside and call it a wall. The point is moved onto the
        # surface along the bin's normal; where none is near, the estimate is made at the photon.
        surface, on = _onto_surface(geometry, point.astype(np.float32), n_bin, np.float32(0.5 * cell))
        inside &= on
        point = np.where(inside, surface, point)
    point = np.where(inside, point, p0).astype(np.float32)
    return unique, point, n_bin, np.where(inside, -1, rep)


@compiled(inline="always")
def _on_plane_of(position, normal, radius, b, px, py, pz, nx, ny, nz):
    """Whether the point (px, py, pz) with normal (nx, ny, nz) lies on the surface of bin b, within
    plane_tolerance of its plane: a bin of the floor does not speak for the bottom of a box above it, in the
    same cube, but a bin of a ball speaks for all of the ball in its cube."""
    gx, gy, gz = px - position[0, b], py - position[1, b], pz - position[2, b]
    height = (gx * normal[0, b] + gy * normal[1, b]) + gz * normal[2, b]
    cos = min(max((nx * normal[0, b] + ny * normal[1, b]) + nz * normal[2, b], np.float32(-1.0)), np.float32(1.0))
    dist = np.float32(math.sqrt((gx * gx + gy * gy) + gz * gz))
    run = np.float32(math.sqrt(max(dist * dist - height * height, np.float32(0.0))))
    turn = np.float32(math.sqrt(max(np.float32(1.0) - cos * cos, np.float32(0.0))))
    return abs(height) <= np.float32(PLANE_SHARE) * radius[b] + np.float32(2.0) * run * turn


@compiled()
def lookup_kernel(bins, tree, query, candidates, a, b, scratch):
    """The bins (BinTables, with their kd-tree's KdTables) that IrradianceCache.lookup may read for queries
    a..b of query (LookupQuery), best first, into candidates (q, c + 1): with query.own, the query's own
    bin when it exists and the query lies on its plane, else -1; then, where there is no own bin or not
    own, those of the c nearest bins that face like the query, reach it and have it on their plane; -1
    where there are fewer. scratch (kdtree.Scratch) of c points is one query's."""
    keys, position, normal, radius, cell = bins.keys, bins.position, bins.normal, bins.radius, bins.cell
    origin = bins.origin
    queries, query_normals, max_radius, own = query.points, query.normals, query.max_radius, query.own
    dist, index = scratch.dist, scratch.index
    m = keys.shape[0]
    c = candidates.shape[1] - 1
    top = np.float64((1 << 19) - 1)
    cell32 = np.float32(cell)
    for i in range(a, b):
        px, py, pz = queries[0, i], queries[1, i], queries[2, i]
        nx, ny, nz = query_normals[0, i], query_normals[1, i], query_normals[2, i]
        for j in range(c + 1):
            candidates[i, j] = -1
        # the own bin: its grid cell and normal bucket (_bin_keys)
        cx = np.floor((np.float64(px) - origin[0]) / cell)
        cy = np.floor((np.float64(py) - origin[1]) / cell)
        cz = np.floor((np.float64(pz) - origin[2]) / cell)
        if own and min(cx, cy, cz) >= 0.0 and max(cx, cy, cz) <= top:    # outside the grid: no bin (see _bin_keys)
            ax, ay, az = abs(nx), abs(ny), abs(nz)
            use_x = ax >= ay and ax >= az
            use_y = not use_x and ay >= az
            component = nx if use_x else (ny if use_y else nz)
            bucket = 2 * (int(use_y) + 2 * int(not use_x and not use_y)) + int(component < 0.0)
            key = ((np.int64(cx) << 38) | (np.int64(cy) << 19) | np.int64(cz)) * 6 + bucket
            slot = min(np.searchsorted(keys, key), m - 1)
            if keys[slot] == key and _on_plane_of(position, normal, radius, slot, px, py, pz, nx, ny, nz):
                candidates[i, 0] = slot
                continue
        count = knn(tree, np.float64(px), np.float64(py), np.float64(pz), c, max_radius * max_radius, -1,
                    scratch)
        filled = 1
        for j in range(count):
            bin_ = bins.order[index[j]]
            agree = (normal[0, bin_] * nx + normal[1, bin_] * ny) + normal[2, bin_] * nz
            if not (agree > NORMAL_COS and math.sqrt(dist[j]) <= max(radius[bin_], cell32)):
                continue
            if _on_plane_of(position, normal, radius, bin_, px, py, pz, nx, ny, nz):
                candidates[i, filled] = bin_
                filled += 1


def _lookup_examples(chunk=()):
    points, normals = np.zeros((3, 1), np.float32), np.array([[0.0], [0.0], [1.0]], np.float32)
    tree = KdTree(np.zeros((3, 1), np.float32), parallel=False)
    bins = BinTables(np.zeros(1, np.int64), np.zeros((3, 1), np.float32), normals, np.ones(1, np.float32), 1.0,
                     np.zeros(3), tree.order)
    return [(bins, tree.tables, LookupQuery(points, normals, 1.0, True), np.empty((1, 2), np.int64)) + chunk]


@compiled(allocates=True, examples=_lookup_examples)
def _lookup_serial(bins, tree, query, candidates):
    lookup_kernel(bins, tree, query, candidates, 0, query.points.shape[1], new_scratch(candidates.shape[1] - 1))


@compiled(parallel=True, examples=lambda: _lookup_examples((ESTIMATE_CHUNK,)))
def _lookup_parallel(bins, tree, query, candidates, chunk):
    q = query.points.shape[1]
    c = candidates.shape[1] - 1
    for t in prange((q + chunk - 1) // chunk):
        lookup_kernel(bins, tree, query, candidates, t * chunk, min(q, (t + 1) * chunk), new_scratch(c))


def _nearest_in_bins(position, order, first, centre):
    """(m,) the photon of each bin nearest to the bin's centre (3, m) float32: photons `order` (n,) sorted by
    bin, bin b's from first[b]; a chunk at a time (arrays over every photon are the build's largest)."""
    n, m = len(order), len(first)
    best = np.full(m, np.inf, np.float32)
    nearest = order[first].copy()
    for sweep in range(2):      # the least distance of each bin, then a photon at that distance
        for a in range(0, n, ENCODE_CHUNK):
            photon = order[a:a + ENCODE_CHUNK]
            bins = np.searchsorted(first, np.arange(a, a + len(photon)), side="right") - 1
            d2 = np.zeros(len(photon), np.float32)
            for axis in range(3):
                d2 += (np.take(position[axis], photon) - np.take(centre[axis], bins)) ** 2
            if sweep == 0:
                starts = np.flatnonzero(np.r_[True, bins[1:] != bins[:-1]])
                at = bins[starts]
                best[at] = np.minimum(best[at], np.minimum.reduceat(d2, starts))
            else:
                hit = d2 == np.take(best, bins)
                nearest[bins[hit]] = photon[hit]
    return nearest


def _onto_surface(geometry, points, normals, reach):
    """points (3, m) moved along their normals (3, m) onto the nearest surface within reach that faces
    about the same way (its normal within 60 degrees, either side), and (m,) whether one was found."""
    m = points.shape[1]
    # the way down starts a float offset above the point, so that a point already on its surface finds it
    eps = np.float32(4 * OFFSET_SCALE) * np.maximum(abs_max(points), np.float32(1e-30))
    up = geometry.intersect(points, normals, np.full(m, reach, np.float32))
    down = geometry.intersect(points + normals * eps, -normals, reach + eps)
    out, best = points.copy(), np.full(m, np.inf, np.float32)
    for hits, t in ((up, up.t), (down, down.t - eps)):
        at = np.flatnonzero(hits.hit)
        prim = hits.prim[at]
        facing = np.abs(dot(geometry.normals_at(prim), normals[:, at])) > 0.5
        at, prim = at[facing], prim[facing]
        closer = np.abs(t[at]) < best[at]
        at, prim = at[closer], prim[closer]
        best[at] = np.abs(t[at])
        out[:, at] = geometry.hit_points(prim, hits.u[at], hits.v[at])
    return out, np.isfinite(best)


# disk_share: the directions it looks along from an estimate's point, the halvings that find where a surface
# ends between the point and the disk's rim, and the least share an estimate is divided by (a sliver of a
# disk holds few photons, and an error in its area would weigh more than the bias it mends).
SHARE_DIRECTIONS = 16
SHARE_STEPS = 4
SHARE_FLOOR = 0.1
# Surfaces a ray down onto a disk's plane looks past (each above the plane's tolerance) for the disk's own.
DOWN_HITS = 3
# Estimates whose share is found per step: their rays' arrays stay tens of MiB, whatever the number of bins.
SHARE_CHUNK = 1 << 13


def disk_share(geometry, points, normals, radius, kernel):
    """(m,) float32: the kernel-weighted share of each estimate's disk that lies on its own surface.

    An estimate at points (3, m) with unit normals (3, m) gathers the photons
    within radius (m,) on the surface it lies on, and divides their power by
    the area of the whole disk. Where the disk reaches past the surface's end
    (the floor at a wall, the top of a box at its edge), the photons cover
    only part of it, and the estimate reads low by that part: a bias first
    order in the radius, which shrinking the radius removes only slowly.
    Dividing by this share instead mends it. (For photons of even density on
    each surface the estimate with the (k+1)-th photon's radius is then
    unbiased whatever the photons of the walls around: given that radius, the
    k photons inside fall on each surface in proportion to its expected count,
    and the expected count of all of them within it is Gamma(k + 1)
    distributed, so the estimate's mean is the density of its own surface.)

    Along each of SHARE_DIRECTIONS directions in the tangent plane the
    surface is taken to run from the point to the first of: a wall (a ray
    just above the plane meets a surface that is not this one bent; the inside
    of a ball is), its end (rays down onto the plane no longer find a surface
    facing the same way within plane_tolerance, the test photons pass; the
    end is found by halving, to 1 / 2^SHARE_STEPS of the way), or the rim.
    The share is the kernel's weight over those runs, as a part of its weight
    over the disk. A run is taken to end once: a hole inside the disk (an
    alpha cut-out, a gap) that a ray down or a halving step lands in shortens
    it to there, and one between those points is not seen.
    """
    m = points.shape[1]
    share = np.ones(m, np.float32)
    # each disk's directions turned by its own share of their spacing (a golden-ratio sequence): the
    # directions' error in the area, the same sign for every disk at a wall, averages out over the disks
    turn = (np.arange(m) * ((math.sqrt(5.0) - 1.0) / 2.0)) % 1.0
    for a in range(0, m, SHARE_CHUNK):
        b = min(m, a + SHARE_CHUNK)
        share[a:b] = _disk_share(geometry, points[:, a:b], normals[:, a:b], radius[a:b], kernel, turn[a:b])
    return share


def _disk_share(geometry, points, normals, radius, kernel, turn):
    m = points.shape[1]
    f32 = np.float32
    points = np.ascontiguousarray(points, f32)
    normals = np.ascontiguousarray(normals, f32)
    r = np.ascontiguousarray(radius, f32)
    t, b = orthonormal_basis(normals)
    angle = (2.0 * np.pi / SHARE_DIRECTIONS) * (np.arange(SHARE_DIRECTIONS)[:, None] + turn[None, :])
    eps = f32(4 * OFFSET_SCALE) * np.maximum(abs_max(points), f32(1e-30))
    lift = np.maximum(f32(0.02) * r, eps)
    # ray j * m + i looks along direction j of bin i; the wall rays run just above the height up to which the
    # estimate takes photons as its surface's (a rug on the floor, lower than that, is floor to it, and no wall)
    k = SHARE_DIRECTIONS * m
    o, d, rr = np.empty((k, 3), f32), np.empty((k, 3), f32), np.empty(k, f32)
    _share_rays(points, normals, r, lift, np.ascontiguousarray(t, f32), np.ascontiguousarray(b, f32),
                np.cos(angle), np.sin(angle), o, d, rr)
    hits = geometry.intersect_rows(o, d, rr.copy())
    reach = rr.copy()
    _walls_reached(geometry.tables, normals, eps, hits.prim, hits.t, reach)

    def on_surface(rows, dist):
        """Whether a surface of the bin's lies under the point dist (k,) along directions `rows` (k,): the
        first surface a ray down meets within plane_tolerance of the plane, facing the same way, past up to
        DOWN_HITS - 1 others above it (a shelf, a ball resting on the floor)."""
        gone = np.zeros(len(rows), f32)          # how far down each ray has come
        out = np.zeros(len(rows), bool)
        pending = np.arange(len(rows), dtype=np.int64)
        for _ in range(DOWN_HITS):
            q = len(pending)
            start, down, tmax = np.empty((q, 3), f32), np.empty((q, 3), f32), np.empty(q, f32)
            _down_rays(points, normals, r, lift, d, rows, dist, gone, pending, start, down, tmax)
            hits = geometry.intersect_rows(start, down, tmax)
            pending = pending[:_down_hits(geometry.tables, normals, r, lift, rows, dist, gone, pending, hits.prim,
                                          hits.t, out)]
            if len(pending) == 0:
                break
        return out

    # the rim (just short of a wall, whose foot the ray down would meet)
    run = reach.copy()
    ends = np.flatnonzero(~on_surface(np.arange(k, dtype=np.int64), f32(0.98) * reach))
    lo, hi = np.zeros(len(ends), f32), reach[ends]
    for _ in range(SHARE_STEPS):
        mid = f32(0.5) * (lo + hi)
        there = on_surface(ends, mid)
        lo, hi = np.where(there, mid, lo), np.where(there, hi, mid)
    run[ends] = f32(0.5) * (lo + hi)
    # the kernel's radial weight integral(0..s) w(x) x dx, by the midpoint rule on a fine table
    x = (np.arange(256) + 0.5) / 256.0
    table = np.concatenate([[0.0], np.cumsum(kernel_weights(x, kernel) * x) / 256.0])
    weight = np.interp(np.clip(run / np.maximum(rr, f32(1e-30)), 0.0, 1.0), np.linspace(0.0, 1.0, 257), table)
    share = weight.reshape(SHARE_DIRECTIONS, m).mean(axis=0) / table[-1]
    # (no radius: the estimate found nothing, and nothing needs mending)
    return np.where(r > 0.0, np.maximum(share, SHARE_FLOOR), 1.0).astype(f32)


def _share_inputs():
    """disk_share's rays' arrays for one bin, one direction and its ray down, for the kernels' examples:
    (points, normals, ones, zeros, rows, dist, o, d)."""
    return (np.zeros((3, 1), np.float32), np.array([[0.0], [0.0], [1.0]], np.float32), np.ones(1, np.float32),
            np.zeros(1, np.float32), np.zeros(1, np.int64), np.zeros(1, np.float32), np.zeros((1, 3), np.float32),
            np.zeros((1, 3), np.float32))


def _share_rays_examples():
    points, normals, one, none, _, _, o, d = _share_inputs()
    return [(points, normals, one, one, points, points, np.ones((1, 1)), np.zeros((1, 1)), o, d, none)]


def _walls_reached_examples():
    _, normals, _, none, _, _, _, _ = _share_inputs()
    return [(example_geometry_tables(), normals, none, np.full(1, -1, np.int64), none, none.copy())]


def _down_rays_examples():
    points, normals, one, none, rows, dist, o, d = _share_inputs()
    return [(points, normals, one, one, d, rows, dist, none, rows.copy(), o, d.copy(), none.copy())]


def _down_hits_examples():
    _, normals, one, none, rows, dist, _, _ = _share_inputs()
    return [(example_geometry_tables(), normals, one, one, rows, dist, none, rows.copy(), np.full(1, -1, np.int64),
             none.copy(),
             np.zeros(1, bool))]


@compiled(examples=_share_rays_examples)
def _share_rays(points, normals, r, lift, t, b, cos, sin, o, d, reach):
    """disk_share's wall rays (rows o, d and their length reach) of the bins at points (3, m): ray j * m + i
    from bin i's point lifted along its normal, along cos[j, i] t + sin[j, i] b of its tangents t, b."""
    directions, m = cos.shape
    for j in range(directions):
        for i in range(m):
            ray = j * m + i
            up = np.float32(PLANE_SHARE) * r[i] + lift[i]
            for a in range(3):
                o[ray, a] = points[a, i] + normals[a, i] * up
                # (the direction in float64, then rounded once)
                d[ray, a] = np.float32(cos[j, i] * t[a, i] + sin[j, i] * b[a, i])
            reach[ray] = r[i]


@compiled(examples=_walls_reached_examples)
def _walls_reached(g, normals, eps, prim, t, reach):
    """reach (k,) of disk_share's wall rays cut to the walls they meet: a surface not facing the bin's way,
    past the ray's start (one at the start is a wall the point stands on, met by every ray: past it the floor
    runs on, unseen)."""
    m = normals.shape[1]
    for ray in range(len(prim)):
        p = prim[ray]
        if p < 0:
            continue
        i = ray % m
        nx, ny, nz = normal_at(g, p)
        cos = abs((nx * normals[0, i] + ny * normals[1, i]) + nz * normals[2, i])
        if cos <= np.float32(NORMAL_COS) and t[ray] > eps[i]:
            reach[ray] = t[ray]


@compiled(examples=_down_rays_examples)
def _down_rays(points, normals, r, lift, d, rows, dist, gone, pending, start, down, tmax):
    """The rays down (rows start, down, their length tmax) of disk_share's on_surface for the entries
    `pending` of rows: from half the bin's radius (and its lift) above the point dist along the wall ray's
    direction, less the way already come down past surfaces above the plane."""
    m = normals.shape[1]
    for q in range(len(pending)):
        e = pending[q]
        ray = rows[e]
        i = ray % m
        high = np.float32(0.5) * r[i] + lift[i]
        for a in range(3):
            above = (points[a, i] + d[ray, a] * dist[e]) + normals[a, i] * high
            start[q, a] = above - normals[a, i] * gone[e]
            down[q, a] = -normals[a, i]
        tmax[q] = np.float32(2.0) * high - gone[e]


@compiled(examples=_down_hits_examples)
def _down_hits(g, normals, r, lift, rows, dist, gone, pending, prim, t, out):
    """What the rays down of the entries `pending` met (prim, t): out[e] is set where a surface facing the
    bin's way lies within plane_tolerance of its plane; one above the tolerance is passed (gone grows past
    it) and its entry kept for another ray down, moved to the front of pending. Returns how many are kept."""
    m = normals.shape[1]
    kept = 0
    for q in range(len(pending)):
        p = prim[q]
        if p < 0:
            continue
        e = pending[q]
        i = rows[e] % m
        high = np.float32(0.5) * r[i] + lift[i]
        nx, ny, nz = normal_at(g, p)
        cos = abs((nx * normals[0, i] + ny * normals[1, i]) + nz * normals[2, i])
        height = high - (gone[e] + t[q])
        run = math.sqrt(max(dist[e] * dist[e] - height * height, np.float32(0.0)))
        turn = math.sqrt(max(np.float32(1.0) - cos * cos, np.float32(0.0)))
        tolerance = np.float32(PLANE_SHARE) * r[i] + np.float32(2.0) * np.float32(run) * np.float32(turn)
        if cos > np.float32(NORMAL_COS) and abs(height) <= tolerance:
            out[e] = True
        elif height > np.float32(0.0):
            gone[e] += t[q] + lift[i]
            if gone[e] < np.float32(2.0) * high:
                pending[kept] = e
                kept += 1
    return kept


def _bin_keys(points, normals, cell, origin):
    """Keys (q,) int64 of the grid cell and normal bucket of each point."""
    c = np.floor((np.asarray(points, np.float64) - origin[:, None]) / cell)
    # Points outside the grid get key -1, which no bin has: clipped into the
    # grid they would read the bin at its edge (the floor under a lit box
    # would read the box's own floor, above it).
    outside = np.any((c < 0) | (c > (1 << 19) - 1), axis=0)
    c = np.where(outside, 0, c).astype(np.int64)
    keys = ((c[0] << 38) | (c[1] << 19) | c[2]) * 6 + _normal_bucket(np.asarray(normals, np.float32))
    return np.where(outside, -1, keys)

