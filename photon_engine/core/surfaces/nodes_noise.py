"""The noise textures of shader programs (programs.py): Noise (every dimension and fractal type) and White
Noise, with the hashes and gradients Cycles defines them by (hashes.py), so that a texture gives Cycles'
own values. Opcodes 200-239.

Cycles computes these in float32. The values that decide which lattice cell a point falls in and where in
it (the scaled coordinate, each octave's coordinate, the distortion's offsets) are rounded to float32 here
as Cycles rounds them: far from the origin a float64 coordinate would fall elsewhere in its cell, and one
float32 step in a colour channel's offset (100..200) is half a cell at the 15th octave. Cycles' CPU
kernels fuse a multiply and an add into one rounding (the offsets' 100 + 100 h, distortion's p + d n). The
gradients, fade curves and sums that follow are bounded and computed in float64 (a few float32 steps
apart from Cycles').

Perlin noise of D dimensions at p (Cycles' "signed noise"): each coordinate wrapped into (-100000, 100000)
(fmod; one of 10^6 or more in size also moved by half a cell, Cycles' guard against float32 steps of a
whole cell), the lattice cell's corners hashed (lookup3 of the integer corner), a gradient chosen by the
hash's low bits (1D: 1..8 with a sign; 2D: one axis and twice the other; 3D: two of the three axes, 12
edges with 4 repeated; 4D: three of the four, 32 edges), dotted with the offset from the corner, blended
by the quintic fade 6t^5 - 15t^4 + 10t^3 and scaled by 0.25, 0.6616, 0.9820, 0.8344 for 1D to 4D.
"""

import math

import numpy as np

from ..kernels.jit import compiled
from .hashes import (START3, hash_float2_to_float, hash_float3_to_float, hash_float4_to_float,
                     hash_float_to_float, hash_uint, hash_uint2, hash_uint3, hash_uint4)

# --- instructions ---------------------------------------------------------------------------------------
# [dimensions, type, normalize, vector, w, scale, detail, roughness, lacunarity, offset, gain, distortion,
#  fac out, colour out (-1: not needed)]
OP_NOISE = 200
# [dimensions, vector, w, value out (-1: not needed), colour out (-1: not needed)]
OP_WHITE_NOISE = 201

# The Noise texture's types (Blender's noise_type)
NOISE_FBM, NOISE_MULTIFRACTAL, NOISE_HYBRID_MULTIFRACTAL, NOISE_RIDGED_MULTIFRACTAL, NOISE_HETERO_TERRAIN = range(5)

# Perlin noise's scale per dimension (1D..4D), float32 as Cycles multiplies by them
_SCALE1, _SCALE2, _SCALE3, _SCALE4 = (float(np.float32(s)) for s in (0.25, 0.6616, 0.9820, 0.8344))


@compiled(inline="always")
def _f32(x):
    return np.float64(np.float32(x))


@compiled(inline="always")
def _fade(t):
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


@compiled(inline="always")
def _sign(h, k):
    """1 or -1 as bit k of h is clear or set (by arithmetic: a comparison would be compiled into a branch,
    and a hash's bits are a coin toss to a branch predictor)."""
    return np.float64(1 - 2 * ((h >> k) & 1))


@compiled(inline="always")
def _pick(bit, a, b):
    """b where bit (0 or 1) is set, else a: by factors of 0 and 1, which give a or b to the bit."""
    f = np.float64(bit)
    return f * b + (1.0 - f) * a


@compiled(inline="always")
def _gradient(dims, h, x, y, z, w):
    """The gradient the hash h picks, dotted with the offset (x, y, z, w) from its corner (its picks and
    signs from the hash's bits, without branches)."""
    if dims == 1:
        h &= 15
        return (1.0 + (h & 7)) * _sign(h, 3) * x
    if dims == 2:
        h &= 7
        c = (h >> 2) & 1                                    # h >= 4
        return _pick(c, x, y) * _sign(h, 0) + 2.0 * _pick(c, y, x) * _sign(h, 1)
    if dims == 3:
        return _gradient3(h, x, y, z)
    h &= 31
    u = _pick((h >> 4) & (h >> 3) & 1, x, y)                # h >= 24: y
    v = _pick((h >> 4) & 1, y, z)                           # h >= 16: z
    s = _pick(((h >> 4) | (h >> 3)) & 1, z, w)              # h >= 8: w
    return u * _sign(h, 0) + v * _sign(h, 1) + s * _sign(h, 2)


@compiled(inline="always")
def _corner_hash(dims, X, Y, Z, W):
    if dims == 1:
        return hash_uint(X)
    if dims == 2:
        return hash_uint2(X, Y)
    if dims == 3:
        return hash_uint3(X, Y, Z)
    return hash_uint4(X, Y, Z, W)


@compiled(inline="always")
def _wrap(c):
    """A coordinate as Cycles wraps it before the lattice (float32 in, float32 out)."""
    if abs(c) < 100000.0:                   # fmod leaves it as it is (and fmod is slow)
        return c
    shift = 0.5 if abs(c) >= 1000000.0 else 0.0
    return _f32(np.fmod(c, 100000.0) + shift)


@compiled(inline="always")
def _gradient3(h, x, y, z):
    """_gradient's 3D case: u is x for h < 8, else y; v is y for h < 4, x for h 12 and 14, else z."""
    h &= 15
    u = _pick((h >> 3) & 1, x, y)
    v = _pick(((h >> 2) | (h >> 3)) & 1, y, _pick((h >> 3) & (h >> 2) & ~h & 1, z, x))
    return u * _sign(h, 0) + v * _sign(h, 1)


@compiled(inline="always")
def _lerp(a, b, t):
    return a + t * (b - a)


def _corner_gradients_factory():
    """An intrinsic: the eight gradients of 3D Perlin noise at a point, dotted with its offsets from the
    corners of its lattice cell (X, Y, Z) (fx, fy, fz within it), in the order of _perlin3's corners (x
    fastest, then y, then z). Written as vector code: the corners' lookup3 hashes (hash_uint3) as eight
    32-bit lanes, the gradients' picks and signs (_gradient3) as selects across eight float64 lanes. The
    numbers are _gradient3's of hash_uint3's, to the bit (a pick and a change of sign are exact); a scalar
    compiler makes a branch of each pick, and a hash's bits are a coin toss to a branch predictor."""
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def corner_gradients(typingctx, X, Y, Z, fx, fy, fz):
        def codegen(context, builder, signature, args):
            i32, f64 = ir.IntType(32), ir.DoubleType()
            words, numbers = ir.VectorType(i32, 8), ir.VectorType(f64, 8)

            def each(*values):
                return ir.Constant(words, [ir.Constant(i32, v) for v in values])

            def lanes(kind, values):
                vector = ir.Constant(kind, ir.Undefined)
                for k, value in enumerate(values):
                    vector = builder.insert_element(vector, value, ir.Constant(i32, k))
                return vector

            def rot(v, k):
                return builder.or_(builder.shl(v, each(*[k] * 8)), builder.lshr(v, each(*[32 - k] * 8)))

            x, y, z = (builder.trunc(value, i32) for value in args[:3])
            px, py, pz = args[3:]
            one = ir.Constant(f64, 1.0)
            qx, qy, qz = builder.fsub(px, one), builder.fsub(py, one), builder.fsub(pz, one)
            seed = each(*[START3] * 8)
            a = builder.add(builder.add(lanes(words, [x] * 8), each(0, 1, 0, 1, 0, 1, 0, 1)), seed)
            b = builder.add(builder.add(lanes(words, [y] * 8), each(0, 0, 1, 1, 0, 0, 1, 1)), seed)
            c = builder.add(builder.add(lanes(words, [z] * 8), each(0, 0, 0, 0, 1, 1, 1, 1)), seed)
            # lookup3's final mix of three words (hashes._final), its last word the hash
            c = builder.sub(builder.xor(c, b), rot(b, 14))
            a = builder.sub(builder.xor(a, c), rot(c, 11))
            b = builder.sub(builder.xor(b, a), rot(a, 25))
            c = builder.sub(builder.xor(c, b), rot(b, 16))
            a = builder.sub(builder.xor(a, c), rot(c, 4))
            b = builder.sub(builder.xor(b, a), rot(a, 14))
            c = builder.sub(builder.xor(c, b), rot(b, 24))
            h = builder.and_(c, each(*[15] * 8))
            xs = lanes(numbers, [px, qx, px, qx, px, qx, px, qx])
            ys = lanes(numbers, [py, py, qy, qy, py, py, qy, qy])
            zs = lanes(numbers, [pz, pz, pz, pz, qz, qz, qz, qz])
            u = builder.select(builder.icmp_unsigned("<", h, each(*[8] * 8)), xs, ys)
            edge = builder.icmp_unsigned("==", builder.or_(h, each(*[2] * 8)), each(*[14] * 8))   # 12 or 14
            v = builder.select(builder.icmp_unsigned("<", h, each(*[4] * 8)), ys, builder.select(edge, xs, zs))
            zero = each(*[0] * 8)
            u = builder.select(builder.icmp_unsigned("!=", builder.and_(h, each(*[1] * 8)), zero), builder.fneg(u), u)
            v = builder.select(builder.icmp_unsigned("!=", builder.and_(h, each(*[2] * 8)), zero), builder.fneg(v), v)
            g = builder.fadd(u, v)
            values = [builder.extract_element(g, ir.Constant(i32, k)) for k in range(8)]
            return context.make_tuple(builder, signature.return_type, values)
        return types.UniTuple(types.float64, 8)(types.int64, types.int64, types.int64, types.float64, types.float64,
                                                types.float64), codegen
    return corner_gradients


_corner_gradients = _corner_gradients_factory()


@compiled()
def _perlin3(x, y, z):
    """_perlin of three dimensions (the Noise texture's most common form), its eight corners' gradients
    computed at once (_corner_gradients)."""
    fx, fy, fz = math.floor(x), math.floor(y), math.floor(z)
    X, Y, Z = int(fx), int(fy), int(fz)
    fx, fy, fz = x - fx, y - fy, z - fz
    u, v, t = _fade(fx), _fade(fy), _fade(fz)
    g = _corner_gradients(X, Y, Z, fx, fy, fz)
    bottom = _lerp(_lerp(g[0], g[1], u), _lerp(g[2], g[3], u), v)
    top = _lerp(_lerp(g[4], g[5], u), _lerp(g[6], g[7], u), v)
    return _lerp(bottom, top, t)


@compiled(inline="always")
def _perlin(dims, x, y, z, w):
    """Unscaled gradient noise of the first `dims` coordinates (the rest ignored)."""
    fx, fy, fz, fw = math.floor(x), math.floor(y), math.floor(z), math.floor(w)
    X, Y, Z, W = int(fx), int(fy), int(fz), int(fw)
    fx, fy, fz, fw = x - fx, y - fy, z - fz, w - fw
    u, v, t, s = _fade(fx), _fade(fy), _fade(fz), _fade(fw)
    total = 0.0
    for corner in range(1 << dims):
        i, j, k, m = corner & 1, (corner >> 1) & 1, (corner >> 2) & 1, (corner >> 3) & 1
        g = _gradient(dims, _corner_hash(dims, X + i, Y + j, Z + k, W + m), fx - i, fy - j, fz - k, fw - m)
        weight = u if i else 1.0 - u
        if dims > 1:
            weight *= v if j else 1.0 - v
        if dims > 2:
            weight *= t if k else 1.0 - t
        if dims > 3:
            weight *= s if m else 1.0 - s
        total += weight * g
    return total


@compiled()
def snoise(dims, x, y, z, w):
    """Cycles' signed Perlin noise (about -1..1) of the first `dims` of (x, y, z, w), each first rounded to
    float32 as Cycles holds it."""
    x, y, z, w = _wrap(_f32(x)), _wrap(_f32(y)), _wrap(_f32(z)), _wrap(_f32(w))
    if dims == 3:
        return _SCALE3 * _perlin3(x, y, z)
    value = _perlin(dims, x, y, z, w)
    if dims == 1:
        return _SCALE1 * value
    if dims == 2:
        return _SCALE2 * value
    if dims == 3:
        return _SCALE3 * value
    return _SCALE4 * value


@compiled()
def noise_fbm(dims, x, y, z, w, detail, roughness, lacunarity, normalize):
    """Cycles' fractal Brownian motion of Perlin noise at the first `dims` of (x, y, z, w): octaves 0 to
    int(detail), each at lacunarity times the last one's frequency and roughness times its amplitude, the
    fraction of detail blending in one more; normalize: the sum over the amplitudes' sum, mapped from -1..1
    to 0..1 (what the Noise texture's Fac and the Wave texture's distortion read), else the raw sum.
    No clamping here: the caller clamps detail and roughness as its node does (the Noise texture: detail
    to 0..15, roughness to 0 or more); detail sets the loop's length."""
    x, y, z, w = _f32(x), _f32(y), _f32(z), _f32(w)
    fscale, amp, maxamp, total = 1.0, 1.0, 0.0, 0.0
    for _ in range(int(detail) + 1):
        t = snoise(dims, _f32(fscale * x), _f32(fscale * y), _f32(fscale * z), _f32(fscale * w))
        total += t * amp
        maxamp += amp
        amp *= roughness
        fscale = _f32(fscale * lacunarity)
    rmd = detail - math.floor(detail)
    if rmd != 0.0:
        t = snoise(dims, _f32(fscale * x), _f32(fscale * y), _f32(fscale * z), _f32(fscale * w))
        total2 = total + t * amp
        if normalize:
            a = 0.5 * total / maxamp + 0.5
            return a + rmd * ((0.5 * total2 / (maxamp + amp) + 0.5) - a)
        return total + rmd * (total2 - total)
    if normalize:
        return 0.5 * total / maxamp + 0.5
    return total


@compiled()
def _multifractal(dims, x, y, z, w, detail, roughness, lacunarity):
    value, pwr = 1.0, 1.0
    for _ in range(int(detail) + 1):
        value *= pwr * snoise(dims, x, y, z, w) + 1.0
        pwr *= roughness
        x, y, z, w = _f32(x * lacunarity), _f32(y * lacunarity), _f32(z * lacunarity), _f32(w * lacunarity)
    rmd = detail - math.floor(detail)
    if rmd != 0.0:
        value *= rmd * pwr * snoise(dims, x, y, z, w) + 1.0
    return value


@compiled()
def _hetero_terrain(dims, x, y, z, w, detail, roughness, lacunarity, offset):
    pwr = roughness
    value = offset + snoise(dims, x, y, z, w)
    x, y, z, w = _f32(x * lacunarity), _f32(y * lacunarity), _f32(z * lacunarity), _f32(w * lacunarity)
    for _ in range(1, int(detail) + 1):
        value += (snoise(dims, x, y, z, w) + offset) * pwr * value
        pwr *= roughness
        x, y, z, w = _f32(x * lacunarity), _f32(y * lacunarity), _f32(z * lacunarity), _f32(w * lacunarity)
    rmd = detail - math.floor(detail)
    if rmd != 0.0:
        value += rmd * ((snoise(dims, x, y, z, w) + offset) * pwr * value)
    return value


@compiled()
def _hybrid_multifractal(dims, x, y, z, w, detail, roughness, lacunarity, offset, gain):
    pwr, value, weight = 1.0, 0.0, 1.0
    octaves = int(detail)
    i = 0
    while weight > 0.001 and i <= octaves:
        weight = min(weight, 1.0)
        signal = (snoise(dims, x, y, z, w) + offset) * pwr
        pwr *= roughness
        value += weight * signal
        weight *= gain * signal
        x, y, z, w = _f32(x * lacunarity), _f32(y * lacunarity), _f32(z * lacunarity), _f32(w * lacunarity)
        i += 1
    rmd = detail - math.floor(detail)
    if rmd != 0.0 and weight > 0.001:
        weight = min(weight, 1.0)
        value += rmd * weight * ((snoise(dims, x, y, z, w) + offset) * pwr)
    return value


@compiled()
def _ridged_multifractal(dims, x, y, z, w, detail, roughness, lacunarity, offset, gain):
    pwr = roughness
    signal = offset - abs(snoise(dims, x, y, z, w))
    signal *= signal
    value = signal
    for _ in range(1, int(detail) + 1):
        x, y, z, w = _f32(x * lacunarity), _f32(y * lacunarity), _f32(z * lacunarity), _f32(w * lacunarity)
        weight = min(max(signal * gain, 0.0), 1.0)
        signal = offset - abs(snoise(dims, x, y, z, w))
        signal *= signal * weight
        value += signal * pwr
        pwr *= roughness
    return value


@compiled()
def _fractal(kind, dims, x, y, z, w, detail, roughness, lacunarity, offset, gain, normalize):
    """The Noise texture's value of type `kind` (NOISE_*) at a float32 point."""
    if kind == NOISE_FBM:
        return noise_fbm(dims, x, y, z, w, detail, roughness, lacunarity, normalize)
    if kind == NOISE_MULTIFRACTAL:
        return _multifractal(dims, x, y, z, w, detail, roughness, lacunarity)
    if kind == NOISE_HYBRID_MULTIFRACTAL:
        return _hybrid_multifractal(dims, x, y, z, w, detail, roughness, lacunarity, offset, gain)
    if kind == NOISE_RIDGED_MULTIFRACTAL:
        return _ridged_multifractal(dims, x, y, z, w, detail, roughness, lacunarity, offset, gain)
    return _hetero_terrain(dims, x, y, z, w, detail, roughness, lacunarity, offset)


@compiled()
def _seed_offset(dims, seed, k):
    """Component k of Cycles' random offset number `seed` for a texture of `dims` dimensions (100..200)."""
    h = hash_float_to_float(seed) if dims == 1 else hash_float2_to_float(seed, float(k))
    return _f32(100.0 + h * 100.0)          # one rounding: Cycles' CPU kernels fuse the multiply-add


@compiled(inline="always")
def _shifted(dims, seed, x, y, z, w):
    """The point moved by random offset `seed` (float32 sums, as Cycles adds them)."""
    return (_f32(x + _seed_offset(dims, seed, 0)), _f32(y + _seed_offset(dims, seed, 1)),
            _f32(z + _seed_offset(dims, seed, 2)), _f32(w + _seed_offset(dims, seed, 3)))


@compiled(inline="always")
def _distortion(dims, axis, x, y, z, w, distortion):
    """The noise that moves coordinate `axis` (seed `axis`), times distortion."""
    a, b, c, e = _shifted(dims, float(axis), x, y, z, w)
    return snoise(dims, a, b, c, e) * distortion


@compiled()
def noise_texture(dims, kind, normalize, x, y, z, w, scale, detail, roughness, lacunarity, offset, gain,
                  distortion, color):
    """The Noise texture node: (Fac, r, g, b) at vector (x, y, z) and W (1D reads W alone; 2D x, y; 3D
    x, y, z; 4D all four), as Cycles' node computes them; the colour only when `color` (else zeros)."""
    detail = min(max(detail, 0.0), 15.0)
    roughness = max(roughness, 0.0)
    scale = _f32(scale)
    if dims == 1:
        x, y, z, w = w, 0.0, 0.0, 0.0
    x, y, z, w = _f32(_f32(x) * scale), _f32(_f32(y) * scale), _f32(_f32(z) * scale), _f32(_f32(w) * scale)
    distortion = _f32(distortion)
    if distortion != 0.0:       # every axis moved by noise of the undistorted point
        dx = _distortion(dims, 0, x, y, z, w, distortion)
        dy = _distortion(dims, 1, x, y, z, w, distortion) if dims > 1 else 0.0
        dz = _distortion(dims, 2, x, y, z, w, distortion) if dims > 2 else 0.0
        dw = _distortion(dims, 3, x, y, z, w, distortion) if dims > 3 else 0.0
        x, y, z, w = _f32(x + dx), _f32(y + dy), _f32(z + dz), _f32(w + dw)     # fused, one rounding
    fac = _fractal(kind, dims, x, y, z, w, detail, roughness, lacunarity, offset, gain, normalize)
    if not color:
        return fac, 0.0, 0.0, 0.0
    a, b, c, e = _shifted(dims, float(dims), x, y, z, w)
    g = _fractal(kind, dims, a, b, c, e, detail, roughness, lacunarity, offset, gain, normalize)
    a, b, c, e = _shifted(dims, float(dims + 1), x, y, z, w)
    bl = _fractal(kind, dims, a, b, c, e, detail, roughness, lacunarity, offset, gain, normalize)
    return fac, fac, g, bl


@compiled()
def white_noise(dims, x, y, z, w):
    """The White Noise texture node: (Value, r, g, b) of vector (x, y, z) and W (1D: W; 2D: x, y; 3D:
    x, y, z; 4D: all four), hashes of their float32 bits as Cycles takes them."""
    if dims == 1:
        return (hash_float_to_float(w), hash_float_to_float(w), hash_float2_to_float(w, 1.0),
                hash_float2_to_float(w, 2.0))
    if dims == 2:
        value = hash_float2_to_float(x, y)
        return value, value, hash_float3_to_float(x, y, 1.0), hash_float3_to_float(x, y, 2.0)
    if dims == 3:
        value = hash_float3_to_float(x, y, z)
        return value, value, hash_float4_to_float(x, y, z, 1.0), hash_float4_to_float(x, y, z, 2.0)
    value = hash_float4_to_float(x, y, z, w)
    return value, value, hash_float4_to_float(z, x, w, y), hash_float4_to_float(w, z, y, x)


@compiled()
def run(op, code, a, regs):
    if op == OP_NOISE:
        v = code[a + 3]
        fac, r, g, b = noise_texture(np.int64(code[a]), np.int64(code[a + 1]), code[a + 2] != 0, regs[v], regs[v + 1], regs[v + 2],
                                     regs[code[a + 4]], regs[code[a + 5]], regs[code[a + 6]], regs[code[a + 7]],
                                     regs[code[a + 8]], regs[code[a + 9]], regs[code[a + 10]],
                                     regs[code[a + 11]], code[a + 13] >= 0)
        if code[a + 12] >= 0:
            regs[code[a + 12]] = fac
        if code[a + 13] >= 0:
            out = code[a + 13]
            regs[out], regs[out + 1], regs[out + 2] = r, g, b
    elif op == OP_WHITE_NOISE:
        v = code[a + 1]
        value, r, g, b = white_noise(np.int64(code[a]), regs[v], regs[v + 1], regs[v + 2], regs[code[a + 2]])
        if code[a + 3] >= 0:
            regs[code[a + 3]] = value
        if code[a + 4] >= 0:
            out = code[a + 4]
            regs[out], regs[out + 1], regs[out + 2] = r, g, b
