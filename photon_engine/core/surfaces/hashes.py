"""The hashes procedural textures are defined by: Bob Jenkins' lookup3 on 32-bit words, as Cycles' textures
hash their cells (so that a Noise or Voronoi texture gives Cycles' own values), and the bits of float32
numbers they hash. Words are held in int64 and masked to 32 bits after every step."""


import numpy as np

from ..kernels.jit import compiled

MASK = 0xFFFFFFFF
_SEED = 0xDEADBEEF
# lookup3's starting word for a hash of three words (hash_uint3), for code that computes it itself
START3 = (_SEED + (3 << 2) + 13) & MASK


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
    a = b = c = START3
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


def _bits_factory():
    """An intrinsic: the 32 bits of a float32 number as an unsigned word (C's reinterpretation)."""
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def bits(typingctx, x):
        def codegen(context, builder, signature, args):
            return builder.zext(builder.bitcast(args[0], ir.IntType(32)), ir.IntType(64))
        return types.int64(types.float32), codegen
    return bits


_bits = _bits_factory()


@compiled(inline="always")
def float_bits(x):
    """The bits (a 32-bit word) of x rounded to float32, as C's reinterpretation of a float gives them (a
    NaN's as the quiet NaN's)."""
    f = np.float32(x)
    if f != f:
        return 0x7FC00000
    return _bits(f)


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




# --- a cell's hashes as several numbers (the 1D Voronoi's feature points and colours) -------------------
# Cycles makes each further number by hashing the cell with a constant appended (1, 2). Each is compiled
# once, out of line: inlined at every use, a loop over cells took minutes to compile.

@compiled()
def cell_hash(x):
    return hash_float_to_float(x)


@compiled()
def cell_hash2(x, y):
    return hash_float2_to_float(x, y)


@compiled(inline="always")
def hash_float_to_float3(x):
    return cell_hash(x), cell_hash2(x, 1.0), cell_hash2(x, 2.0)

# --- PCG hashes of integer cells (Voronoi in 2D-4D since Blender 4.1) ------------------------------------
# The 2D, 3D and 4D PCG hashes of Jarzynski and Olano, "Hash Functions for GPU Rendering" (JCGT 2020), on
# signed 32-bit integers as Cycles has them: the words multiplied by 1664525 and offset by 1013904223,
# mixed, shifted right by 16 (arithmetically: the words are signed) and xored, mixed again, and the sign bit
# cleared; a number is the word / 2^31, its word rounded to float32 first.
PCG_MULTIPLIER, PCG_INCREMENT = 1664525, 1013904223


@compiled(inline="always")
def _pcg_start(x):
    return (np.int64(x) * PCG_MULTIPLIER + PCG_INCREMENT) & MASK


@compiled(inline="always")
def _pcg_shift(x):
    """x ^ (x >> 16), x read as a signed 32-bit word."""
    signed = x - 0x100000000 if x >= 0x80000000 else x
    return (x ^ (signed >> 16)) & MASK


@compiled(inline="always")
def _pcg_float(x):
    return np.float64(np.float32(x & 0x7FFFFFFF)) * (1.0 / 2147483648.0)


@compiled()
def hash_int2_to_float2(kx, ky):
    x, y = _pcg_start(kx), _pcg_start(ky)
    for step in range(2):
        x = (x + y * PCG_MULTIPLIER) & MASK
        y = (y + x * PCG_MULTIPLIER) & MASK
        if step == 0:
            x, y = _pcg_shift(x), _pcg_shift(y)
    return _pcg_float(x), _pcg_float(y)


@compiled()
def hash_int3_to_float3(kx, ky, kz):
    x, y, z = _pcg_start(kx), _pcg_start(ky), _pcg_start(kz)
    for step in range(2):
        x = (x + y * z) & MASK
        y = (y + z * x) & MASK
        z = (z + x * y) & MASK
        if step == 0:
            x, y, z = _pcg_shift(x), _pcg_shift(y), _pcg_shift(z)
    return _pcg_float(x), _pcg_float(y), _pcg_float(z)


@compiled()
def hash_int4_to_float4(kx, ky, kz, kw):
    x, y, z, w = _pcg_start(kx), _pcg_start(ky), _pcg_start(kz), _pcg_start(kw)
    for step in range(2):
        x = (x + y * w) & MASK
        y = (y + z * x) & MASK
        z = (z + x * y) & MASK
        w = (w + y * z) & MASK
        if step == 0:
            x, y, z, w = _pcg_shift(x), _pcg_shift(y), _pcg_shift(z), _pcg_shift(w)
    return _pcg_float(x), _pcg_float(y), _pcg_float(z), _pcg_float(w)
