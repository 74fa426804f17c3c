"""The Embree scene: batched nearest-hit and occlusion queries on threads, and robust ray offsets.

embreex traces one ray at a time with the GIL released, so a batch is cut into
chunks that a thread pool sized to the cores runs side by side. All triangles
of the scene are one Embree geometry, so Embree's primID is our triangle index.
"""

import functools
import threading
import time
from collections import namedtuple
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..kernels import native, timing
from ..kernels import threads
from ..kernels.threads import map_chunks
from . import embree          # (imported with the other kernel modules: its kernels warm up with theirs)
from .instances import gather_frames, instance_table
from .sampling import abs_max, dot, take_columns

# Smallest chunk handed to a thread: below this the pool's overhead (~20 us a
# task) outweighs the ~1.5 ms of tracing.
MIN_CHUNK = 4096

# Ray origins are moved off a surface along its geometric normal by this share of
# the largest coordinate magnitude involved (the triangle's corners and the hit
# point). float32 keeps 24 bits, so 2^-17 is about 64 units in the last place:
# well above the rounding of the hit point and of Embree's own arithmetic, and
# far below any feature size a scene can represent in float32.
OFFSET_SCALE = 2.0 ** -17
# The most holes (alpha) a ray passes through before it stops at the next surface.
MAX_HOLES = 64

# A test of whether two surface points see each other lifts both ends off their surfaces by this share
# of the distance between them (Geometry.visible).
LIFT_SHARE = 0.3

# Rays that must reach infinity (sun, world) stop at this distance; Embree
# treats it as unbounded and it stays finite in float32.
FAR = 1e30

@dataclass
class Surface:
    """The shading frame at a set of hits: (3, k) float32 vectors."""

    prim: np.ndarray      # (k,) triangle
    points: np.ndarray    # (3, k) hit positions
    ng: np.ndarray        # (3, k) geometric normal on the side the ray came from
    ns: np.ndarray        # (3, k) shading normal on that same side
    front: np.ndarray     # (k,) True where the ray met the front of the triangle (its winding): entering

    def take(self, at):
        """The Surface at a subset of the hits (indices into these)."""
        return Surface(prim=self.prim[at], points=take_columns(self.points, at), ng=take_columns(self.ng, at),
                       ns=take_columns(self.ns, at), front=self.front[at])


class Hits(NamedTuple):
    """Nearest hits of a batch of rays. `prim` is -1 for a miss; the other fields are then undefined. (A
    named record: the shading kernels take it whole.)"""

    prim: np.ndarray  # (n,) int64 triangle number (an instance's: instances.py) or -1
    t: np.ndarray     # (n,) float32 distance along the (unit) ray direction
    u: np.ndarray     # (n,) float32 barycentric weight of corner 1
    v: np.ndarray     # (n,) float32 barycentric weight of corner 2

    @property
    def hit(self):
        return self.prim >= 0


# The per-triangle arrays compiled kernels read (Geometry.tables): v0, e1, e2 (corner 0 and the edges from
# it), normals (3, nt), corner_normals (3 corners, 3, nt), edge_margin (3, nt) and magnitude (nt,), float32,
# the instances' rows after the magnitudes (instances.py: a hit's triangle number beyond nt is an instance's).
GeometryTables = namedtuple("GeometryTables", "v0 e1 e2 normals corner_normals edge_margin magnitude")


@functools.cache
def example_geometry_tables():
    """GeometryTables of one triangle, for kernels' examples."""
    tri = np.zeros((3, 1), np.float32)
    return GeometryTables(tri, np.array([[1.0], [0.0], [0.0]], np.float32), np.array([[0.0], [1.0], [0.0]], np.float32),
                          np.array([[0.0], [0.0], [1.0]], np.float32), np.zeros((3, 3, 1), np.float32), tri.copy(),
                          np.ones(1, np.float32))


@functools.cache
def example_hits():
    """One ray's Hits on example_geometry_tables' triangle, for kernels' examples."""
    return Hits(np.zeros(1, np.int64), np.ones(1, np.float32), np.full(1, 0.25, np.float32),
                np.full(1, 0.25, np.float32))


class Geometry:
    """One Embree scene over the scene's triangles, with per-triangle data for shading and offsets.

    Per-triangle vectors are (3, nt) float32 like the batches that gather them.
    """

    def __init__(self, positions, triangles, corner_normals=None, instances=None):
        """instances: scene.records.Instances (the table's last rows are their meshes', in their own space),
        or None."""
        positions = np.ascontiguousarray(positions, dtype=np.float32)
        triangles = np.ascontiguousarray(triangles, dtype=np.int32)
        self.triangle_count = len(triangles)
        corners = positions[triangles] if len(triangles) else np.zeros((0, 3, 3), np.float32)
        # Corner 0 and the two edges from it, for hit points p = v0 + u e1 + v e2.
        self.v0 = np.ascontiguousarray(corners[:, 0].T)
        self.e1 = np.ascontiguousarray((corners[:, 1] - corners[:, 0]).T)
        self.e2 = np.ascontiguousarray((corners[:, 2] - corners[:, 0]).T)
        c = corners.astype(np.float64)
        cross = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]).reshape(-1, 3)
        double_area = np.linalg.norm(cross, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            self.normals = np.ascontiguousarray(np.nan_to_num(cross / double_area[:, None]).T, dtype=np.float32)
        self.areas = 0.5 * double_area                                   # (nt,) float64
        if corner_normals is None:
            corner_normals = np.repeat(self.normals.T[:, None, :], 3, axis=1)
        # (corner, xyz, triangle): shading normals as batches gather them
        self.corner_normals = np.ascontiguousarray(np.transpose(corner_normals, (1, 2, 0)), dtype=np.float32)
        self.magnitude = np.abs(corners).reshape(-1, 9).max(axis=1, initial=0.0).astype(np.float32)  # (nt,)
        # Barycentric margins (3, nt) that keep hit points OFFSET_SCALE x magnitude
        # inside each edge (a barycentric coordinate is the distance to its edge
        # over the triangle's height there): see hit_points.
        with np.errstate(invalid="ignore", divide="ignore"):
            edges = np.stack([np.linalg.norm(c[:, 2] - c[:, 1], axis=1), np.linalg.norm(c[:, 0] - c[:, 2], axis=1),
                              np.linalg.norm(c[:, 1] - c[:, 0], axis=1)])            # opposite corners 0, 1, 2
            margin = OFFSET_SCALE * self.magnitude.astype(np.float64) * edges / double_area
        # A sliver too thin to hold a point that far from all its edges keeps its hits where they are:
        # clamping both long edges' coordinates would slide the point along the sliver, far from the hit.
        margin = np.nan_to_num(margin, nan=np.inf, posinf=np.inf)
        margin = np.where(margin.sum(axis=0) < 0.5, margin, 0.0)
        self.edge_margin = np.ascontiguousarray(margin, dtype=np.float32)
        self.seconds = 0.0    # thread-seconds spent inside Embree calls (for the render's stats)
        self.rays = 0         # rays traced (64-bit Python int)
        self._seconds_lock = threading.Lock()
        self._scene = None
        self._cut = None       # (nt,) bool: triangles rays may pass through (cut_out)
        self._passes = None
        self._native = False
        # (a scene whose instances validate() dropped still holds their meshes' rows, which are no world's)
        self.instanced = instances is not None
        rows = instance_table(instances.matrix if self.instanced else np.zeros((0, 3, 4)))
        # the kernels' magnitudes, the instances' rows after them (self.magnitude: the triangles' alone)
        self._magnitudes = np.concatenate([self.magnitude, rows.ravel()]).astype(np.float32)
        self.magnitude = self._magnitudes[:self.triangle_count]
        if self.instanced:
            # Embree's own instances: each mesh's BVH built once, the instances' above them
            self._scene = embree.Scene(positions, triangles, (0, int(instances.world_triangles)),
                                       [tuple(p) for p in np.asarray(instances.prototypes, np.int64)],
                                       (np.asarray(instances.prototype, np.int64),
                                        np.asarray(instances.matrix, np.float32)))
            self._native = True
        elif self.triangle_count:
            rtcore_scene, TriangleMesh = native.embree()
            self._scene = rtcore_scene.EmbreeScene()
            TriangleMesh(self._scene, positions, triangles)
            # The first query commits (builds the BVH); do it here so that its
            # cost is not charged to the first batch of rays.
            self._scene.run(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32), query="OCCLUDED")

    @property
    def tables(self):
        """The per-triangle arrays compiled kernels read (GeometryTables)."""
        return GeometryTables(self.v0, self.e1, self.e2, self.normals, self.corner_normals, self.edge_margin,
                              self._magnitudes)

    def frames(self, prim):
        """(v0, e1, e2, normals, corner_normals, edge_margin, magnitude) of triangles prim (k,) in the world,
        as the tables hold a world triangle's ((3, k), ..., (3, 3, k), (3, k), (k,) float32): an
        instance's computed from its mesh's."""
        prim = np.ascontiguousarray(prim, np.int64)
        k = len(prim)
        out = (np.empty((3, k), np.float32), np.empty((3, k), np.float32), np.empty((3, k), np.float32),
               np.empty((3, k), np.float32), np.empty((3, 3, k), np.float32), np.empty((3, k), np.float32),
               np.empty(k, np.float32))
        gather_frames(self.tables, prim, *out)
        return out

    def normals_at(self, prim):
        """(3, k) float32 unit geometric (winding) normals of triangles prim in the world."""
        return self.frames(prim)[3] if self.instanced else take_columns(self.normals, prim)

    def magnitude_at(self, prim):
        """(k,) float32 largest coordinate magnitude of triangles prim's corners in the world."""
        return self.frames(prim)[6] if self.instanced else np.take(self.magnitude, prim)

    def local(self, prim):
        """The table's rows of triangles prim (an instance's triangle: its mesh's row), for what is read per
        triangle (materials, holes, UVs)."""
        prim = np.asarray(prim)
        if not self.instanced:
            return prim
        count = max(self.triangle_count, 1)
        return np.where(prim < count, prim, prim % count).astype(prim.dtype)

    # --- queries -----------------------------------------------------------------

    def intersect(self, origins, directions, tmax=None):
        """Nearest hits. origins, directions (3, n) (directions unit); tmax None, a number or (n,)."""
        n = origins.shape[1]
        if n == 0 or self._scene is None:
            return Hits(np.full(n, -1, np.int64), np.full(n, np.inf, np.float32),
                        np.zeros(n, np.float32), np.zeros(n, np.float32))
        return self.intersect_rows(*self._prepare(origins, directions, tmax))

    def cut_out(self, cut, passes):
        """Let rays through holes: at a hit on a triangle that cut (nt,) marks, passes(prim, u, v) (the hits'
        triangles and barycentrics, (k,)) says whether the ray goes straight on (True) or stops there. Every
        query then sees through the holes: nearest hits are the first hit that stops a ray, and a shadow
        ray is blocked only by one."""
        cut = np.asarray(cut, bool)
        self._cut, self._passes = (cut, passes) if cut.any() else (None, None)

    def intersect_rows(self, o, d, t):
        """Nearest hits of rays given as Embree takes them: origins, directions (n, 3) float32 C-contiguous
        (directions unit) and tmax (n,) float32, which is overwritten."""
        if self._cut is None:
            return self._nearest(o, d, t)
        tmax = t.copy()
        return self._through_holes(o, d, tmax, self._nearest(o, d, t))

    def _nearest(self, o, d, t):
        n = len(o)
        if n == 0 or self._scene is None:
            return Hits(np.full(n, -1, np.int64), np.full(n, np.inf, np.float32),
                        np.zeros(n, np.float32), np.zeros(n, np.float32))
        parts = self._run(o, d, t, "INTERSECT")
        if self._native:
            return Hits(*(np.concatenate([p[i] for p in parts]) if len(parts) > 1 else parts[0][i]
                          for i in range(4)))
        if len(parts) == 1:
            p = parts[0]
            return Hits(prim=p["primID"].astype(np.int64), t=p["tfar"], u=p["u"], v=p["v"])
        return Hits(prim=np.concatenate([p["primID"] for p in parts]).astype(np.int64),
                    t=np.concatenate([p["tfar"] for p in parts]),
                    u=np.concatenate([p["u"] for p in parts]),
                    v=np.concatenate([p["v"] for p in parts]))

    def occluded(self, origins, directions, tmax=None):
        """True where something lies on the ray within (0, tmax). Same arguments as intersect."""
        n = origins.shape[1]
        if n == 0 or self._scene is None:
            return np.zeros(n, bool)
        return self.occluded_rows(*self._prepare(origins, directions, tmax))

    def occluded_rows(self, o, d, t):
        """occluded() of rays given as Embree takes them (see intersect_rows)."""
        n = len(o)
        if n == 0 or self._scene is None:
            return np.zeros(n, bool)
        tmax = t.copy() if self._cut is not None else t
        parts = self._run(o, d, t, "OCCLUDED")
        blocked = parts[0] if len(parts) == 1 else np.concatenate(parts)
        if not self._native:
            blocked = blocked == 0          # embreex: 0 where something is in the way, -1 where not
        if self._cut is not None:
            # something is in the way: is it all holes?
            again = np.flatnonzero(blocked)
            if len(again):
                blocked[again] = self.intersect_rows(o[again], d[again], tmax[again]).prim >= 0
        return blocked

    def _through_holes(self, o, d, tmax, hits):
        """The hits of rays (rows o, d, their tmax) that pass through the holes cut_out makes, from their first
        hits; after MAX_HOLES holes a ray stops at the next surface it meets."""
        prim, t, u, v = hits.prim.copy(), hits.t.copy(), hits.u.copy(), hits.v.copy()
        on = np.flatnonzero(prim >= 0)
        on = on[self._cut[self.local(prim[on])]]
        for _ in range(MAX_HOLES):
            if len(on) == 0:
                break
            on = on[self._passes(prim[on], u[on], v[on])]
            if len(on) == 0:
                break
            # on from just past the hole, by an offset that the coordinates' magnitude scales
            point = o[on] + d[on] * t[on, None]
            scale = np.maximum(self.magnitude_at(prim[on]), np.abs(point).max(axis=1))
            start = t[on] + np.float32(4 * OFFSET_SCALE) * scale
            left = tmax[on] - start
            gone = left <= 0.0
            prim[on[gone]] = -1
            on, start, left = on[~gone], start[~gone], left[~gone]
            origin = np.ascontiguousarray(o[on] + d[on] * start[:, None], np.float32)
            h = self._nearest(origin, np.ascontiguousarray(d[on]), np.ascontiguousarray(left, np.float32))
            prim[on], t[on], u[on], v[on] = h.prim, start + h.t, h.u, h.v
            on = on[h.prim >= 0]
            on = on[self._cut[self.local(prim[on])]]
        return Hits(prim=prim, t=t.astype(np.float32), u=u, v=v)

    def shadowed(self, points, prim, directions, distance):
        """True where something blocks the way from surface points (3, n) on triangles prim (n,) to the
        light points `distance` (n,) away along unit `directions` (3, n) (FAR: towards infinity).

        The ray starts just off the surface (offset_origins) and is aimed from
        there at the light point itself: along the original direction it would
        reach the light's plane early by the offset over the cosine there, and
        find the emitter's own surface (or the wall a light is flush with)
        in its way at grazing angles.
        """
        origins = self.offset_origins(points, prim, directions)
        finite = distance < np.float32(0.5 * FAR)
        to = points + directions * np.where(finite, distance, 0.0).astype(points.dtype) - origins
        length = np.sqrt(dot(to, to))
        aim = np.where(finite, to / np.where(length > 0.0, length, 1.0), directions)
        return self.occluded(origins, aim, np.where(finite, length, distance))

    def visible(self, a, na, b, nb):
        """(q,) True where nothing lies between surface points a and b (3, q) with normals na, nb (3, q).

        Both ends are lifted off their surfaces by LIFT_SHARE of the way
        between them, so that a gently curved surface (whose chord dips
        r^2 / 8R below it) does not hide its own points, while a wall standing
        on the surface does. (photon_map._wall_rays makes the same rays in a
        kernel, for an estimate's photons.)
        """
        gap = b - a
        lift = np.maximum(np.float32(LIFT_SHARE) * np.sqrt((gap * gap).sum(axis=0)),
                          np.float32(4 * OFFSET_SCALE) * np.maximum(np.abs(a).max(axis=0), np.abs(b).max(axis=0)))
        a, b = a + na * lift, b + nb * lift
        ab = b - a
        length = np.sqrt((ab * ab).sum(axis=0))
        return ~self.occluded(a.astype(np.float32), (ab / np.where(length > 0.0, length, 1.0)).astype(np.float32),
                              length.astype(np.float32))

    def _prepare(self, origins, directions, tmax):
        # embreex wants (n, 3) float32 rows
        o = np.ascontiguousarray(origins.T, dtype=np.float32)
        d = np.ascontiguousarray(directions.T, dtype=np.float32)
        n = len(o)
        if tmax is None:
            t = np.full(n, FAR, np.float32)
        else:
            t = np.minimum(np.broadcast_to(np.asarray(tmax, dtype=np.float32), (n,)), np.float32(FAR))
        return o, d, t

    def _run(self, o, d, t, query):
        n = len(o)
        count = max(1, min(4 * threads.WORKERS, -(-n // MIN_CHUNK)))
        bounds = np.linspace(0, n, count + 1).astype(np.int64)

        def one(i):
            a, b = bounds[i], bounds[i + 1]
            start, cpu = time.perf_counter(), time.thread_time()
            # embreex writes tfar in place, so each chunk passes its own slice.
            if self._native:
                out = (self._scene.intersect(o[a:b], d[a:b], t[a:b]) if query == "INTERSECT"
                       else self._scene.occluded(o[a:b], d[a:b], t[a:b]))
            elif query == "INTERSECT":
                out = self._scene.run(o[a:b], d[a:b], dists=t[a:b], output=1)
            else:
                out = self._scene.run(o[a:b], d[a:b], dists=t[a:b], query="OCCLUDED")
            seconds = time.perf_counter() - start
            with self._seconds_lock:
                self.seconds += seconds
            timing.add("embree", time.thread_time() - cpu)
            return out

        results = map_chunks(one, count)
        with self._seconds_lock:
            self.rays += int(n)
        return results

    # --- surface data at hits --------------------------------------------------------

    def hit_points(self, prim, u, v):
        """Hit positions (3, n) float32 from triangle indices and barycentrics u, v (n,).

        Interpolating the corners keeps the error at the rounding of the
        corners, where o + t d would add the error of t times the ray length.
        """
        # Hits are kept a little inside the triangle's edges (edge_margin): a hit
        # on a convex edge, rounded to the outside of the neighbouring face,
        # would start its next ray beyond that face, which the ray would then
        # meet from the wrong side (a photon leaking out of a closed box). Pulling
        # the point along its own triangle never crosses a wall standing on it
        # away from its edges, as a pull towards the centroid could.
        if self.instanced:
            v0, e1, e2, _, _, m, _ = self.frames(prim)
        else:
            v0, e1, e2, m = (take_columns(a, prim) for a in (self.v0, self.e1, self.e2, self.edge_margin))
        b1, b2 = np.maximum(u, m[1]), np.maximum(v, m[2])
        b0 = np.maximum(1.0 - u - v, m[0])
        scale = 1.0 / (b0 + b1 + b2)
        return v0 + (b1 * scale) * e1 + (b2 * scale) * e2

    def surface(self, prim, u, v, directions):
        """The Surface at hits on triangles prim (k,) with barycentrics u, v, met by rays along directions (3, k)."""
        points = self.hit_points(prim, u, v)
        if self.instanced:
            ng, cn = (np.ascontiguousarray(a) for a in self.frames(prim)[3:5])
            c0, c1, c2 = cn[0], cn[1], cn[2]
        else:
            ng = take_columns(self.normals, prim)
            c0, c1, c2 = (take_columns(c, prim) for c in self.corner_normals)
        front = dot(ng, directions) < 0.0
        ng *= np.where(front, np.float32(1.0), np.float32(-1.0))
        ns = (1.0 - u - v) * c0 + u * c1 + v * c2
        # Surfaces are two-sided: the shading normal turns to the viewer's side;
        # where interpolation cancels out (opposed corner normals) it is the face's.
        length = np.sqrt(dot(ns, ns))
        ok = length > 1e-6
        scale = np.where(dot(ns, ng) < 0.0, np.float32(-1.0), np.float32(1.0)) / np.where(ok, length, 1.0)
        ns = np.where(ok, ns * scale, ng)
        return Surface(prim=prim, points=points, ng=ng, ns=ns, front=front)

    def offset_origins(self, points, prim, toward):
        """Ray origins (3, n) just off the surface of triangle `prim` at `points`, on the side of `toward`.

        points (3, n) on the triangles, toward (3, n) the directions the new
        rays will take. The offset scales with the coordinates' magnitude (the
        precision float32 has there), not a fixed epsilon.
        """
        ng = self.normals_at(prim)
        magnitude = np.maximum(self.magnitude_at(prim), abs_max(points))
        step = np.where(dot(ng, toward) >= 0.0, np.float32(OFFSET_SCALE), np.float32(-OFFSET_SCALE)) * magnitude
        return points + ng * step.astype(points.dtype)
