"""Where rays cross the media's boundaries, and which media a point or a ray is in.

The meshes that bound media with no surface of their own are an Embree scene of their own, apart from the
surfaces': rays that find surfaces are traced as they are without media, and a segment found that way
is then followed through the boundaries it crosses (`crossings`). Surfaces whose material holds a medium
are crossed by the rays that pass through them (`through_surfaces`).
"""

import numpy as np

from ..rays.geometry import FAR, OFFSET_SCALE, Geometry
from .baking import densities_of
from .transport import crossing_tables, tables_of

# Boundaries a segment is followed through at most; the crossings beyond (a mesh folded on itself a
# thousand times along one ray) are left out.
MAX_CROSSINGS = 256

# A boundary within this share of the coordinates' magnitude of a segment's end is not crossed there
# (several times the ray offsets off surfaces, geometry.OFFSET_SCALE).
FLUSH_SCALE = 16.0 * OFFSET_SCALE

# The direction in which a point's media are found (an irrational one: no axis-aligned wall is met
# edge on).
_PROBE = np.array([0.5773502691896258, 0.5773502691896258, 0.5773502691896258]) + np.array([0.01, -0.013, 0.007])
_PROBE /= np.linalg.norm(_PROBE)


class MediaScene:
    """A scene's media as rays meet them: the boundaries' Embree scene, the coefficients as the kernels
    read them (tables), each material's medium (material_medium (m,) int64, -1 none) and the mask of the
    world's medium (world_mask: what every ray is in)."""

    def __init__(self, scene, geometry):
        media = scene.media
        self.media = media
        self.notes = []         # what was made for the media, for the render's log
        self.tables = tables_of(media, densities_of(scene, notes=self.notes))
        self.boundaries = Geometry(media.boundary_positions, media.boundary_triangles)
        self.boundary_medium = np.asarray(media.boundary_medium, np.int64)
        self.material_medium = np.full(len(scene.materials), -1, np.int64)
        self.material_medium[:len(media.material_medium)] = np.asarray(media.material_medium, np.int64)
        self.material_index = np.asarray(scene.material_index, np.int64)
        self.world_triangles = scene.world_triangles
        self.surfaces = geometry
        self.world_mask = np.int64(1) << np.int64(media.world) if media.world >= 0 else np.int64(0)
        self.has_medium_surfaces = bool(np.any(self.material_medium[self.material_index[:self.world_triangles]] >= 0)) \
            if self.world_triangles else False

    def crossings(self, o, d, tmax):
        """The boundaries each segment crosses, from origins o along unit directions d (3, n) to tmax (n,):
        CrossingTables, in order along each segment."""
        n = o.shape[1]
        rays, ts, media, enters = [], [], [], []
        if n and self.boundaries.triangle_count:
            o64 = np.asarray(o, np.float64)
            d64 = np.asarray(d, np.float64)
            tmax = np.minimum(np.asarray(tmax, np.float64), FAR)
            live = np.arange(n)
            t0 = np.zeros(n)
            for _ in range(MAX_CROSSINGS):
                if len(live) == 0:
                    break
                start = o64[:, live] + d64[:, live] * t0[live]
                left = tmax[live] - t0[live]
                hits = self.boundaries.intersect(start.astype(np.float32), d[:, live].astype(np.float32),
                                                 np.maximum(left, 0.0).astype(np.float32))
                # a boundary flush with the surface the segment ends on (a fog cube the size of its room) is
                # not crossed there: the ray stays on its side, as the rays that leave the surface do
                flush = FLUSH_SCALE * np.maximum(np.abs(start + d64[:, live] * left).max(axis=0), 1e-30)
                ok = (hits.prim >= 0) & (hits.t < np.where(left < 0.5 * FAR, left - flush, left))
                live, prim, t = live[ok], hits.prim[ok], hits.t[ok].astype(np.float64)
                if len(live) == 0:
                    break
                ng = self.boundaries.normals[:, prim]
                rays.append(live)
                ts.append(t0[live] + t)
                media.append(self.boundary_medium[prim])
                enters.append((ng * d[:, live]).sum(axis=0) < 0.0)
                # on from just past the boundary (by its float32 precision there)
                point = start[:, ok] + d64[:, live] * t
                step = 4.0 * OFFSET_SCALE * np.maximum(np.abs(point).max(axis=0),
                                                       self.boundaries.magnitude_at(prim).astype(np.float64))
                t0[live] = t0[live] + t + step
        origin, direction = np.asarray(o, np.float64), np.asarray(d, np.float64)
        if not rays:
            return crossing_tables(np.zeros(n + 1), np.zeros(0), np.zeros(0), np.zeros(0), origin, direction)
        ray = np.concatenate(rays)
        t = np.concatenate(ts)
        order = np.lexsort((t, ray))
        start = np.zeros(n + 1, np.int64)
        np.cumsum(np.bincount(ray, minlength=n), out=start[1:])
        return crossing_tables(start, t[order], np.concatenate(media)[order], np.concatenate(enters)[order], origin,
                               direction)

    def masks_at(self, points):
        """(n,) int64: the media each point (3, n) is in (the world's, and each medium whose nearest
        boundary along a fixed direction is met from inside)."""
        points = np.asarray(points, np.float64).reshape(3, -1)
        n = points.shape[1]
        masks = np.full(n, self.world_mask, np.int64)
        d = np.repeat(_PROBE[:, None], n, axis=1).astype(np.float32)
        decided = np.zeros((n, len(self.media)), bool)
        found = self.crossings(points.astype(np.float32), d, np.full(n, FAR))
        if len(found.t):
            ray = np.repeat(np.arange(n), np.diff(found.start))
            # each (point, medium)'s nearest crossing (they are in order along each ray)
            pair = ray * len(self.media) + found.medium
            _, first = np.unique(pair, return_index=True)
            decided.reshape(-1)[pair[first]] = True
            inside = first[~found.enter[first]]
            np.bitwise_or.at(masks, ray[inside], np.left_shift(np.int64(1), found.medium[inside]))
        if self.has_medium_surfaces:
            # surfaces that hold a medium: the nearest of each such medium's, along the same direction
            o = points.astype(np.float32)
            live = np.arange(n)
            for _ in range(MAX_CROSSINGS):
                if len(live) == 0:
                    break
                hits = self.surfaces.intersect(o[:, live], d[:, live])
                ok = hits.prim >= 0
                live, prim = live[ok], hits.prim[ok]
                if len(live) == 0:
                    break
                t = hits.t[ok]
                medium = self.medium_of(prim)
                ng = self.surfaces.normals_at(prim)
                leave = (ng * d[:, live]).sum(axis=0) > 0.0
                for i, m, out in zip(live, medium, leave):
                    if m >= 0 and not decided[i, m]:
                        decided[i, m] = True
                        if out:
                            masks[i] |= np.int64(1) << np.int64(m)
                point = o[:, live] + d[:, live] * t
                step = np.float32(4.0 * OFFSET_SCALE) * np.maximum(np.abs(point).max(axis=0),
                                                                   self.surfaces.magnitude_at(prim))
                o[:, live] = point + d[:, live] * step
        return masks

    def medium_of(self, prim):
        """(k,) int64: the medium inside the surface of each triangle prim (k,) (-1 none)."""
        prim = np.asarray(prim, np.int64)
        ok = (prim >= 0) & (prim < self.world_triangles)
        out = np.full(len(prim), -1, np.int64)
        out[ok] = self.material_medium[self.material_index[prim[ok]]]
        return out

    def through_surfaces(self, masks, prim, d_in, d_out):
        """The masks (k,) of rays that met triangles prim (k,) travelling along d_in and leave along d_out
        (3, k): a ray that passed through a surface holding a medium is in it after, if it came in by the
        front side, and out of it if by the back."""
        if not self.has_medium_surfaces or len(prim) == 0:
            return masks
        medium = self.medium_of(prim)
        on = np.flatnonzero(medium >= 0)
        if len(on) == 0:
            return masks
        ng = self.surfaces.normals_at(prim[on]).astype(np.float64)
        before = (ng * d_in[:, on]).sum(axis=0)
        after = (ng * d_out[:, on]).sum(axis=0)
        passed = (before < 0.0) == (after < 0.0)
        bit = np.int64(1) << medium[on]
        out = np.array(masks, np.int64, copy=True)
        enter = passed & (before < 0.0)
        leave = passed & ~(before < 0.0)
        out[on[enter]] |= bit[enter]
        out[on[leave]] &= ~bit[leave]
        return out
