"""The pattern textures of shader programs (programs.py): Checker, Gradient, Wave, Magic, Brick and Gabor,
as Cycles evaluates them. Opcodes 270-299; each instruction's operands are register indices and integer
parameters, in the order its comment gives, and every texture writes its colour (three registers) at `out`
and its factor after it (Gabor: its Value, Phase and Intensity).

Cycles computes these textures in float32, and the checker's, the brick's and the wave's edges, the magic
texture's chain of sines and the hashes' inputs depend on where float32 rounds: so the numbers here are
rounded to float32 (_f) after each step where Cycles rounds, and Cycles' float32 constants are written as
float32 gives them."""

import math

import numpy as np

from ..kernels.jit import compiled
from .hashes import hash_float3_to_float, hash_float4_to_float
from .nodes_noise import noise_fbm

OP_CHECKER = 270        # [vector, colour 1, colour 2, scale, out]
OP_GRADIENT = 271       # [type (GRADIENT), vector, out]
OP_MAGIC = 272          # [depth, vector, scale, distortion, out]
OP_BRICK = 273          # [offset frequency, squash frequency, vector, colour 1, colour 2, mortar colour, scale,
#                          mortar size, mortar smooth, bias, brick width, row height, offset, squash, out]
OP_WAVE = 274          # [type (0 bands, 1 rings), direction (bands: X, Y, Z, diagonal; rings: X, Y, Z,
#                          spherical), profile (sine, saw, triangle), vector, scale, distortion, detail,
#                          detail scale, detail roughness, phase offset, out]
OP_GABOR = 275          # [type (0 2D, 1 3D), vector, scale, frequency, anisotropy, orientation 2D,
#                          orientation 3D, out]: Value at out, Phase at out + 1, Intensity at out + 2

GRADIENT = ("LINEAR", "QUADRATIC", "EASING", "DIAGONAL", "RADIAL", "QUADRATIC_SPHERE", "SPHERICAL")


def _float32(x):
    return float(np.float32(x))


# Cycles' own float32 constants
PI = _float32(math.pi)
TWO_PI = _float32(2.0 * math.pi)
HALF_PI = _float32(0.5 * math.pi)
# Cycles' kernels are built with fast math, which makes the wave's division by 2 pi a product with its
# float32 reciprocal (its saw and triangle near 0 show the difference)
INVERSE_TWO_PI = _float32(1.0 / TWO_PI)
NUDGE = _float32(0.000001)          # the checker's and the wave's shift off unit coordinates ...
SHRINK = _float32(0.999999)         # ... and their scale towards the origin; the gradient's sphere's bias

# The magic texture's turbulence, one step per level of depth (1 to 10): which of x, y, z (0, 1, 2) the
# step sets, whether by a sine (1) or a cosine (0), the sign of that, and the signs of x, y and z in the
# argument; after each step the value set is multiplied by the distortion.
MAGIC_STEPS = (1, 0, -1, 1, -1, 1,
               0, 0, 1, 1, -1, -1,
               2, 1, 1, -1, -1, -1,
               0, 0, -1, -1, 1, -1,
               1, 1, -1, -1, 1, 1,
               1, 0, -1, -1, 1, 1,
               0, 0, 1, 1, 1, 1,
               2, 1, 1, 1, 1, -1,
               0, 0, -1, -1, -1, 1,
               1, 1, -1, 1, -1, 1)

GABOR_IMPULSES = 8                  # impulses per cell, as Cycles has them
# six standard deviations of the sum of impulses: sqrt(impulses x 1/2 (the weights' second moment) x the
# squared kernel's integral, 1/4 in 2D and 1/(4 sqrt 2) in 3D), in float32
GABOR_NORMALISE_2D = _float32(6.0 * _float32(math.sqrt(GABOR_IMPULSES * 0.5 * 0.25)))
GABOR_NORMALISE_3D = _float32(6.0 * _float32(math.sqrt(
    _float32(GABOR_IMPULSES * 0.5 * _float32(1.0 / _float32(4.0 * _float32(math.sqrt(2.0))))))))


@compiled(inline="always")
def _f(x):
    """x rounded to float32, as Cycles holds it."""
    return np.float64(np.float32(x))


@compiled(inline="always")
def _floor_to_int(x):
    """floorf then a cast to a 32-bit int, as x86 gives it (out of range or NaN: INT_MIN)."""
    x = math.floor(x)
    if not (-2147483648.0 <= x < 2147483648.0):
        return -2147483648
    return int(x)


@compiled(inline="always")
def _put_colour(regs, out, r, g, b, fac):
    regs[out] = r
    regs[out + 1] = g
    regs[out + 2] = b
    regs[out + 3] = fac


@compiled(inline="always")
def _checker_parity(x, scale):
    """Whether a coordinate's cell (scaled, nudged off the unit lines as Cycles does) is odd: 1 or 0."""
    p = _f(_f(_f(x) * scale) + NUDGE)
    return abs(_floor_to_int(_f(p * SHRINK))) % 2


@compiled()
def checker(code, a, regs):
    v, out = code[a], code[a + 4]
    scale = _f(regs[code[a + 3]])
    x = _checker_parity(regs[v], scale)
    y = _checker_parity(regs[v + 1], scale)
    z = _checker_parity(regs[v + 2], scale)
    # x and y of the same parity with z odd, or of different parities with z even
    on = (1 if x == y else 0) == z
    c = code[a + 1] if on else code[a + 2]
    _put_colour(regs, out, regs[c], regs[c + 1], regs[c + 2], 1.0 if on else 0.0)


@compiled()
def gradient(code, a, regs):
    kind, v, out = code[a], code[a + 1], code[a + 2]
    x, y, z = _f(regs[v]), _f(regs[v + 1]), _f(regs[v + 2])
    if kind == 0:
        f = x
    elif kind == 1:
        r = max(x, 0.0)
        f = r * r
    elif kind == 2:
        r = min(max(x, 0.0), 1.0)
        t = _f(r * r)
        f = _f(3.0 * t) - _f(_f(2.0 * t) * r)
    elif kind == 3:
        f = _f(x + y) * 0.5
    elif kind == 4:
        f = _f(_f(math.atan2(y, x)) / TWO_PI) + 0.5
    else:
        length = _f(math.sqrt(_f(_f(_f(x * x) + _f(y * y)) + _f(z * z))))
        r = max(_f(SHRINK - length), 0.0)
        f = r * r if kind == 5 else r
    f = min(max(_f(f), 0.0), 1.0)
    _put_colour(regs, out, f, f, f, f)


@compiled()
def magic(code, a, regs):
    depth, v, out = code[a], code[a + 1], code[a + 4]
    scale, distortion = _f(regs[code[a + 2]]), _f(regs[code[a + 3]])
    # Cycles wraps each scaled coordinate into one period first (fmod is exact, as fmodf is)
    px = np.fmod(_f(_f(regs[v]) * scale), TWO_PI)
    py = np.fmod(_f(_f(regs[v + 1]) * scale), TWO_PI)
    pz = np.fmod(_f(_f(regs[v + 2]) * scale), TWO_PI)
    x = _f(math.sin(_f(_f(_f(px + py) + pz) * 5.0)))
    y = _f(math.cos(_f(_f(_f(-px + py) - pz) * 5.0)))
    z = -_f(math.cos(_f(_f(_f(-px - py) + pz) * 5.0)))
    if depth > 0:
        x, y, z = _f(x * distortion), _f(y * distortion), _f(z * distortion)
    for step in range(min(depth, 10)):
        k = 6 * step
        t = _f(_f(MAGIC_STEPS[k + 3] * x + MAGIC_STEPS[k + 4] * y) + MAGIC_STEPS[k + 5] * z)
        wave = _f(math.sin(t)) if MAGIC_STEPS[k + 1] == 1 else _f(math.cos(t))
        value = _f(MAGIC_STEPS[k + 2] * wave * distortion)
        if MAGIC_STEPS[k] == 0:
            x = value
        elif MAGIC_STEPS[k] == 1:
            y = value
        else:
            z = value
    if distortion != 0.0:
        d = 2.0 * distortion
        x, y, z = _f(x / d), _f(y / d), _f(z / d)
    r, g, b = _f(0.5 - x), _f(0.5 - y), _f(0.5 - z)
    _put_colour(regs, out, r, g, b, _f(_f(r + g) + b) / 3.0)


@compiled(inline="always")
def _brick_noise(n):
    """Cycles' fast integer noise of a brick's number, in [0, 1)."""
    mask = 0xFFFFFFFF
    n = (n + 1013) & 0x7FFFFFFF
    n = (n >> 13) ^ n
    square = (n * n) & mask
    nn = (((square * 60493 + 19990303) & mask) * n + 1376312589) & 0x7FFFFFFF
    return _f(np.float32(nn)) / 2147483648.0


@compiled(inline="always")
def _smoothstep(f):
    if f <= 0.0:
        return 0.0
    if f >= 1.0:
        return 1.0
    ff = _f(f * f)
    return _f(_f(3.0 * ff) - _f(_f(2.0 * ff) * f))


@compiled()
def _brick_cell(px, py, mortar_size, mortar_smooth, bias, width, height, offset_amount, offset_frequency,
                squash_amount, squash_frequency):
    """(tint, mortar) of the point (px, py), float32 as Cycles' svm_brick."""
    row = _floor_to_int(_f(py / height))
    offset = 0.0
    if offset_frequency != 0 and squash_frequency != 0:
        if row % squash_frequency == 0:
            width = _f(width * squash_amount)
        if row % offset_frequency == 0:
            offset = _f(width * offset_amount)
    shifted = _f(px + offset)
    brick = _floor_to_int(_f(shifted / width))
    x = _f(shifted - _f(width * np.float32(brick)))
    y = _f(py - _f(height * np.float32(row)))
    tint = min(max(_f(_brick_noise(((row << 16) + (brick & 0xFFFF)) & 0xFFFFFFFF) + bias), 0.0), 1.0)
    nearest = min(min(x, y), min(_f(width - x), _f(height - y)))
    if nearest >= mortar_size:
        return tint, 0.0
    if mortar_smooth == 0.0:
        return tint, 1.0
    return tint, _smoothstep(_f(_f(1.0 - _f(nearest / mortar_size)) / mortar_smooth))


@compiled()
def brick(code, a, regs):
    v, c1, c2, cm, out = code[a + 2], code[a + 3], code[a + 4], code[a + 5], code[a + 14]
    scale = _f(regs[code[a + 6]])
    tint, f = _brick_cell(_f(_f(regs[v]) * scale), _f(_f(regs[v + 1]) * scale), _f(regs[code[a + 7]]),
                          _f(regs[code[a + 8]]), _f(regs[code[a + 9]]), _f(regs[code[a + 10]]),
                          _f(regs[code[a + 11]]), _f(regs[code[a + 12]]), code[a], _f(regs[code[a + 13]]),
                          code[a + 1])
    for i in range(3):
        colour = regs[c1 + i]
        if f != 1.0:
            colour = (1.0 - tint) * colour + tint * regs[c2 + i]
        regs[out + i] = colour * (1.0 - f) + regs[cm + i] * f
    regs[out + 3] = f


@compiled(inline="always")
def _length3(x, y, z):
    return _f(math.sqrt(_f(_f(_f(x * x) + _f(y * y)) + _f(z * z))))


@compiled()
def _wave(kind, direction, profile, x, y, z, distortion, detail, detail_scale, roughness, phase):
    """Cycles' svm_wave at the scaled point (x, y, z), float32 as it."""
    x, y, z = _f(_f(x + NUDGE) * SHRINK), _f(_f(y + NUDGE) * SHRINK), _f(_f(z + NUDGE) * SHRINK)
    if kind == 0:
        if direction == 3:
            n = _f(_f(_f(x + y) + z) * 10.0)
        else:
            n = _f((x if direction == 0 else y if direction == 1 else z) * 20.0)
    else:
        n = _f(_length3(0.0 if direction == 0 else x, 0.0 if direction == 1 else y, 0.0 if direction == 2 else z)
               * 20.0)
    n = _f(n + phase)
    if distortion != 0.0:
        # the distortion's fBM: lacunarity 2, normalised; octaves beyond the socket's 15 are not summed
        fbm = noise_fbm(3, _f(x * detail_scale), _f(y * detail_scale), _f(z * detail_scale), 0.0, min(detail, 15.0),
                        roughness, 2.0, True)
        n = _f(n + _f(distortion * _f(_f(fbm * 2.0) - 1.0)))
    if profile == 0:
        return _f(0.5 + _f(0.5 * _f(math.sin(_f(n - HALF_PI)))))
    n = _f(n * INVERSE_TWO_PI)
    if profile == 1:
        return _f(n - math.floor(n))
    return _f(abs(_f(n - math.floor(_f(n + 0.5)))) * 2.0)


@compiled()
def wave(code, a, regs):
    v, out = code[a + 3], code[a + 10]
    scale = _f(regs[code[a + 4]])
    f = _wave(code[a], code[a + 1], code[a + 2], _f(_f(regs[v]) * scale), _f(_f(regs[v + 1]) * scale),
              _f(_f(regs[v + 2]) * scale), _f(regs[code[a + 5]]), _f(regs[code[a + 6]]), _f(regs[code[a + 7]]),
              _f(regs[code[a + 8]]), _f(regs[code[a + 9]]))
    _put_colour(regs, out, f, f, f, f)


@compiled(inline="always")
def _gabor_kernel(d2, dot, weight):
    """An impulse's phasor at squared distance d2 from it, whose position along the frequency vector is
    `dot`: the Gaussian of unit width, windowed by Hann's, turned by 2 pi dot; weight 1 or -1."""
    hann = _f(0.5 + _f(0.5 * _f(math.cos(_f(PI * d2)))))
    envelope = _f(_f(math.exp(_f(-PI * d2))) * hann)
    angle = _f(TWO_PI * dot)
    return weight * _f(envelope * _f(math.cos(angle))), weight * _f(envelope * _f(math.sin(angle)))


@compiled()
def _gabor_cell_2d(gx, gy, px, py, frequency, isotropy, orientation):
    """The sum of the impulses of cell (gx, gy) at (px, py) in the cell's own coordinates."""
    re = im = 0.0
    gx, gy = float(gx), float(gy)       # the hashes take the cell's corner as float32 numbers
    for k in range(GABOR_IMPULSES):
        s = 3.0 * k
        turn = _f(_f(hash_float3_to_float(gx, gy, s) - 0.5) * PI)
        angle = _f(orientation + _f(turn * isotropy))
        qx = _f(px - hash_float3_to_float(gx, gy, s + 1.0))
        qy = _f(py - hash_float3_to_float(s + 1.0, gx, gy))
        d2 = _f(_f(qx * qx) + _f(qy * qy))
        if d2 >= 1.0:
            continue
        fx, fy = _f(frequency * _f(math.cos(angle))), _f(frequency * _f(math.sin(angle)))
        weight = -1.0 if hash_float3_to_float(gx, gy, s + 2.0) < 0.5 else 1.0
        a, b = _gabor_kernel(d2, _f(_f(qx * fx) + _f(qy * fy)), weight)
        re, im = _f(re + a), _f(im + b)
    return re, im


@compiled()
def _gabor_2d(x, y, frequency, isotropy, orientation):
    cx, cy = math.floor(x), math.floor(y)
    lx, ly = _f(x - cx), _f(y - cy)
    re = im = 0.0
    for j in range(-1, 2):
        for i in range(-1, 2):
            a, b = _gabor_cell_2d(cx + i, cy + j, _f(lx - i), _f(ly - j), frequency, isotropy, orientation)
            re, im = _f(re + a), _f(im + b)
    return re, im


@compiled(inline="always")
def _gabor_orientation(ox, oy, oz, isotropy, gx, gy, gz, s):
    """An impulse's direction: the base direction turned by random angles in spherical coordinates."""
    if isotropy == 0.0:
        return ox, oy, oz
    inclination = _f(math.acos(oz))
    azimuth = (-1.0 if oy < 0.0 else 1.0) * _f(math.acos(_f(ox / _f(math.sqrt(_f(_f(ox * ox) + _f(oy * oy)))))))
    inclination = _f(inclination + _f(_f(hash_float4_to_float(gx, gy, gz, s) * PI) * isotropy))
    azimuth = _f(azimuth + _f(_f(hash_float4_to_float(gz, gx, s, gy) * PI) * isotropy))
    sine = _f(math.sin(inclination))
    return _f(sine * _f(math.cos(azimuth))), _f(sine * _f(math.sin(azimuth))), _f(math.cos(inclination))


@compiled()
def _gabor_cell_3d(gx, gy, gz, px, py, pz, frequency, isotropy, ox, oy, oz):
    re = im = 0.0
    gx, gy, gz = float(gx), float(gy), float(gz)
    for k in range(GABOR_IMPULSES):
        s = 3.0 * k
        dx, dy, dz = _gabor_orientation(ox, oy, oz, isotropy, gx, gy, gz, s)
        c = s + 1.0
        qx = _f(px - hash_float4_to_float(gx, gy, gz, c))
        qy = _f(py - hash_float4_to_float(gz, gx, c, gy))
        qz = _f(pz - hash_float4_to_float(c, gz, gy, gx))
        d2 = _f(_f(_f(qx * qx) + _f(qy * qy)) + _f(qz * qz))
        if d2 >= 1.0:
            continue
        fx, fy, fz = _f(frequency * dx), _f(frequency * dy), _f(frequency * dz)
        weight = -1.0 if hash_float4_to_float(gx, gy, gz, s + 2.0) < 0.5 else 1.0
        a, b = _gabor_kernel(d2, _f(_f(_f(qx * fx) + _f(qy * fy)) + _f(qz * fz)), weight)
        re, im = _f(re + a), _f(im + b)
    return re, im


@compiled()
def _gabor_3d(x, y, z, frequency, isotropy, ox, oy, oz):
    cx, cy, cz = math.floor(x), math.floor(y), math.floor(z)
    lx, ly, lz = _f(x - cx), _f(y - cy), _f(z - cz)
    re = im = 0.0
    for m in range(-1, 2):
        for j in range(-1, 2):
            for i in range(-1, 2):
                a, b = _gabor_cell_3d(cx + i, cy + j, cz + m, _f(lx - i), _f(ly - j), _f(lz - m), frequency,
                                      isotropy, ox, oy, oz)
                re, im = _f(re + a), _f(im + b)
    return re, im


@compiled()
def gabor(code, a, regs):
    kind, v, out = code[a], code[a + 1], code[a + 7]
    scale = _f(regs[code[a + 2]])
    x, y, z = _f(_f(regs[v]) * scale), _f(_f(regs[v + 1]) * scale), _f(_f(regs[v + 2]) * scale)
    frequency = max(0.001, _f(regs[code[a + 3]]))
    isotropy = _f(1.0 - min(max(_f(regs[code[a + 4]]), 0.0), 1.0))
    if kind == 0:
        re, im = _gabor_2d(x, y, frequency, isotropy, _f(regs[code[a + 5]]))
        normalise = GABOR_NORMALISE_2D
    else:
        o = code[a + 6]
        ox, oy, oz = _f(regs[o]), _f(regs[o + 1]), _f(regs[o + 2])
        length = _f(math.sqrt(_f(_f(_f(ox * ox) + _f(oy * oy)) + _f(oz * oz))))
        re, im = _gabor_3d(x, y, z, frequency, isotropy, _f(ox / length), _f(oy / length), _f(oz / length))
        normalise = GABOR_NORMALISE_3D
    regs[out] = _f(_f(_f(im / normalise) * 0.5) + 0.5)
    regs[out + 1] = _f(_f(math.atan2(im, re) + PI) / TWO_PI)
    regs[out + 2] = _f(_f(math.sqrt(_f(_f(re * re) + _f(im * im)))) / normalise)


@compiled()
def run(op, code, a, regs):
    if op == OP_CHECKER:
        checker(code, a, regs)
    elif op == OP_GRADIENT:
        gradient(code, a, regs)
    elif op == OP_MAGIC:
        magic(code, a, regs)
    elif op == OP_BRICK:
        brick(code, a, regs)
    elif op == OP_WAVE:
        wave(code, a, regs)
    elif op == OP_GABOR:
        gabor(code, a, regs)
