"""Media whose density varies, compiled: a density on a lattice of points (scene.media.DensityGrid),
trilinear between them, and what transport needs of it along a ray: the density at a point, its integral
over a stretch of the ray, and where that integral reaches a given depth.

Along a line, a trilinear density is a polynomial of degree three within each cell of its lattice, so
Simpson's rule over the stretch of the line in one cell is exact: a ray's optical depth is summed cell by
cell as the line crosses them (a 3D DDA), with no sampling noise and no step to choose (tracking against a
majorant would give the same expectation, with noise). Where the optical depth reaches a flight's target
inside a cell, the point is found by Newton's method on that cell's polynomial, kept within the cell by
bisection. Two varying media that overlap on one stretch are each integrated over their own cells; a
flight through both is found by bisection on the sum.
"""

import math

import numpy as np

from ..kernels.jit import compiled

# A stretch of a ray crosses at most this many cells of one lattice (the walk's bound: a lattice of n
# points per axis is crossed in at most the sum of its sides' cells plus a few).
MAX_WALK = 4096

# Newton's steps (each within the cell's bisection bracket) for a flight's end inside a cell, and
# bisection's steps over a stretch where two varying media overlap.
NEWTON_STEPS = 24
BISECTION_STEPS = 60

# How far outside its box (in cells) a point is still on it: where a stretch clipped to the box ends, its
# end's coordinates are rounded.
EDGE = 1e-6


def lattice_tables(grids):
    """(matrix (G, 12) float64: the rebased world -> lattice coordinates (point (i, j, k) at integers),
    dims (G, 3) int64, base (G,) int64 into voxels, voxels (V,) float32) of scene.media.DensityGrids."""
    count = len(grids)
    matrix = np.zeros((count, 12), np.float64)
    dims = np.ones((count, 3), np.int64)
    base = np.zeros(count, np.int64)
    parts, at = [], 0
    for k, grid in enumerate(grids):
        values = np.ascontiguousarray(grid.values, np.float32)
        n = np.array(values.shape, np.float64)
        scale = np.diag(np.concatenate([n - 1.0, [1.0]]))
        matrix[k] = (scale @ np.linalg.inv(np.asarray(grid.to_world, np.float64)))[:3].ravel()
        dims[k] = values.shape
        base[k] = at
        parts.append(values.ravel())
        at += values.size
    voxels = np.concatenate(parts) if parts else np.zeros(0, np.float32)
    return matrix, dims, base, np.ascontiguousarray(voxels, np.float32)


@compiled(inline="always")
def _lattice_point(media, k, x, y, z):
    m = media.grid_matrix[k]
    return (m[0] * x + m[1] * y + m[2] * z + m[3], m[4] * x + m[5] * y + m[6] * z + m[7],
            m[8] * x + m[9] * y + m[10] * z + m[11])


@compiled(inline="always")
def _lattice_direction(media, k, x, y, z):
    m = media.grid_matrix[k]
    return m[0] * x + m[1] * y + m[2] * z, m[4] * x + m[5] * y + m[6] * z, m[8] * x + m[9] * y + m[10] * z


@compiled(inline="always")
def _trilinear(media, k, gx, gy, gz):
    """Lattice k's density at lattice coordinates (gx, gy, gz): trilinear, 0 outside its box (a point
    within EDGE of it, where a walk's stretch ends on the box, is on it)."""
    nx, ny, nz = media.grid_dims[k, 0], media.grid_dims[k, 1], media.grid_dims[k, 2]
    if not (gx >= -EDGE and gy >= -EDGE and gz >= -EDGE and gx <= nx - 1 + EDGE and gy <= ny - 1 + EDGE
            and gz <= nz - 1 + EDGE):
        return 0.0
    gx, gy, gz = min(max(gx, 0.0), nx - 1.0), min(max(gy, 0.0), ny - 1.0), min(max(gz, 0.0), nz - 1.0)
    i = min(int(gx), nx - 2)
    j = min(int(gy), ny - 2)
    m = min(int(gz), nz - 2)
    fx, fy, fz = gx - i, gy - j, gz - m
    v = media.voxels
    at = media.grid_base[k] + (i * ny + j) * nz + m
    row, slab = nz, ny * nz
    c00 = v[at] + fz * (v[at + 1] - v[at])
    c01 = v[at + row] + fz * (v[at + row + 1] - v[at + row])
    c10 = v[at + slab] + fz * (v[at + slab + 1] - v[at + slab])
    c11 = v[at + slab + row] + fz * (v[at + slab + row + 1] - v[at + slab + row])
    c0 = c00 + fy * (c01 - c00)
    c1 = c10 + fy * (c11 - c10)
    return c0 + fx * (c1 - c0)


@compiled(inline="always")
def density_at(media, m, x, y, z):
    """Medium m's density at the rebased world point (x, y, z): 1 for a homogeneous medium."""
    k = media.grid[m]
    if k < 0:
        return 1.0
    gx, gy, gz = _lattice_point(media, k, x, y, z)
    return _trilinear(media, k, gx, gy, gz)


@compiled(inline="always")
def box_span(g0, gd, n, a, b):
    """The part of [a, b] where g0 + t gd (3-tuples) is within the lattice box [0, n - 1] per axis."""
    for axis in range(3):
        p, v, hi = g0[axis], gd[axis], n[axis] - 1.0
        if v == 0.0:
            if p < 0.0 or p > hi:
                return 1.0, 0.0
            continue
        t0, t1 = (0.0 - p) / v, (hi - p) / v
        if t0 > t1:
            t0, t1 = t1, t0
        a, b = max(a, t0), min(b, t1)
    return a, b


@compiled(inline="always")
def _cell_end(g0, gd, t):
    """Where the line g0 + t gd leaves the lattice cell it is in just after t."""
    end = math.inf
    for axis in range(3):
        v = gd[axis]
        if v == 0.0:
            continue
        p = g0[axis] + t * v
        edge = math.floor(p) + 1.0 if v > 0.0 else math.ceil(p) - 1.0
        end = min(end, (edge - g0[axis]) / v)
    return max(end, t + 1e-12 * (1.0 + abs(t)))


@compiled(inline="always")
def line(media, k, ox, oy, oz, dx, dy, dz):
    g0 = _lattice_point(media, k, ox, oy, oz)
    gd = _lattice_direction(media, k, dx, dy, dz)
    n = (np.float64(media.grid_dims[k, 0]), np.float64(media.grid_dims[k, 1]), np.float64(media.grid_dims[k, 2]))
    return g0, gd, n


@compiled(inline="always")
def _at(media, k, g0, gd, t):
    return _trilinear(media, k, g0[0] + t * gd[0], g0[1] + t * gd[1], g0[2] + t * gd[2])


@compiled(inline="always")
def integral(media, k, ox, oy, oz, dx, dy, dz, a, b):
    """The integral of lattice k's density along o + t d over t in [a, b]: exact, cell by cell."""
    g0, gd, n = line(media, k, ox, oy, oz, dx, dy, dz)
    a, b = box_span(g0, gd, n, a, b)
    if not b > a:
        return 0.0
    total = 0.0
    t = a
    f = _at(media, k, g0, gd, t)
    for _ in range(MAX_WALK):
        end = min(_cell_end(g0, gd, t), b)
        fm = _at(media, k, g0, gd, 0.5 * (t + end))
        fe = _at(media, k, g0, gd, end)
        total += (end - t) * (f + 4.0 * fm + fe) * (1.0 / 6.0)
        if end >= b:
            break
        t, f = end, fe
    return total


@compiled(inline="always")
def _within_cell(media, k, g0, gd, t, end, f, h, s, want):
    """The u in [t, end] (one cell) where h (u - t) + s * (the density's integral from t to u) = want, f
    the density at t (h, s >= 0: a constant extinction and the varying one's coefficient)."""
    lo, hi = t, end
    u = t + (end - t) * 0.5
    for _ in range(NEWTON_STEPS):
        fu = _at(media, k, g0, gd, u)
        fm = _at(media, k, g0, gd, 0.5 * (t + u))
        value = h * (u - t) + s * (u - t) * (f + 4.0 * fm + fu) * (1.0 / 6.0) - want
        if value > 0.0:
            hi = u
        else:
            lo = u
        slope = h + s * fu
        step = u - value / slope if slope > 0.0 else 0.5 * (lo + hi)
        if not (step > lo and step < hi):
            step = 0.5 * (lo + hi)
        if abs(step - u) <= 1e-12 * (1.0 + abs(u)):
            return step
        u = step
    return u


@compiled(inline="always")
def reach(media, k, ox, oy, oz, dx, dy, dz, a, b, h, s, want):
    """The t in [a, b] at which h (t - a) + s * (the integral of lattice k's density from a to t) reaches
    `want` (h: a constant extinction along the stretch, s: the varying medium's coefficient, both >= 0);
    inf where it does not within [a, b]."""
    if not want > 0.0:
        return a
    g0, gd, n = line(media, k, ox, oy, oz, dx, dy, dz)
    ga, gb = box_span(g0, gd, n, a, b)
    if not gb > ga:
        ga = gb = b                       # the line misses the box: the constant alone
    # before the box
    if h * (ga - a) >= want:
        return a + want / h if h > 0.0 else math.inf
    want -= h * (ga - a)
    t = ga
    if gb > ga:
        f = _at(media, k, g0, gd, t)
        for _ in range(MAX_WALK):
            end = min(_cell_end(g0, gd, t), gb)
            fm = _at(media, k, g0, gd, 0.5 * (t + end))
            fe = _at(media, k, g0, gd, end)
            own = h * (end - t) + s * (end - t) * (f + 4.0 * fm + fe) * (1.0 / 6.0)
            if own >= want:
                return _within_cell(media, k, g0, gd, t, end, f, h, s, want)
            want -= own
            if end >= gb:
                break
            t, f = end, fe
    # after the box
    rest = b - gb
    if h * rest >= want and h > 0.0:
        return gb + want / h
    return math.inf
