"""The fast forms of the noise kernels against their plain forms, number for number.

3D Perlin noise computes its eight corners' hashes and gradients as vector code (nodes_noise._perlin3); the
Voronoi search keeps its two nearest without branches and compiles the 3D cell hash into its loop
(nodes_voronoi.octave). Each must give the numbers of the plain scalar rule it stands for: the eight
corners one after another (one hash_uint3 and one _gradient3 a corner, blended as _perlin3 blends them),
and a search that visits every cell in Cycles' order and keeps the nearest with comparisons.
"""

import math

import numpy as np
import pytest

from photon_engine.core.kernels.jit import compiled
from photon_engine.core.surfaces import nodes_noise, nodes_voronoi
from photon_engine.core.surfaces.hashes import hash_uint3


@compiled()
def _plain_perlin3(x, y, z):
    """3D Perlin noise a corner at a time, in scalar code."""
    fx, fy, fz = math.floor(x), math.floor(y), math.floor(z)
    X, Y, Z = int(fx), int(fy), int(fz)
    fx, fy, fz = x - fx, y - fy, z - fz
    g = (_corner(X, Y, Z, fx, fy, fz, 0), _corner(X, Y, Z, fx, fy, fz, 1), _corner(X, Y, Z, fx, fy, fz, 2),
         _corner(X, Y, Z, fx, fy, fz, 3), _corner(X, Y, Z, fx, fy, fz, 4), _corner(X, Y, Z, fx, fy, fz, 5),
         _corner(X, Y, Z, fx, fy, fz, 6), _corner(X, Y, Z, fx, fy, fz, 7))
    lerp, fade = nodes_noise._lerp, nodes_noise._fade
    u, v, t = fade(fx), fade(fy), fade(fz)
    return lerp(lerp(lerp(g[0], g[1], u), lerp(g[2], g[3], u), v), lerp(lerp(g[4], g[5], u), lerp(g[6], g[7], u), v), t)


@compiled()
def _corner(X, Y, Z, fx, fy, fz, corner):
    i, j, k = corner & 1, (corner >> 1) & 1, corner >> 2
    return nodes_noise._gradient3(hash_uint3(X + i, Y + j, Z + k), fx - i, fy - j, fz - k)


@compiled()
def _perlin_both(points, out):
    for i in range(points.shape[1]):
        x, y, z = points[0, i], points[1, i], points[2, i]
        out[0, i] = nodes_noise._perlin3(x, y, z)
        out[1, i] = _plain_perlin3(x, y, z)


def _points(n, spread, seed):
    rng = np.random.default_rng(seed)
    return np.ascontiguousarray(rng.uniform(-spread, spread, (3, n)))


@pytest.mark.parametrize("spread", [2.0, 300.0, 99000.0])
def test_3d_perlin_noise_gives_the_plain_loops_numbers(spread):
    points = _points(20000, spread, 1)
    points[:, :8] = [[0.0, 1.0, -1.0, 0.5, 2.0 ** -30, -0.0, 7.0, -3.25]] * 3   # lattice points, halves, zeros
    out = np.empty((2, points.shape[1]))
    _perlin_both(points, out)
    assert np.all(np.isfinite(out))
    assert np.abs(out).max() > 0.5                       # a noise, not zeros
    np.testing.assert_array_equal(out[0], out[1])


@compiled()
def _plain_octave(dims, feature, metric, exponent, randomness, cx, cy, cz, cw):
    """F1 or F2 as Cycles searches: every cell of the 3^dims in order, the nearest kept by comparison."""
    fx, fy, fz, fw, lx, ly, lz, lw = nodes_voronoi._cell(dims, cx, cy, cz, cw)
    first = second = nodes_voronoi._LARGEST
    p1 = p2 = (0.0, 0.0, 0.0, 0.0)
    for n in range(nodes_voronoi._cells(dims, 1)):
        i, j, k, u = nodes_voronoi._offset(n, dims, 1)
        hx, hy, hz, hw = nodes_voronoi._point(dims, nodes_voronoi.INTEGER_CELLS, fx + i, fy + j, fz + k, fw + u)
        f32 = nodes_voronoi._f32
        p = (f32(i + f32(hx * randomness)), f32(j + f32(hy * randomness)), f32(k + f32(hz * randomness)),
             f32(u + f32(hw * randomness)))
        d = nodes_voronoi._distance(metric, exponent, dims, p[0] - lx, p[1] - ly, p[2] - lz, p[3] - lw)
        if d < first:
            second, p2 = first, p1
            first, p1 = d, p
        elif d < second:
            second, p2 = d, p
    p = p1 if feature == nodes_voronoi.F1 else p2
    d = first if feature == nodes_voronoi.F1 else second
    return d, fx + p[0], fy + p[1], fz + p[2], fw + p[3]


@compiled()
def _voronoi_both(dims, feature, metric, randomness, points, out):
    for i in range(points.shape[1]):
        x, y, z = points[0, i], points[1, i], points[2, i]
        o = nodes_voronoi.octave(dims, nodes_voronoi.INTEGER_CELLS, feature, metric, 1.5, randomness, 0.0,
                                 x, y, z, 0.0)
        q = _plain_octave(dims, feature, metric, 1.5, randomness, x, y, z, 0.0)
        out[0, i], out[1, i], out[2, i], out[3, i] = o[0], o[4], o[5], o[6]
        out[4, i], out[5, i], out[6, i], out[7, i] = q[0], q[1], q[2] if dims > 1 else 0.0, q[3] if dims > 2 else 0.0


@pytest.mark.parametrize("dims", [2, 3])
@pytest.mark.parametrize("feature", ["F1", "F2"])
def test_the_voronoi_search_keeps_the_points_a_plain_search_keeps(dims, feature):
    feature = nodes_voronoi.FEATURES.index(feature)
    points = np.ascontiguousarray(np.round(_points(6000, 40.0, 2), 1))    # (many points on cell edges)
    out = np.empty((8, points.shape[1]))
    for metric in (nodes_voronoi.EUCLIDEAN, nodes_voronoi.MANHATTAN, nodes_voronoi.CHEBYCHEV,
                   nodes_voronoi.MINKOWSKI):
        for randomness in (1.0, 0.5, 0.0):                # 0: every point at its cell's corner, ties everywhere
            _voronoi_both(dims, feature, metric, randomness, points, out)
            np.testing.assert_array_equal(out[1:4], out[5:8], err_msg=f"metric {metric}, randomness {randomness}")
            np.testing.assert_allclose(out[0], out[4], rtol=1e-12, err_msg=f"metric {metric}")
            assert math.isfinite(out[0].sum())
