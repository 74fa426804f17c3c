"""The beam radiance estimate (Jarosz, Zwicker and Jensen 2008): the light that the photons of a volume map
scatter towards a ray, summed along the ray, compiled.

Each photon is a sphere of its own radius (the distance to its k-th nearest neighbour in the map, at
most the pass's search radius); a ray gathers every photon whose sphere it passes through, weighted by a
2D kernel of its distance to the ray over the sphere's cross-section, the transmittance from the ray's
start to the photon's place along it, and the phase function there between the photon's direction and
the ray's. The photons are found by walking the map's kd-tree along the ray, each node's half-space
widened by the largest radius of its photons.
"""

import math
from collections import namedtuple

import numpy as np

from ..kernels.jit import compiled
from ..rays.geometry import FAR
from ..media.transport import depth_from, example_crossings, example_tables, phase_at, transmittance_to
from .kdtree import STACK, _node_range, example_tree
from .photon_map import decode_octahedral

# A volume map as the estimate reads it: its tree (KdTables), and per photon power and direction of travel
# (3, n) float32, radius (n,) float64 and indirect (n,) uint8; per node of the tree (inner nodes, then the
# leaves below the deepest) the largest radius of its photons, reach (nodes,) float64.
BeamMap = namedtuple("BeamMap", "tree power direction radius indirect reach")

# Where a medium's density varies, the optical depth along a ray is kept at this many points evenly along
# its span through the media's boundaries, and a photon's transmittance is integrated on from the nearest
# before it (not from the ray's start, through every cell of the density's lattice on the way).
ANCHORS = 32


def beam_map(photon_map, k, max_radius):
    """The volume map `photon_map` as the estimate reads it, its photons' radii from their k nearest."""
    n = len(photon_map)
    if n == 0:
        radius = np.zeros(0)
    else:
        dist, _ = photon_map.tree.query(photon_map.position.astype(np.float64), min(int(k) + 1, n), max_radius)
        radius = np.where(np.isfinite(dist[:, -1]), dist[:, -1], max_radius)
        radius = np.maximum(radius, 1e-4 * max_radius)
    tables = photon_map.tree.tables
    radius = np.ascontiguousarray(radius, np.float64)
    reach = np.zeros(2 * max(len(tables.split), 1) + 1, np.float64)
    _reaches(n, tables.leaf, radius, reach)
    return BeamMap(tables, photon_map.power, np.ascontiguousarray(decode_octahedral(photon_map.direction), np.float32),
                   radius, photon_map.indirect, reach)


@compiled(examples=lambda: [(4, 16, np.ones(4), np.zeros(3))])
def _reaches(n, leaf, radius, reach):
    """reach[node]: the largest radius of the photons of each node of the implicit tree over n points."""
    for node in range(reach.shape[0]):
        lo, hi = _node_range(node, n)
        best = 0.0
        for j in range(lo, hi):
            best = max(best, radius[j])
        reach[node] = best


def _beam_examples():
    tree = example_tree()
    n = len(tree)
    bm = BeamMap(tree.tables, np.zeros((3, n), np.float32), np.zeros((3, n), np.float32), np.ones(n),
                 np.zeros(n, np.uint8), np.ones(2 * len(tree.tables.split) + 1))
    column = lambda: np.zeros((3, 1), np.float32)
    return [(bm, True, example_tables(), example_crossings(), np.zeros(1, np.int64), column(), column(),
             np.ones(1), column())]


@compiled(allocates=True, examples=_beam_examples)
def beam_estimate(bm, only_indirect, media, crossings, masks, o, d, tmax, out):
    """Add to out (3, n) the radiance the photons of bm (BeamMap; with only_indirect, those marked
    indirect alone) scatter towards the start of each ray o, d (3, n) within tmax (n,). crossings and
    masks (n,): the rays' media (transport)."""
    tree = bm.tree
    points, split, axes, leaf = tree.points, tree.split, tree.axes, tree.leaf
    total = points.shape[1]
    nodes = np.empty((STACK, 3), np.int64)
    spans = np.empty((STACK, 2), np.float64)
    varies = media.gridded[0] != 0
    anchor_depth = np.zeros((ANCHORS + 1, 3), np.float64)
    anchor_at = np.zeros((ANCHORS + 1, 2), np.int64)        # the mask there, the next crossing's index
    for i in range(o.shape[1]):
        if total == 0:
            break
        ox, oy, oz = np.float64(o[0, i]), np.float64(o[1, i]), np.float64(o[2, i])
        dx, dy, dz = np.float64(d[0, i]), np.float64(d[1, i]), np.float64(d[2, i])
        end = tmax[i]
        step = 0.0
        if varies:
            first, last = crossings.start[i], crossings.start[i + 1]
            # (a ray that leaves the scene: to its last boundary, beyond which no density varies)
            span = end if end < 0.5 * FAR else (min(end, crossings.t[last - 1]) if last > first else 0.0)
            step = span / ANCHORS
            anchor_at[0, 0], anchor_at[0, 1] = masks[i], first
            anchor_depth[0, 0] = anchor_depth[0, 1] = anchor_depth[0, 2] = 0.0
            for k in range(1, ANCHORS + 1):
                dk, mk, jk = depth_from(media, crossings, i, anchor_at[k - 1, 1], anchor_at[k - 1, 0], (k - 1) * step,
                                        k * step)
                anchor_depth[k, 0] = anchor_depth[k - 1, 0] + dk[0]
                anchor_depth[k, 1] = anchor_depth[k - 1, 1] + dk[1]
                anchor_depth[k, 2] = anchor_depth[k - 1, 2] + dk[2]
                anchor_at[k, 0], anchor_at[k, 1] = mk, jk
        r0 = r1 = r2 = 0.0
        nodes[0, 0], nodes[0, 1], nodes[0, 2] = 0, 0, total
        spans[0, 0], spans[0, 1] = 0.0, end
        top = 1
        while top > 0:
            top -= 1
            node, lo, hi = nodes[top, 0], nodes[top, 1], nodes[top, 2]
            ta, tb = spans[top, 0], spans[top, 1]
            if hi - lo <= leaf:
                for j in range(lo, hi):
                    if only_indirect and bm.indirect[j] == 0:
                        continue
                    vx = np.float64(points[0, j]) - ox
                    vy = np.float64(points[1, j]) - oy
                    vz = np.float64(points[2, j]) - oz
                    along = vx * dx + vy * dy + vz * dz
                    if not (along > 0.0 and along < end):
                        continue
                    r = bm.radius[j]
                    d2 = vx * vx + vy * vy + vz * vz - along * along
                    if not d2 < r * r:
                        continue
                    s = 1.0 - d2 / (r * r)
                    kernel = 3.0 / math.pi * s * s / (r * r)     # Silverman's 2D kernel, over the disc
                    if varies:
                        k = min(int(along / step), ANCHORS) if step > 0.0 else ANCHORS
                        dk, mask, _ = depth_from(media, crossings, i, anchor_at[k, 1], anchor_at[k, 0], k * step,
                                                 along)
                        tr = (math.exp(-(anchor_depth[k, 0] + dk[0])), math.exp(-(anchor_depth[k, 1] + dk[1])),
                              math.exp(-(anchor_depth[k, 2] + dk[2])))
                    else:
                        tr, mask = transmittance_to(media, crossings, i, masks[i], along)
                    cos = -(bm.direction[0, j] * dx + bm.direction[1, j] * dy + bm.direction[2, j] * dz)
                    w = kernel * phase_at(media, mask, cos, ox + along * dx, oy + along * dy, oz + along * dz)
                    r0 += w * tr[0] * bm.power[0, j]
                    r1 += w * tr[1] * bm.power[1, j]
                    r2 += w * tr[2] * bm.power[2, j]
                continue
            axis = axes[node]
            s = np.float64(split[node])
            oa = ox if axis == 0 else (oy if axis == 1 else oz)
            da = dx if axis == 0 else (dy if axis == 1 else dz)
            mid = lo + (hi - lo) // 2
            # the child below the plane holds points at or below s: the ray comes within a radius of its
            # photons (at most wl) only where its coordinate is below s + wl; the one above, above s - wu
            wl, wu = bm.reach[2 * node + 1], bm.reach[2 * node + 2]
            if da > 0.0:
                la, lb = ta, min(tb, (s + wl - oa) / da)
                ua, ub = max(ta, (s - wu - oa) / da), tb
            elif da < 0.0:
                la, lb = max(ta, (s + wl - oa) / da), tb
                ua, ub = ta, min(tb, (s - wu - oa) / da)
            else:
                la, lb = (ta, tb) if oa <= s + wl else (1.0, 0.0)
                ua, ub = (ta, tb) if oa >= s - wu else (1.0, 0.0)
            if ub >= ua and top < STACK:
                nodes[top, 0], nodes[top, 1], nodes[top, 2] = 2 * node + 2, mid, hi
                spans[top, 0], spans[top, 1] = ua, ub
                top += 1
            if lb >= la and top < STACK:
                nodes[top, 0], nodes[top, 1], nodes[top, 2] = 2 * node + 1, lo, mid
                spans[top, 0], spans[top, 1] = la, lb
                top += 1
        out[0, i] += r0
        out[1, i] += r1
        out[2, i] += r2
