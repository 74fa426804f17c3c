"""The hashes procedural textures are defined by: Bob Jenkins' lookup3 on 32-bit words, as Cycles' textures
hash their cells (so that a Noise or Voronoi texture gives Cycles' own values), and the bits of float32
numbers they hash. Words are held in int64 and masked to 32 bits after every step."""

import math

import numpy as np

from ..kernels.jit import compiled

MASK = 0xFFFFFFFF
_SEED = 0xDEADBEEF


@compiled(inline="always")
def _rot(x, k):
    return ((x << k) | (x >> (32 - k))) & MASK


@compiled(inline="always")
def _final(a, b, c):
    c = ((c ^ b) - _rot(b, 14)) & MASK
    a = ((a ^ c) - _rot(c, 11)) & MASK
    b = ((b ^ a) - _rot(a, 25)) & MASK
    c = ((c ^ b) - _rot(b, 16)) & MASK
    a = ((a ^ c) - _rot(c, 4)) & MASK
    b = ((b ^ a) - _rot(a, 14)) & MASK
    c = ((c ^ b) - _rot(b, 24)) & MASK
    return a, b, c


@compiled(inline="always")
def _mix(a, b, c):
    a = ((a - c) & MASK) ^ _rot(c, 4)
    c = (c + b) & MASK
    b = ((b - a) & MASK) ^ _rot(a, 6)
    a = (a + c) & MASK
    c = ((c - b) & MASK) ^ _rot(b, 8)
    b = (b + a) & MASK
    a = ((a - c) & MASK) ^ _rot(c, 16)
    c = (c + b) & MASK
    b = ((b - a) & MASK) ^ _rot(a, 19)
    a = (a + c) & MASK
    c = ((c - b) & MASK) ^ _rot(b, 4)
    b = (b + a) & MASK
    return a, b, c


@compiled(inline="always")
def hash_uint(kx):
    a = b = c = (_SEED + (1 << 2) + 13) & MASK
    a = (a + (np.int64(kx) & MASK)) & MASK
    return _final(a, b, c)[2]


@compiled(inline="always")
def hash_uint2(kx, ky):
    a = b = c = (_SEED + (2 << 2) + 13) & MASK
    a = (a + (np.int64(kx) & MASK)) & MASK
    b = (b + (np.int64(ky) & MASK)) & MASK
    return _final(a, b, c)[2]


@compiled(inline="always")
def hash_uint3(kx, ky, kz):
    a = b = c = (_SEED + (3 << 2) + 13) & MASK
    a = (a + (np.int64(kx) & MASK)) & MASK
    b = (b + (np.int64(ky) & MASK)) & MASK
    c = (c + (np.int64(kz) & MASK)) & MASK
    return _final(a, b, c)[2]


@compiled(inline="always")
def hash_uint4(kx, ky, kz, kw):
    a = b = c = (_SEED + (4 << 2) + 13) & MASK
    a = (a + (np.int64(kx) & MASK)) & MASK
    b = (b + (np.int64(ky) & MASK)) & MASK
    c = (c + (np.int64(kz) & MASK)) & MASK
    a, b, c = _mix(a, b, c)
    a = (a + (np.int64(kw) & MASK)) & MASK
    return _final(a, b, c)[2]


@compiled(inline="always")
def uint_to_float(n):
    """A hash in [0, 1], as Cycles turns one into a number (n / (2^32 - 1), in float32)."""
    return np.float64(np.float32(np.float32(n) * np.float32(1.0 / 4294967295.0)))


@compiled(inline="always")
def float_bits(x):
    """The bits (a 32-bit word) of x rounded to float32, as C's reinterpretation of a float gives them."""
    f = np.float64(np.float32(x))
    if math.isnan(f):
        return 0x7FC00000
    sign = 0x80000000 if math.copysign(1.0, f) < 0.0 else 0
    f = abs(f)
    if f == 0.0:
        return sign
    if math.isinf(f):
        return sign | 0x7F800000
    m, e = math.frexp(f)                    # f = m 2^e, 0.5 <= m < 1
    exponent = e + 126
    if exponent <= 0:                       # subnormal: f / 2^-149 texels of the smallest step
        return sign | int(f * 713623846352979940529142984724747568191373312.0)
    return sign | (exponent << 23) | (int((m * 2.0 - 1.0) * 8388608.0) & 0x7FFFFF)


@compiled(inline="always")
def hash_float_to_float(x):
    return uint_to_float(hash_uint(float_bits(x)))


@compiled(inline="always")
def hash_float2_to_float(x, y):
    return uint_to_float(hash_uint2(float_bits(x), float_bits(y)))


@compiled(inline="always")
def hash_float3_to_float(x, y, z):
    return uint_to_float(hash_uint3(float_bits(x), float_bits(y), float_bits(z)))


@compiled(inline="always")
def hash_float4_to_float(x, y, z, w):
    return uint_to_float(hash_uint4(float_bits(x), float_bits(y), float_bits(z), float_bits(w)))
