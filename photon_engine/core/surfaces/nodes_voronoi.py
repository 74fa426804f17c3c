"""The Voronoi texture of shader programs (programs.py): every feature, metric and dimension, and the fractal
sum of octaves (Detail, Roughness, Lacunarity, Normalize), with the hashes Cycles defines it by (hashes.py),
so that a texture gives Cycles' own values. Opcodes 240-269.

A coordinate is held as four numbers, the first `dims` of them used (1D: W alone, first). Where Cycles'
float32 arithmetic decides which cell a point is in (the scaled coordinate, each octave's coordinate, the
point within its cell), it is rounded to float32 as Cycles rounds it; what follows from the cell is
computed in float64."""

import math

import numpy as np

from ..kernels.jit import compiled
from ..kernels.stack import stack_array
from .hashes import (cell_hash, hash_float2_to_float, hash_float3_to_float, hash_float4_to_float,
                     hash_float_to_float3, hash_int2_to_float2, hash_int3_to_float3, hash_int4_to_float4,
                     PCG_INCREMENT, PCG_MULTIPLIER)

# [dimensions (1-4), feature, metric, normalize, vector (3), w, scale, detail, roughness, lacunarity, smoothness,
#  exponent, randomness, out]: out = Distance, Color (3), Position (3), W, Radius
OP_VORONOI = 240
OUTPUTS = 9

# Blender's menus, in the order of Cycles' NODE_VORONOI_* numbers
FEATURES = ("F1", "F2", "SMOOTH_F1", "DISTANCE_TO_EDGE", "N_SPHERE_RADIUS")
F1, F2, SMOOTH_F1, DISTANCE_TO_EDGE, N_SPHERE_RADIUS = range(5)
METRICS = ("EUCLIDEAN", "MANHATTAN", "CHEBYCHEV", "MINKOWSKI")
EUCLIDEAN, MANHATTAN, CHEBYCHEV, MINKOWSKI = range(4)
# How a cell's feature point and colour are hashed (2D-4D): from its integer coordinates (PCG, Cycles from
# Blender 5.0 on) or from their float32 bits (lookup3, before)
INTEGER_CELLS, FLOAT_CELLS = range(2)

# the square distance under which Distance to Edge takes two feature points for one (Cycles' 1e-4 in float32)
_SAME_POINT = float(np.float32(1e-4))
# where a search for the nearest starts (Cycles' FLT_MAX)
_LARGEST = float(np.finfo(np.float32).max)


@compiled(inline="always")
def _f32(x):
    return np.float64(np.float32(x))


@compiled(inline="always")
def _mix(a, b, t):
    return a + t * (b - a)


@compiled(inline="always")
def _smoothstep(x):
    if x < 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return (3.0 - 2.0 * x) * (x * x)


@compiled()
def _point(dims, hashing, x, y, z, w):
    """The feature point of cell (x, y, z, w) within it, in [0, 1] (the components past dims 0): 1D hashes
    the cell's float32 bits; 2D-4D its integer coordinates (PCG), or (hashing FLOAT_CELLS, Cycles before
    Blender 5.0) their float32 bits (lookup3)."""
    if dims == 1:
        return cell_hash(x), 0.0, 0.0, 0.0
    if hashing == FLOAT_CELLS:
        if dims == 2:
            return hash_float2_to_float(x, y), hash_float3_to_float(x, y, 1.0), 0.0, 0.0
        if dims == 3:
            return (hash_float3_to_float(x, y, z), hash_float4_to_float(x, y, z, 1.0),
                    hash_float4_to_float(x, y, z, 2.0), 0.0)
        return (hash_float4_to_float(x, y, z, w), hash_float4_to_float(w, x, y, z), hash_float4_to_float(z, w, x, y),
                hash_float4_to_float(y, z, w, x))
    if dims == 2:
        a, b = hash_int2_to_float2(int(x), int(y))
        return a, b, 0.0, 0.0
    if dims == 3:
        a, b, c = hash_int3_to_float3(int(x), int(y), int(z))
        return a, b, c, 0.0
    return hash_int4_to_float4(int(x), int(y), int(z), int(w))


@compiled()
def _color(dims, hashing, x, y, z, w):
    """Cell (x, y, z, w)'s colour (2D: the 3D hash with z 0; 4D: the first three of its point's hash; with
    FLOAT_CELLS, the float32 bits' hashes Cycles took before Blender 5.0)."""
    if dims == 1:
        return hash_float_to_float3(x)
    if hashing == FLOAT_CELLS:
        if dims == 2:
            return hash_float2_to_float(x, y), hash_float3_to_float(x, y, 1.0), hash_float3_to_float(x, y, 2.0)
        if dims == 3:
            return hash_float3_to_float(x, y, z), hash_float4_to_float(x, y, z, 1.0), hash_float4_to_float(x, y, z, 2.0)
        return hash_float4_to_float(x, y, z, w), hash_float4_to_float(z, x, w, y), hash_float4_to_float(w, z, y, x)
    if dims == 2:
        return hash_int3_to_float3(int(x), int(y), 0)
    if dims == 3:
        return hash_int3_to_float3(int(x), int(y), int(z))
    a, b, c, d = hash_int4_to_float4(int(x), int(y), int(z), int(w))
    return a, b, c


@compiled(inline="always")
def _power_sum(exponent, dims, ax, ay, az, aw):
    total = ax ** exponent
    if dims > 1:
        total += ay ** exponent
    if dims > 2:
        total += az ** exponent
    if dims > 3:
        total += aw ** exponent
    return total


@compiled(inline="always")
def _distance(metric, exponent, dims, dx, dy, dz, dw):
    """The length of (dx, dy, dz, dw) (components past dims 0) in the metric."""
    ax, ay, az, aw = abs(dx), abs(dy), abs(dz), abs(dw)
    if metric == EUCLIDEAN:
        return math.sqrt(ax * ax + ay * ay + az * az + aw * aw)
    if metric == MANHATTAN:
        return ax + ay + az + aw
    if metric == CHEBYCHEV:
        return max(max(ax, ay), max(az, aw))
    return _power_sum(exponent, dims, ax, ay, az, aw) ** (1.0 / exponent)


@compiled(inline="always")
def _bound(metric, exponent, dims, dx, dy, dz, dw):
    """What F1 and N-Sphere Radius compare in place of the distance, as Cycles does: the square for
    Euclidean, the sum of powers for Minkowski (which order the points alike for a positive exponent)."""
    if metric == EUCLIDEAN:
        return dx * dx + dy * dy + dz * dz + dw * dw
    if metric == MINKOWSKI:
        return _power_sum(exponent, dims, abs(dx), abs(dy), abs(dz), abs(dw))
    return _distance(metric, exponent, dims, dx, dy, dz, dw)


@compiled(inline="always")
def _cell(dims, cx, cy, cz, cw):
    """The cell a coordinate is in and the coordinate within it (float32, as Cycles has both)."""
    fx, fy, fz, fw = math.floor(cx), math.floor(cy), math.floor(cz), math.floor(cw)
    return fx, fy, fz, fw, _f32(cx - fx), _f32(cy - fy), _f32(cz - fz), _f32(cw - fw)


@compiled(inline="always")
def _cells(dims, r):
    """How many cells a search reaching r cells along each of dims axes visits."""
    return (2 * r + 1) ** dims


@compiled(inline="always")
def _offset(n, dims, r):
    """The n-th cell's offset (i, j, k, u) in Cycles' order of search (i fastest, then j, k, u; none past
    dims)."""
    side = 2 * r + 1
    i, n = n % side - r, n // side
    j, n = (n % side - r, n // side) if dims > 1 else (0, n)
    k, n = (n % side - r, n // side) if dims > 2 else (0, n)
    u = n % side - r if dims > 3 else 0
    return i, j, k, u


@compiled(inline="always")
def _feature_point(dims, hashing, randomness, fx, fy, fz, fw, i, j, k, u):
    """The feature point of the cell at offset (i, j, k, u) from cell f, relative to cell f."""
    hx, hy, hz, hw = _point(dims, hashing, fx + i, fy + j, fz + k, fw + u)
    return (_f32(i + _f32(hx * randomness)), _f32(j + _f32(hy * randomness)), _f32(k + _f32(hz * randomness)),
            _f32(u + _f32(hw * randomness)))


def _cell_distances_factory():
    """An intrinsic: the square distances from a coordinate (lx, ly, lz within its cell X, Y, Z; lw a fourth
    component, which the points lack) to the feature points of the 27 cells around it (integer cells,
    Blender 4.1 on), in the search's order (i fastest, then j, then k), stored into a 27-number array.
    Written as vector code over eight lanes: the cells' PCG hashes (hashes.hash_int3_to_float3) as 32-bit
    words, the points and their offsets as float64 rounded to float32 where _feature_point rounds them. The
    numbers are _bound's (EUCLIDEAN) of _feature_point's, to the bit: the same operations in the same order
    on each lane."""
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic
    from numba.np.arrayobj import make_array

    @intrinsic
    def cell_distances(typingctx, X, Y, Z, randomness, lx, ly, lz, lw, target):
        def codegen(context, builder, signature, args):
            i32, i64, f32, f64 = ir.IntType(32), ir.IntType(64), ir.FloatType(), ir.DoubleType()
            words, singles, numbers = ir.VectorType(i32, 8), ir.VectorType(f32, 8), ir.VectorType(f64, 8)

            def each(kind, element, values):
                return ir.Constant(kind, [ir.Constant(element, v) for v in values])

            def splat(kind, value):
                vector = ir.Constant(kind, ir.Undefined)
                for k in range(8):
                    vector = builder.insert_element(vector, value, ir.Constant(i32, k))
                return vector

            def rounded(v):                      # to float32 and back (_f32)
                return builder.fpext(builder.fptrunc(v, singles), numbers)

            x0, y0, z0 = (builder.trunc(value, i32) for value in args[:3])
            r, px, py, pz, pw = (splat(numbers, value) for value in args[3:8])
            multiplier = each(words, i32, [PCG_MULTIPLIER] * 8)
            increment = each(words, i32, [PCG_INCREMENT] * 8)
            sixteen, sign = each(words, i32, [16] * 8), each(words, i32, [0x7FFFFFFF] * 8)
            scale = each(numbers, f64, [1.0 / 2147483648.0] * 8)
            out = make_array(signature.args[8])(context, builder, args[8]).data
            # the fourth component: no point has one in 3D (a w given with it is the coordinate's own)
            far = builder.fsub(ir.Constant(numbers, [ir.Constant(f64, 0.0)] * 8), pw)
            beyond = builder.fmul(far, far)
            for group in range(4):              # cells 0-7, 8-15, 16-23, 24-26 (the last lanes repeat 26)
                cells = [min(group * 8 + k, 26) for k in range(8)]
                offsets = ([n % 3 - 1 for n in cells], [(n // 3) % 3 - 1 for n in cells], [n // 9 - 1 for n in cells])
                x, y, z = (builder.add(builder.mul(builder.add(splat(words, c), each(words, i32, o)), multiplier),
                                       increment) for c, o in zip((x0, y0, z0), offsets))
                for step in range(2):
                    x = builder.add(x, builder.mul(y, z))
                    y = builder.add(y, builder.mul(z, x))
                    z = builder.add(z, builder.mul(x, y))
                    if step == 0:
                        x, y, z = (builder.xor(w, builder.ashr(w, sixteen)) for w in (x, y, z))
                square = None
                for word, offset, local in zip((x, y, z), offsets, (px, py, pz)):
                    h = builder.fmul(builder.fpext(builder.sitofp(builder.and_(word, sign), singles), numbers), scale)
                    point = rounded(builder.fadd(each(numbers, f64, [float(o) for o in offset]),
                                                 rounded(builder.fmul(h, r))))
                    delta = builder.fsub(point, local)
                    term = builder.fmul(delta, delta)
                    square = term if square is None else builder.fadd(square, term)
                square = builder.fadd(square, beyond)
                for k in range(8):
                    if group * 8 + k < 27:
                        builder.store(builder.extract_element(square, ir.Constant(i32, k)),
                                      builder.gep(out, [ir.Constant(i64, group * 8 + k)]))
            return context.get_dummy_value()
        return types.void(types.int64, types.int64, types.int64, types.float64, types.float64, types.float64,
                          types.float64, types.float64, types.Array(types.float64, 1, "C")), codegen
    return cell_distances


_cell_distances = _cell_distances_factory()
_scratch27 = stack_array(27)


@compiled(inline="always")
def _reaches(dims, reach):
    """How far a search reaches along each axis past the first (0 along those past dims)."""
    return reach if dims > 1 else 0, reach if dims > 2 else 0, reach if dims > 3 else 0


@compiled()
def octave(dims, hashing, feature, metric, exponent, randomness, smoothness, cx, cy, cz, cw):
    """One octave of F1, F2 or Smooth F1 at coordinate c: (distance, colour (3), position (4))."""
    if feature == SMOOTH_F1:
        return _smooth_octave(dims, hashing, metric, exponent, randomness, smoothness, cx, cy, cz, cw)
    fx, fy, fz, fw, lx, ly, lz, lw = _cell(dims, cx, cy, cz, cw)
    rj, rk, ru = _reaches(dims, 1)
    X, Y, Z = int(fx), int(fy), int(fz)
    fast = dims == 3 and hashing == INTEGER_CELLS and metric == EUCLIDEAN     # the common case, as vector code
    squares = _scratch27()
    if fast:
        _cell_distances(X, Y, Z, randomness, lx, ly, lz, lw, squares)
    # The two nearest are kept by their place in the search (i fastest, then j, k, u, as Cycles searches),
    # their distances by min and max, so that the loop has no branch on a distance: which cell is nearest
    # is a coin toss to a branch predictor. Their points are found again afterwards.
    first = second = _LARGEST
    n1 = n2 = -1
    n = 0
    for u in range(-ru, ru + 1):
        for k in range(-rk, rk + 1):
            for j in range(-rj, rj + 1):
                for i in range(-1, 2):
                    if fast:
                        d = squares[n] if feature == F1 else math.sqrt(squares[n])
                    else:
                        p = _feature_point(dims, hashing, randomness, fx, fy, fz, fw, i, j, k, u)
                        if feature == F1:
                            d = _bound(metric, exponent, dims, p[0] - lx, p[1] - ly, p[2] - lz, p[3] - lw)
                        else:
                            d = _distance(metric, exponent, dims, p[0] - lx, p[1] - ly, p[2] - lz, p[3] - lw)
                    d = d if d == d else _LARGEST   # (NaN: nearer than nothing)
                    nearer = d < first
                    n2 = n1 if nearer else (n if d < second else n2)
                    n1 = n if nearer else n1
                    second = min(second, max(d, first))
                    first = min(first, d)
                    n += 1
    m = n1 if feature == F1 else n2
    o = p = (0.0, 0.0, 0.0, 0.0)                # no nearer point than the largest float (NaN coordinates)
    if m >= 0:
        i, j, k, u = _offset(m, dims, 1)
        o = (float(i), float(j), float(k), float(u))
        p = _feature_point(dims, hashing, randomness, fx, fy, fz, fw, i, j, k, u)
    distance = second
    if feature == F1:
        distance = _distance(metric, exponent, dims, p[0] - lx, p[1] - ly, p[2] - lz, p[3] - lw)
    r, g, b = _color(dims, hashing, fx + o[0], fy + o[1], fz + o[2], fw + o[3])
    return _position(dims, distance, r, g, b, fx, fy, fz, fw, p)


@compiled(inline="always")
def _position(dims, distance, r, g, b, fx, fy, fz, fw, p):
    # a position's components past dims are none (Smooth F1's corrections would leave some there)
    return (distance, r, g, b, fx + p[0], fy + p[1] if dims > 1 else 0.0, fz + p[2] if dims > 2 else 0.0,
            fw + p[3] if dims > 3 else 0.0)


@compiled()
def _smooth_octave(dims, hashing, metric, exponent, randomness, smoothness, cx, cy, cz, cw):
    """One octave of Smooth F1: every point within two cells blended in by a smooth minimum of distances."""
    fx, fy, fz, fw, lx, ly, lz, lw = _cell(dims, cx, cy, cz, cw)
    rj, rk, ru = _reaches(dims, 2)
    smooth, sr, sg, sb = 0.0, 0.0, 0.0, 0.0
    h = -1.0                                    # the first point is taken whole
    s = (0.0, 0.0, 0.0, 0.0)
    for u in range(-ru, ru + 1):
        for k in range(-rk, rk + 1):
            for j in range(-rj, rj + 1):
                for i in range(-2, 3):
                    p = _feature_point(dims, hashing, randomness, fx, fy, fz, fw, i, j, k, u)
                    d = _distance(metric, exponent, dims, p[0] - lx, p[1] - ly, p[2] - lz, p[3] - lw)
                    h = 1.0 if h == -1.0 else _smoothstep(0.5 + 0.5 * (smooth - d) / smoothness)
                    correction = smoothness * h * (1.0 - h)
                    smooth = _mix(smooth, d, h) - correction
                    correction /= 1.0 + 3.0 * smoothness
                    r, g, b = _color(dims, hashing, float(fx + i), float(fy + j), float(fz + k), float(fw + u))
                    sr, sg, sb = (_mix(sr, r, h) - correction, _mix(sg, g, h) - correction,
                                  _mix(sb, b, h) - correction)
                    s = (_mix(s[0], p[0], h) - correction, _mix(s[1], p[1], h) - correction,
                         _mix(s[2], p[2], h) - correction, _mix(s[3], p[3], h) - correction)
    return _position(dims, smooth, sr, sg, sb, fx, fy, fz, fw, s)


@compiled()
def distance_to_edge(dims, hashing, randomness, cx, cy, cz, cw):
    """One octave of Distance to Edge at coordinate c: to the nearest bisector of the closest feature point
    and another (1D: the midpoints to the neighbouring cells' points)."""
    fx, fy, fz, fw, lx, ly, lz, lw = _cell(dims, cx, cy, cz, cw)
    if dims == 1:
        middle = _f32(cell_hash(fx) * randomness)
        left = _f32(-1.0 + _f32(cell_hash(fx - 1.0) * randomness))
        right = _f32(1.0 + _f32(cell_hash(fx + 1.0) * randomness))
        return min(abs((middle + left) / 2.0 - lx), abs((middle + right) / 2.0 - lx))
    reach = 1
    nearest = _LARGEST
    c = (0.0, 0.0, 0.0, 0.0)
    for n in range(_cells(dims, reach)):
        i, j, k, u = _offset(n, dims, reach)
        p = _feature_point(dims, hashing, randomness, fx, fy, fz, fw, i, j, k, u)
        v = (p[0] - lx, p[1] - ly, p[2] - lz, p[3] - lw)
        d = v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3]
        if d < nearest:
            nearest, c = d, v
    edge = _LARGEST
    for n in range(_cells(dims, reach)):
        i, j, k, u = _offset(n, dims, reach)
        p = _feature_point(dims, hashing, randomness, fx, fy, fz, fw, i, j, k, u)
        v = (p[0] - lx, p[1] - ly, p[2] - lz, p[3] - lw)
        e = (v[0] - c[0], v[1] - c[1], v[2] - c[2], v[3] - c[3])
        square = e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + e[3] * e[3]
        if square > _SAME_POINT:
            length = math.sqrt(square)
            along = ((c[0] + v[0]) / 2.0 * (e[0] / length) + (c[1] + v[1]) / 2.0 * (e[1] / length)
                     + (c[2] + v[2]) / 2.0 * (e[2] / length) + (c[3] + v[3]) / 2.0 * (e[3] / length))
            edge = min(edge, along)
    return edge


@compiled()
def n_sphere_radius(dims, hashing, randomness, cx, cy, cz, cw):
    """N-Sphere Radius at coordinate c: half the distance from the closest feature point to its own closest."""
    fx, fy, fz, fw, lx, ly, lz, lw = _cell(dims, cx, cy, cz, cw)
    reach = 1
    nearest = _LARGEST
    c = (0.0, 0.0, 0.0, 0.0)
    o = (0, 0, 0, 0)
    for n in range(_cells(dims, reach)):
        i, j, k, u = _offset(n, dims, reach)
        p = _feature_point(dims, hashing, randomness, fx, fy, fz, fw, i, j, k, u)
        d = _bound(EUCLIDEAN, 1.0, dims, p[0] - lx, p[1] - ly, p[2] - lz, p[3] - lw)
        if d < nearest:
            nearest, c, o = d, p, (i, j, k, u)
    nearest = _LARGEST
    q = (0.0, 0.0, 0.0, 0.0)
    for n in range(_cells(dims, reach)):
        i, j, k, u = _offset(n, dims, reach)
        if i == 0 and j == 0 and k == 0 and u == 0:
            continue
        p = _feature_point(dims, hashing, randomness, fx, fy, fz, fw, i + o[0], j + o[1], k + o[2], u + o[3])
        d = _bound(EUCLIDEAN, 1.0, dims, c[0] - p[0], c[1] - p[1], c[2] - p[2], c[3] - p[3])
        if d < nearest:
            nearest, q = d, p
    return _distance(EUCLIDEAN, 1.0, dims, q[0] - c[0], q[1] - c[1], q[2] - c[2], q[3] - c[3]) / 2.0


@compiled(inline="always")
def _octaves_of(detail, roughness, lacunarity):
    """How many octaves the fractal sum takes, and whether it takes the first alone (Cycles' zero input)."""
    return int(math.ceil(detail)) + 1, detail == 0.0 or roughness == 0.0 or lacunarity == 0.0


@compiled(inline="always")
def _safe_divided(p, scale):
    """p / scale, 0 where scale is 0 (Cycles' safe_divide)."""
    if scale == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    return p[0] / scale, p[1] / scale, p[2] / scale, p[3] / scale


@compiled()
def fractal_features(dims, hashing, feature, metric, exponent, randomness, smoothness, detail, roughness,
                     lacunarity, normalize, scale, c):
    """F1, F2 or Smooth F1 summed over octaves: (distance, colour (3), position (4)), the position divided by
    the node's Scale (as the node's Position output gives it)."""
    amplitude, largest, step = 1.0, 0.0, 1.0
    distance, r, g, b = 0.0, 0.0, 0.0, 0.0
    p = (0.0, 0.0, 0.0, 0.0)
    count, first_only = _octaves_of(detail, roughness, lacunarity)
    for i in range(count):
        o = octave(dims, hashing, feature, metric, exponent, randomness, smoothness, _f32(c[0] * step),
                   _f32(c[1] * step), _f32(c[2] * step), _f32(c[3] * step))
        if first_only:
            largest = 1.0
            distance, r, g, b = o[0], o[1], o[2], o[3]
            p = (o[4], o[5], o[6], o[7])
            break
        if i <= detail:
            largest += amplitude
            distance, r, g, b = (distance + o[0] * amplitude, r + o[1] * amplitude, g + o[2] * amplitude,
                                 b + o[3] * amplitude)
            p = (_mix(p[0], o[4] / step, amplitude), _mix(p[1], o[5] / step, amplitude),
                 _mix(p[2], o[6] / step, amplitude), _mix(p[3], o[7] / step, amplitude))
            step = _f32(step * lacunarity)
            amplitude *= roughness
        else:
            remainder = detail - math.floor(detail)
            if remainder != 0.0:
                largest = _mix(largest, largest + amplitude, remainder)
                distance = _mix(distance, distance + o[0] * amplitude, remainder)
                r, g, b = (_mix(r, r + o[1] * amplitude, remainder), _mix(g, g + o[2] * amplitude, remainder),
                           _mix(b, b + o[3] * amplitude, remainder))
                p = (_mix(p[0], _mix(p[0], o[4] / step, amplitude), remainder),
                     _mix(p[1], _mix(p[1], o[5] / step, amplitude), remainder),
                     _mix(p[2], _mix(p[2], o[6] / step, amplitude), remainder),
                     _mix(p[3], _mix(p[3], o[7] / step, amplitude), remainder))
    if normalize:
        # the largest distance an octave gives: to the far corner of a cell's reach of feature points
        h = 0.5 + 0.5 * randomness
        farthest = h if dims == 1 else _distance(metric, exponent, dims, h, h if dims > 1 else 0.0,
                                                 h if dims > 2 else 0.0, h if dims > 3 else 0.0)
        distance /= largest * farthest * (2.0 if feature == F2 else 1.0)
        r, g, b = r / largest, g / largest, b / largest
    p = _safe_divided(p, scale)
    return distance, r, g, b, p[0], p[1], p[2], p[3]



@compiled()
def fractal_edge(dims, hashing, randomness, detail, roughness, lacunarity, normalize, c):
    """Distance to Edge over octaves: the nearest edge of any octave, each octave's distance in the first's
    units."""
    amplitude, step, distance = 1.0, 1.0, 8.0
    edge = 0.5 + 0.5 * randomness
    largest = edge
    count, first_only = _octaves_of(detail, roughness, lacunarity)
    for i in range(count):
        d = distance_to_edge(dims, hashing, randomness, _f32(c[0] * step), _f32(c[1] * step), _f32(c[2] * step),
                             _f32(c[3] * step))
        if first_only:
            distance = d
            break
        if i <= detail:
            largest = _mix(largest, edge / step, amplitude)
            distance = _mix(distance, min(distance, d / step), amplitude)
            step = _f32(step * lacunarity)
            amplitude *= roughness
        else:
            remainder = detail - math.floor(detail)
            if remainder != 0.0:
                largest = _mix(largest, _mix(largest, edge / step, amplitude), remainder)
                distance = _mix(distance, min(distance, _mix(distance, min(distance, d / step), amplitude)),
                                remainder)
    if normalize:
        distance /= largest
    return distance


@compiled()
def voronoi(code, a, regs):
    """The Voronoi Texture node: its settings and inputs as Cycles reads and clamps them, the coordinate
    scaled, and the feature's outputs (those a feature does not give are 0)."""
    dims, feature, metric, normalize = code[a], code[a + 1], code[a + 2], code[a + 3] != 0
    if dims == 1:
        metric = MANHATTAN                      # a 1D distance is |a - b| in every metric
    v = code[a + 4]
    w, scale, detail, roughness = (_f32(regs[code[a + 5]]), _f32(regs[code[a + 6]]), _f32(regs[code[a + 7]]),
                                   _f32(regs[code[a + 8]]))
    lacunarity, smoothness, exponent, randomness = (_f32(regs[code[a + 9]]), _f32(regs[code[a + 10]]),
                                                    _f32(regs[code[a + 11]]), _f32(regs[code[a + 12]]))
    detail = min(max(detail, 0.0), 15.0)
    roughness = min(max(roughness, 0.0), 1.0)
    randomness = min(max(randomness, 0.0), 1.0)
    smoothness = min(max(smoothness / 2.0, 0.0), 0.5)
    x, y, z = _f32(_f32(regs[v]) * scale), _f32(_f32(regs[v + 1]) * scale), _f32(_f32(regs[v + 2]) * scale)
    w = _f32(w * scale)
    c = (w, 0.0, 0.0, 0.0) if dims == 1 else (x, y, 0.0, 0.0) if dims == 2 else (x, y, z, w if dims == 4 else 0.0)
    out, hashing = code[a + 13], code[a + 14]
    for i in range(OUTPUTS):
        regs[out + i] = 0.0
    if feature == DISTANCE_TO_EDGE:
        regs[out] = fractal_edge(dims, hashing, randomness, detail, roughness, lacunarity, normalize, c)
    elif feature == N_SPHERE_RADIUS:
        regs[out + 8] = n_sphere_radius(dims, hashing, randomness, c[0], c[1], c[2], c[3])
    else:
        o = fractal_features(dims, hashing, feature, metric, exponent, randomness, smoothness, detail, roughness,
                             lacunarity, normalize, scale, c)
        for i in range(4):
            regs[out + i] = o[i]
        if dims == 1:
            regs[out + 7] = o[4]                # 1D: the point's position is a W
        else:
            regs[out + 4], regs[out + 5], regs[out + 6] = o[4], o[5], o[6]
            regs[out + 7] = o[7]


@compiled()
def run(op, code, a, regs):
    if op == OP_VORONOI:
        voronoi(code, a, regs)
