"""The compiled kd-tree of the photon maps: its build and k-nearest queries (photon_map.py fuses its estimate with them).

The tree is implicit: node i has children 2i + 1 and 2i + 2, and covers a
range of the points that follows from i alone (the root covers all n; a node
over [lo, hi) splits at mid = lo + (hi - lo) // 2, its left child over
[lo, mid), its right over [mid, hi)). A node over more than LEAF points is
split at the median along its box's widest axis; the build reorders the
points (and reports the order) so that every node's points are contiguous,
and keeps per inner node only the split coordinate and the axis: 5 bytes for
every LEAF / 2 to LEAF points. Queries descend nearer child first and skip a subtree whose
splitting plane is farther than the k-th nearest found so far.
"""

import functools
import math
from collections import namedtuple

import numpy as np
from numba import prange

from ..kernels.jit import compiled

# Points per leaf. Measured in one run on 1.5 M points on the faces of a cube, 1e5 queries, one
# thread (build s; query s at k = 50 and at k = 100): 4 points 0.54, 0.99, 1.80; 8: 0.49, 0.72,
# 1.67; 16: 0.46, 0.71, 1.60; 32: 0.41, 0.71, 1.57 (scipy's cKDTree, leaves of 16: 0.44, 1.22, 2.43).
LEAF = 16

# Depth of the stack a query keeps: twice the deepest tree (2^60 points).
STACK = 128

# A tree as the kernels read it (KdTree.tables): points (3, n) float32 in tree order, split (inner,)
# float32 and axes (inner,) uint8 per inner node, leaf the points per leaf.
KdTables = namedtuple("KdTables", "points split axes leaf")
# One query's scratch (new_scratch): dist (k,) float64 and index (k,) int64 of the nearest found, and the
# stack of nodes (STACK, 3) int64 (node, lo, hi) with their planes' bounds (STACK,) float64.
Scratch = namedtuple("Scratch", "dist index nodes bounds")


@functools.cache
def example_tree():
    """A small KdTree, for kernels' examples."""
    return KdTree(np.zeros((3, 2 * LEAF), np.float32), parallel=False)


def _build_examples():
    n = 2 * LEAF
    return [(np.zeros((3, n), np.float32), np.arange(n, dtype=np.int64), np.zeros(n, np.float32),
             np.zeros(n, np.uint8), LEAF)]


def _query_examples(chunk=()):
    tables = example_tree().tables
    return [(tables, np.zeros((3, 1), np.float64), 1, 1.0, skips, np.empty((1, 1), np.float64),
             np.empty((1, 1), np.int64)) + chunk for skips in (np.zeros(0, np.int64), np.zeros(1, np.int64))]


@compiled(examples=lambda: [(2 * LEAF, LEAF)])
def _depth(n, leaf):
    """Levels of inner nodes of a tree over n points."""
    d = 0
    size = n
    while size > leaf:
        size = (size + 1) // 2
        d += 1
    return d


@compiled(inline="always")
def _node_range(node, n):
    """[lo, hi) of node `node` in a tree over n points."""
    path = node + 1
    levels = 0
    while (path >> levels) > 1:
        levels += 1
    lo = 0
    hi = n
    for level in range(levels - 1, -1, -1):
        mid = lo + (hi - lo) // 2
        if (path >> level) & 1:
            lo = mid
        else:
            hi = mid
    return lo, hi


@compiled()
def _select(points, order, axis, lo, hi, kth):
    """Reorder points[:, lo:hi] (and order alike) so that the kth is where it would be if sorted along axis,
    with none greater before it and none smaller after it (Hoare's selection, median-of-three pivots)."""
    left = lo
    right = hi - 1
    while right > left:
        a = points[axis, left]
        b = points[axis, (left + right) // 2]
        c = points[axis, right]
        pivot = max(min(a, b), min(max(a, b), c))
        i = left
        j = right
        while i <= j:
            while points[axis, i] < pivot:
                i += 1
            while points[axis, j] > pivot:
                j -= 1
            if i <= j:
                for r in range(3):
                    t = points[r, i]
                    points[r, i] = points[r, j]
                    points[r, j] = t
                t2 = order[i]
                order[i] = order[j]
                order[j] = t2
                i += 1
                j -= 1
        if kth <= j:
            right = j
        elif kth >= i:
            left = i
        else:
            return


@compiled()
def _split_node(points, order, split, axes, node, leaf):
    n = points.shape[1]
    lo, hi = _node_range(node, n)
    if hi - lo <= leaf:
        return
    best_axis = 0
    best = -1.0
    for r in range(3):
        low = points[r, lo]
        high = low
        for j in range(lo + 1, hi):
            v = points[r, j]
            if v < low:
                low = v
            elif v > high:
                high = v
        if high - low > best:
            best = high - low
            best_axis = r
    mid = lo + (hi - lo) // 2
    _select(points, order, best_axis, lo, hi, mid)
    split[node] = points[best_axis, mid]
    axes[node] = best_axis


@compiled(examples=_build_examples)
def _build_serial(points, order, split, axes, leaf):
    for level in range(_depth(points.shape[1], leaf)):
        for node in range((1 << level) - 1, (1 << (level + 1)) - 1):
            _split_node(points, order, split, axes, node, leaf)


@compiled(parallel=True, examples=_build_examples)
def _build_parallel(points, order, split, axes, leaf):
    for level in range(_depth(points.shape[1], leaf)):
        first = (1 << level) - 1
        for j in prange(1 << level):
            _split_node(points, order, split, axes, first + j, leaf)


@compiled(inline="always")
def _sift_down(dist, index, size, d2, i):
    """Put (d2, i) at the root of the max-heap dist/index of `size` entries and sift it down to its place."""
    j = 0
    while True:
        c = 2 * j + 1
        if c >= size:
            break
        if c + 1 < size and dist[c + 1] > dist[c]:
            c += 1
        if dist[c] <= d2:
            break
        dist[j] = dist[c]
        index[j] = index[c]
        j = c
    dist[j] = d2
    index[j] = i


@compiled(inline="always")
def _heap_push(dist, index, count, k, d2, i):
    """Offer (d2, i) to the max-heap dist/index of `count` entries (at most k); returns the new count."""
    if count == k:
        if d2 < dist[0]:
            _sift_down(dist, index, k, d2, i)   # in place of the largest
        return count
    # a new leaf, sifted up
    j = count
    while j > 0:
        parent = (j - 1) // 2
        if dist[parent] >= d2:
            break
        dist[j] = dist[parent]
        index[j] = index[parent]
        j = parent
    dist[j] = d2
    index[j] = i
    return count + 1


@compiled(inline="always")
def _heap_sort(dist, index, count):
    """Sort the max-heap's `count` entries ascending, in place."""
    for end in range(count - 1, 0, -1):
        d, i = dist[end], index[end]
        dist[end], index[end] = dist[0], index[0]
        _sift_down(dist, index, end, d, i)


@compiled(inline="always", allocates=True)
def new_scratch(k):
    """Scratch for one query of up to k points at a time (Scratch)."""
    return Scratch(np.empty(k, np.float64), np.empty(k, np.int64), np.empty((STACK, 3), np.int64),
                   np.empty(STACK, np.float64))


@compiled()
def knn(tree, qx, qy, qz, k, r2max, skip, scratch):
    """The k nearest points of tree (KdTables) closer than sqrt(r2max) to (qx, qy, qz) (float64), leaving
    out point `skip` (-1: none), into scratch.dist (their squared distances) and scratch.index, nearest
    first; returns how many were found. scratch is new_scratch's, of at least k points.
    """
    points, split, axes, leaf = tree.points, tree.split, tree.axes, tree.leaf
    dist, index, nodes, bounds = scratch.dist, scratch.index, scratch.nodes, scratch.bounds
    count = 0
    if k <= 0 or not (math.isfinite(qx) and math.isfinite(qy) and math.isfinite(qz)):
        return 0                               # nothing wanted, or no place to search from
    nodes[0, 0] = 0
    nodes[0, 1] = 0
    nodes[0, 2] = points.shape[1]
    bounds[0] = 0.0
    top = 1
    while top > 0:
        top -= 1
        bound = bounds[top]
        worst = dist[0] if count == k else r2max
        if bound >= worst:
            continue
        node = nodes[top, 0]
        lo = nodes[top, 1]
        hi = nodes[top, 2]
        if hi - lo <= leaf:
            for j in range(lo, hi):
                dx = np.float64(points[0, j]) - qx
                dy = np.float64(points[1, j]) - qy
                dz = np.float64(points[2, j]) - qz
                d2 = dx * dx + dy * dy + dz * dz
                if d2 < worst and j != skip:
                    count = _heap_push(dist, index, count, k, d2, j)
                    worst = dist[0] if count == k else r2max
            continue
        axis = axes[node]
        q = qx if axis == 0 else (qy if axis == 1 else qz)
        diff = q - np.float64(split[node])
        mid = lo + (hi - lo) // 2
        # the far child goes onto the stack first, so that the near one is searched first
        if diff < 0.0:
            far, far_lo, far_hi, near, near_lo, near_hi = 2 * node + 2, mid, hi, 2 * node + 1, lo, mid
        else:
            far, far_lo, far_hi, near, near_lo, near_hi = 2 * node + 1, lo, mid, 2 * node + 2, mid, hi
        nodes[top, 0] = far
        nodes[top, 1] = far_lo
        nodes[top, 2] = far_hi
        bounds[top] = max(bound, diff * diff)
        nodes[top + 1, 0] = near
        nodes[top + 1, 1] = near_lo
        nodes[top + 1, 2] = near_hi
        bounds[top + 1] = bound
        top += 2
    _heap_sort(dist, index, count)
    return count


@compiled(allocates=True)
def _query_range(tree, queries, k, r2max, skips, out_dist, out_index, a, b):
    n = tree.points.shape[1]
    scratch = new_scratch(k)
    for i in range(a, b):
        skip = skips[i] if skips.shape[0] else -1
        count = knn(tree, queries[0, i], queries[1, i], queries[2, i], k, r2max, skip, scratch)
        for j in range(count):
            out_dist[i, j] = math.sqrt(scratch.dist[j])
            out_index[i, j] = scratch.index[j]
        for j in range(count, k):
            out_dist[i, j] = np.inf
            out_index[i, j] = n


@compiled(allocates=True, examples=_query_examples)
def _query_serial(tree, queries, k, r2max, skips, out_dist, out_index):
    _query_range(tree, queries, k, r2max, skips, out_dist, out_index, 0, queries.shape[1])


@compiled(parallel=True, examples=lambda: _query_examples((256,)))
def _query_parallel(tree, queries, k, r2max, skips, out_dist, out_index, chunk):
    q = queries.shape[1]
    for c in prange((q + chunk - 1) // chunk):
        _query_range(tree, queries, k, r2max, skips, out_dist, out_index, c * chunk, min(q, (c + 1) * chunk))


class KdTree:
    """A kd-tree over points (3, n) float32. It holds them reordered (`points`), and `order` (n,) says where
    each came from: points[:, j] is the input's column order[j]. Indices it returns are into `points`."""

    def __init__(self, points, parallel=True):
        points = np.array(points, np.float32, order="C", copy=True)
        n = points.shape[1]
        self.leaf = LEAF
        inner = max(1, (1 << _depth(n, LEAF)) - 1)
        self.split = np.zeros(inner, np.float32)
        self.axes = np.zeros(inner, np.uint8)
        self.order = np.arange(n, dtype=np.int64)
        if n:
            (_build_parallel if parallel else _build_serial)(points, self.order, self.split, self.axes, self.leaf)
        self.points = points

    def __len__(self):
        return self.points.shape[1]

    @property
    def tables(self):
        """The tree as the kernels read it (KdTables)."""
        return KdTables(self.points, self.split, self.axes, self.leaf)

    @property
    def nbytes(self):
        return self.points.nbytes + self.split.nbytes + self.axes.nbytes + (
            0 if self.order is None else self.order.nbytes)

    def query(self, queries, k, max_radius, skips=None, parallel=True):
        """(dist (q, k) float64, index (q, k) int64) of the k nearest points to queries (3, q) closer than
        max_radius, nearest first; missing neighbours have distance inf and index len(self). skips (q,):
        a point index each query leaves out. parallel: on numba's threads (never from a batch thread)."""
        queries = np.ascontiguousarray(queries, np.float64)
        k = int(k)
        q = queries.shape[1]
        dist = np.empty((q, k), np.float64)
        index = np.empty((q, k), np.int64)
        skips = np.zeros(0, np.int64) if skips is None else np.ascontiguousarray(skips, np.int64)
        r2 = float(max_radius) ** 2
        if parallel:
            _query_parallel(self.tables, queries, k, r2, skips, dist, index, 256)
        else:
            _query_serial(self.tables, queries, k, r2, skips, dist, index)
        return dist, index
