"""The colour nodes of shader programs (programs.py): Mix (every data type and blend mode), Color Ramp,
the curves, Separate and Combine Color, Hue/Saturation/Value, Invert, Bright/Contrast, Gamma, RGB to BW,
Blackbody and Wavelength, as Cycles evaluates them. Opcodes 150-199; each instruction's operands are
register indices and integer parameters, in the order its comment gives.

Color Ramp and the curves are looked up in tables made at export, as Cycles makes them (Blender's own
evaluation of the ramp or curve mapping at TABLE_SIZE + 1 evenly spaced points): the table's float32
numbers travel in the instruction itself, one word each (their bits), since a table of 257 colours does
not fit in the registers.
"""

import math

import numpy as np

from ..kernels.jit import compiled

OP_MIX_COLOR = 150      # [blend, clamp factor, clamp result, factor, a, b, out]
OP_MIX_FLOAT = 151      # [clamp factor, factor, a, b, out]
OP_MIX_VECTOR = 152     # [clamp factor, non-uniform, factor (1 or 3 registers), a, b, out]
OP_SEPARATE_COLOR = 153  # [mode, colour, out]: three numbers from out
OP_COMBINE_COLOR = 154  # [mode, r, g, b, out]
OP_HUE_SATURATION = 155  # [hue, saturation, value, factor, colour, out]
OP_INVERT = 156         # [factor, colour, out]
OP_BRIGHT_CONTRAST = 157  # [colour, brightness, contrast, out]
OP_GAMMA = 158          # [colour, gamma, out]
OP_BLACKBODY = 159      # [temperature, matrix (9 registers: Rec.709 to the working space), out]
OP_WAVELENGTH = 160     # [wavelength, matrix (9 registers: XYZ to the working space), out]
OP_RAMP = 161           # [factor, colour out, alpha out, interpolate, entries, table (entries x 4 words)]
OP_CURVES = 162         # [factor, colour, out, extrapolate, min x, max x, entries, table (entries x 3 words)]
OP_CURVE = 163          # [factor, value, out, extrapolate, min x, max x, entries, table (entries words)]
OP_RGB_TO_BW = 164      # [colour, weights (3 registers: the working space's luminance), out]

# The blend modes, in the order of Cycles' NodeMix (a blend's number is its index here)
BLENDS = ("MIX", "ADD", "MULTIPLY", "SUBTRACT", "SCREEN", "DIVIDE", "DIFFERENCE", "DARKEN", "LIGHTEN",
          "OVERLAY", "DODGE", "BURN", "HUE", "SATURATION", "VALUE", "COLOR", "SOFT_LIGHT", "LINEAR_LIGHT",
          "EXCLUSION")
COLOR_MODES = ("RGB", "HSV", "HSL")

# Cycles' ramp and curve tables: RAMP_TABLE_SIZE steps, so one entry more
TABLE_SIZE = 256

# Cycles' fit of the black body's colour in Rec.709 between 800 K and 12000 K: a / T + b T + c for red
# and green, ((a T + b) T + c) T + d for blue, one row per range of temperatures (from the lowest)
_BLACKBODY_FROM = np.array([965.0, 1167.0, 1449.0, 1902.0, 3315.0, 6365.0])
_BLACKBODY_R = np.array([
    [1.61919106e+03, -2.05010916e-03, 5.02995757e+00], [2.48845471e+03, -1.11330907e-03, 3.22621544e+00],
    [3.34143193e+03, -4.86551192e-04, 1.76486769e+00], [4.09461742e+03, -1.27446582e-04, 7.25731635e-01],
    [4.67028036e+03, 2.91258199e-05, 1.26703442e-01], [4.59509185e+03, 2.87495649e-05, 1.50345020e-01],
    [3.78717450e+03, 9.35907826e-06, 3.99075871e-01]], np.float32).astype(np.float64)
_BLACKBODY_G = np.array([
    [-4.88999748e+02, 6.04330754e-04, -7.55807526e-02], [-7.55994277e+02, 3.16730098e-04, 4.78306139e-01],
    [-1.02363977e+03, 1.20223470e-04, 9.36662319e-01], [-1.26571316e+03, 4.87340896e-06, 1.27054498e+00],
    [-1.42529332e+03, -4.01150431e-05, 1.43972784e+00], [-1.17554822e+03, -2.16378048e-05, 1.30408023e+00],
    [-5.00799571e+02, -4.59832026e-06, 1.09098763e+00]], np.float32).astype(np.float64)
_BLACKBODY_B = np.array([
    [5.96945309e-11, -4.85742887e-08, -9.70622247e-05, -4.07936148e-03],
    [2.40430366e-11, 5.55021075e-08, -1.98503712e-04, 2.89312858e-02],
    [-1.40949732e-11, 1.89878968e-07, -3.56632824e-04, 9.10767778e-02],
    [-3.61460868e-11, 2.84822009e-07, -4.93211319e-04, 1.56723440e-01],
    [-1.97075738e-11, 1.75359352e-07, -2.50542825e-04, -2.22783266e-02],
    [-1.61997957e-13, -1.64216008e-08, 3.86216271e-04, -7.38077418e-01],
    [6.72650283e-13, -2.73078809e-08, 4.24098264e-04, -7.52335691e-01]], np.float32).astype(np.float64)
# its colour above 12000 K and below 800 K (where the light is very dim)
_BLACKBODY_HOT = (0.8262954810464208, 0.9945080501520986, 1.566307710274283)
_BLACKBODY_COLD = (5.413294490189271, -0.20319390035873933, -0.0822535242887164)

# The CIE 1931 colour matching functions (x, y, z) from 380 nm to 780 nm in 5 nm steps, at four decimals,
# the table the Wavelength node interpolates
_CIE_XYZ = np.array([
    0.0014, 0.0000, 0.0065, 0.0022, 0.0001, 0.0105, 0.0042, 0.0001, 0.0201, 0.0076, 0.0002, 0.0362,
    0.0143, 0.0004, 0.0679, 0.0232, 0.0006, 0.1102, 0.0435, 0.0012, 0.2074, 0.0776, 0.0022, 0.3713,
    0.1344, 0.0040, 0.6456, 0.2148, 0.0073, 1.0391, 0.2839, 0.0116, 1.3856, 0.3285, 0.0168, 1.6230,
    0.3483, 0.0230, 1.7471, 0.3481, 0.0298, 1.7826, 0.3362, 0.0380, 1.7721, 0.3187, 0.0480, 1.7441,
    0.2908, 0.0600, 1.6692, 0.2511, 0.0739, 1.5281, 0.1954, 0.0910, 1.2876, 0.1421, 0.1126, 1.0419,
    0.0956, 0.1390, 0.8130, 0.0580, 0.1693, 0.6162, 0.0320, 0.2080, 0.4652, 0.0147, 0.2586, 0.3533,
    0.0049, 0.3230, 0.2720, 0.0024, 0.4073, 0.2123, 0.0093, 0.5030, 0.1582, 0.0291, 0.6082, 0.1117,
    0.0633, 0.7100, 0.0782, 0.1096, 0.7932, 0.0573, 0.1655, 0.8620, 0.0422, 0.2257, 0.9149, 0.0298,
    0.2904, 0.9540, 0.0203, 0.3597, 0.9803, 0.0134, 0.4334, 0.9950, 0.0087, 0.5121, 1.0000, 0.0057,
    0.5945, 0.9950, 0.0039, 0.6784, 0.9786, 0.0027, 0.7621, 0.9520, 0.0021, 0.8425, 0.9154, 0.0018,
    0.9163, 0.8700, 0.0017, 0.9786, 0.8163, 0.0014, 1.0263, 0.7570, 0.0011, 1.0567, 0.6949, 0.0010,
    1.0622, 0.6310, 0.0008, 1.0456, 0.5668, 0.0006, 1.0026, 0.5030, 0.0003, 0.9384, 0.4412, 0.0002,
    0.8544, 0.3810, 0.0002, 0.7514, 0.3210, 0.0001, 0.6424, 0.2650, 0.0000, 0.5419, 0.2170, 0.0000,
    0.4479, 0.1750, 0.0000, 0.3608, 0.1382, 0.0000, 0.2835, 0.1070, 0.0000, 0.2187, 0.0816, 0.0000,
    0.1649, 0.0610, 0.0000, 0.1212, 0.0446, 0.0000, 0.0874, 0.0320, 0.0000, 0.0636, 0.0232, 0.0000,
    0.0468, 0.0170, 0.0000, 0.0329, 0.0119, 0.0000, 0.0227, 0.0082, 0.0000, 0.0158, 0.0057, 0.0000,
    0.0114, 0.0041, 0.0000, 0.0081, 0.0029, 0.0000, 0.0058, 0.0021, 0.0000, 0.0041, 0.0015, 0.0000,
    0.0029, 0.0010, 0.0000, 0.0020, 0.0007, 0.0000, 0.0014, 0.0005, 0.0000, 0.0010, 0.0004, 0.0000,
    0.0007, 0.0002, 0.0000, 0.0005, 0.0002, 0.0000, 0.0003, 0.0001, 0.0000, 0.0002, 0.0001, 0.0000,
    0.0002, 0.0001, 0.0000, 0.0001, 0.0000, 0.0000, 0.0001, 0.0000, 0.0000, 0.0001, 0.0000, 0.0000,
    0.0000, 0.0000, 0.0000], np.float32).astype(np.float64)
# Cycles' scale of the Wavelength node's colour (so that no component exceeds 1)
_WAVELENGTH_SCALE = 1.0 / 2.52


def table_words(values):
    """The words (int32) that carry float32 numbers in an instruction, as word_float reads them back."""
    return np.ascontiguousarray(values, np.float32).ravel().view(np.int32)


@compiled(inline="always")
def word_float(word):
    """The float32 number whose bits an instruction word holds (table_words' inverse)."""
    bits = np.int64(word) & 0xFFFFFFFF
    exponent = (bits >> 23) & 0xFF
    mantissa = bits & 0x7FFFFF
    sign = -1.0 if bits >> 31 else 1.0
    if exponent == 0:
        return sign * mantissa * 1.401298464324817e-45       # 2^-149: subnormals
    if exponent == 255:
        return sign * math.inf if mantissa == 0 else math.nan
    return sign * math.ldexp(float(mantissa | 0x800000), int(exponent) - 150)


@compiled(inline="always")
def _lerp(a, b, t):
    return (1.0 - t) * a + t * b


@compiled(inline="always")
def _saturate(x):
    return min(max(x, 0.0), 1.0)


# --- colour models --------------------------------------------------------------------------------------

@compiled(inline="always")
def rgb_to_hsv(r, g, b):
    cmax = max(r, max(g, b))
    cmin = min(r, min(g, b))
    delta = cmax - cmin
    s = delta / cmax if cmax != 0.0 else 0.0
    h = 0.0
    if s != 0.0:
        cr, cg, cb = (cmax - r) / delta, (cmax - g) / delta, (cmax - b) / delta
        if r == cmax:
            h = cb - cg
        elif g == cmax:
            h = 2.0 + cr - cb
        else:
            h = 4.0 + cg - cr
        h /= 6.0
        if h < 0.0:
            h += 1.0
    return h, s, cmax


@compiled(inline="always")
def hsv_to_rgb(h, s, v):
    if s == 0.0:
        return v, v, v
    if h == 1.0:
        h = 0.0
    h *= 6.0
    i = math.floor(h)
    f = h - i
    p = v * (1.0 - s)
    q = v * (1.0 - s * f)
    t = v * (1.0 - s * (1.0 - f))
    if i == 0.0:
        return v, t, p
    if i == 1.0:
        return q, v, p
    if i == 2.0:
        return p, v, t
    if i == 3.0:
        return p, q, v
    if i == 4.0:
        return t, p, v
    return v, p, q


@compiled(inline="always")
def rgb_to_hsl(r, g, b):
    cmax = max(r, max(g, b))
    cmin = min(r, min(g, b))
    lightness = min(1.0, (cmax + cmin) / 2.0)
    if cmax == cmin:
        return 0.0, 0.0, lightness
    delta = cmax - cmin
    s = delta / (2.0 - cmax - cmin) if lightness > 0.5 else delta / (cmax + cmin)
    if cmax == r:
        h = (g - b) / delta + (6.0 if g < b else 0.0)
    elif cmax == g:
        h = (b - r) / delta + 2.0
    else:
        h = (r - g) / delta + 4.0
    return h / 6.0, s, lightness


@compiled(inline="always")
def hsl_to_rgb(h, s, lightness):
    nr = _saturate(abs(h * 6.0 - 3.0) - 1.0)
    ng = _saturate(2.0 - abs(h * 6.0 - 2.0))
    nb = _saturate(2.0 - abs(h * 6.0 - 4.0))
    chroma = (1.0 - abs(2.0 * lightness - 1.0)) * s
    return (nr - 0.5) * chroma + lightness, (ng - 0.5) * chroma + lightness, (nb - 0.5) * chroma + lightness


# --- Mix --------------------------------------------------------------------------------------------------

# The blends that work on each channel alone, each operation rounded to float32 in the order Cycles computes
# it: where a result near 0 is the difference of numbers near 1 (Burn, Screen, Soft Light...), Cycles'
# rounding is larger than the comparison's floor, and doing as it does gives its numbers.

@compiled(inline="always")
def _r(x):
    return np.float64(np.float32(x))


@compiled(inline="always")
def _lerp32(a, b, t):
    """Cycles' interp(a, b, t): (1 - t) a + t b, in float32."""
    return _r(_r(_r(1.0 - t) * a) + _r(t * b))


@compiled(inline="always")
def _dodge(a, b, t):
    if a == 0.0:
        return a
    d = _r(1.0 - _r(t * b))
    if d <= 0.0:
        return 1.0
    return min(_r(a / d), 1.0)


@compiled(inline="always")
def _burn(a, b, t):
    d = _r(_r(1.0 - t) + _r(t * b))
    if d <= 0.0:
        return 0.0
    return _saturate(_r(1.0 - _r(_r(1.0 - a) / d)))


@compiled(inline="always")
def _overlay(a, b, t):
    tm = _r(1.0 - t)
    if a < 0.5:
        return _r(a * _r(tm + _r(_r(2.0 * t) * b)))
    return _r(1.0 - _r(_r(tm + _r(_r(2.0 * t) * _r(1.0 - b))) * _r(1.0 - a)))


@compiled(inline="always")
def _soft_light(a, b, t):
    screen = _r(1.0 - _r(_r(1.0 - b) * _r(1.0 - a)))
    return _r(_r(_r(1.0 - t) * a) + _r(t * _r(_r(_r(_r(1.0 - a) * b) * a) + _r(a * screen))))


@compiled(inline="always")
def _per_channel(blend, a, b, t):
    """The per-channel blend modes (all but Hue, Saturation, Value and Color) of float32 numbers a, b, t."""
    if blend == 1:
        return _lerp32(a, _r(a + b), t)
    if blend == 2:
        return _lerp32(a, _r(a * b), t)
    if blend == 3:
        return _lerp32(a, _r(a - b), t)
    if blend == 4:
        return _r(1.0 - _r(_r(_r(1.0 - t) + _r(t * _r(1.0 - b))) * _r(1.0 - a)))
    if blend == 5:
        return _r(_r(_r(1.0 - t) * a) + _r(_r(t * a) / b)) if b != 0.0 else a
    if blend == 6:
        return _lerp32(a, abs(_r(a - b)), t)
    if blend == 7:
        return _lerp32(a, min(a, b), t)
    if blend == 8:
        return _lerp32(a, max(a, b), t)
    if blend == 9:
        return _overlay(a, b, t)
    if blend == 10:
        return _dodge(a, b, t)
    if blend == 11:
        return _burn(a, b, t)
    if blend == 16:
        return _soft_light(a, b, t)
    if blend == 17:
        return _r(a + _r(t * _r(_r(2.0 * b) - 1.0)))
    if blend == 18:
        return max(_lerp32(a, _r(_r(a + b) - _r(_r(2.0 * a) * b)), t), 0.0)
    return _lerp32(a, b, t)


@compiled()
def mix_color(blend, t, ar, ag, ab, br, bg, bb):
    """Blend mode `blend` (an index into BLENDS) of colour b over colour a by factor t, as Cycles' Mix."""
    if blend < 12 or blend > 15:
        t = _r(t)
        return (_per_channel(blend, _r(ar), _r(br), t), _per_channel(blend, _r(ag), _r(bg), t),
                _per_channel(blend, _r(ab), _r(bb), t))
    h2, s2, v2 = rgb_to_hsv(br, bg, bb)
    h, s, v = rgb_to_hsv(ar, ag, ab)
    if blend == 14:                                 # Value: the value mixed, always
        return hsv_to_rgb(h, s, _lerp(v, v2, t))
    if blend == 13:                                 # Saturation: where a has a hue
        if s == 0.0:
            return ar, ag, ab
        return hsv_to_rgb(h, _lerp(s, s2, t), v)
    if s2 == 0.0:                                   # Hue and Color: where b has a hue
        return ar, ag, ab
    if blend == 12:
        r, g, b = hsv_to_rgb(h2, s, v)
    else:
        r, g, b = hsv_to_rgb(h2, s2, v)
    return _lerp(ar, r, t), _lerp(ag, g, t), _lerp(ab, b, t)


@compiled()
def _mix(op, code, a, regs):
    if op == OP_MIX_COLOR:
        t = regs[code[a + 3]]
        if code[a + 1] != 0:
            t = _saturate(t)
        x, y = code[a + 4], code[a + 5]
        r, g, b = mix_color(code[a], t, regs[x], regs[x + 1], regs[x + 2], regs[y], regs[y + 1], regs[y + 2])
        if code[a + 2] != 0:
            r, g, b = _saturate(r), _saturate(g), _saturate(b)
        out = code[a + 6]
        regs[out], regs[out + 1], regs[out + 2] = r, g, b
    elif op == OP_MIX_FLOAT:
        t = regs[code[a + 1]]
        if code[a] != 0:
            t = _saturate(t)
        regs[code[a + 4]] = regs[code[a + 2]] * (1.0 - t) + regs[code[a + 3]] * t
    else:
        f, x, y, out = code[a + 2], code[a + 3], code[a + 4], code[a + 5]
        for i in range(3):
            t = regs[f + i] if code[a + 1] != 0 else regs[f]
            if code[a] != 0:
                t = _saturate(t)
            regs[out + i] = regs[x + i] * (1.0 - t) + regs[y + i] * t


# --- the converters ---------------------------------------------------------------------------------------

@compiled()
def _separate_combine(op, code, a, regs):
    if op == OP_SEPARATE_COLOR:
        mode, at, out = code[a], code[a + 1], code[a + 2]
        r, g, b = regs[at], regs[at + 1], regs[at + 2]
        if mode == 1:
            r, g, b = rgb_to_hsv(r, g, b)
        elif mode == 2:
            r, g, b = rgb_to_hsl(r, g, b)
    else:
        mode, out = code[a], code[a + 4]
        r, g, b = regs[code[a + 1]], regs[code[a + 2]], regs[code[a + 3]]
        if mode == 1:
            r, g, b = hsv_to_rgb(r, g, b)
        elif mode == 2:
            r, g, b = hsl_to_rgb(r, g, b)
    regs[out], regs[out + 1], regs[out + 2] = r, g, b


@compiled()
def hue_saturation(hue, saturation, value, fac, r, g, b):
    """The Hue/Saturation/Value node: the hue turned (0.5 is none), saturation and value scaled, mixed by
    fac with the colour it was given, and no channel below 0."""
    h, s, v = rgb_to_hsv(r, g, b)
    h += hue + 0.5
    h -= math.floor(h)
    x, y, z = hsv_to_rgb(h, _saturate(s * saturation), v * value)
    return (max(fac * x + (1.0 - fac) * r, 0.0), max(fac * y + (1.0 - fac) * g, 0.0),
            max(fac * z + (1.0 - fac) * b, 0.0))


@compiled(inline="always")
def _gamma(c, gamma):
    return c ** gamma if c > 0.0 else c


@compiled()
def _adjust(op, code, a, regs):
    """Hue/Saturation/Value, Invert, Bright/Contrast, Gamma and RGB to BW."""
    if op == OP_HUE_SATURATION:
        at = code[a + 4]
        r, g, b = hue_saturation(regs[code[a]], regs[code[a + 1]], regs[code[a + 2]], regs[code[a + 3]],
                                 regs[at], regs[at + 1], regs[at + 2])
        out = code[a + 5]
    elif op == OP_INVERT:
        f, at, out = regs[code[a]], code[a + 1], code[a + 2]
        r, g, b = (f * (1.0 - regs[at]) + (1.0 - f) * regs[at], f * (1.0 - regs[at + 1]) + (1.0 - f) * regs[at + 1],
                   f * (1.0 - regs[at + 2]) + (1.0 - f) * regs[at + 2])
    elif op == OP_BRIGHT_CONTRAST:
        at, out = code[a], code[a + 3]
        contrast = regs[code[a + 2]]
        k = 1.0 + contrast
        m = regs[code[a + 1]] - contrast * 0.5
        r, g, b = max(k * regs[at] + m, 0.0), max(k * regs[at + 1] + m, 0.0), max(k * regs[at + 2] + m, 0.0)
    elif op == OP_RGB_TO_BW:
        at, w, out = code[a], code[a + 1], code[a + 2]
        # in float32, as Cycles' dot product: a grey near 0 is a difference of larger terms
        regs[out] = _r(_r(_r(regs[at] * regs[w]) + _r(regs[at + 1] * regs[w + 1])) + _r(regs[at + 2] * regs[w + 2]))
        return
    else:
        at, gamma, out = code[a], regs[code[a + 1]], code[a + 2]
        if gamma == 0.0:
            r, g, b = 1.0, 1.0, 1.0
        else:
            r, g, b = _gamma(regs[at], gamma), _gamma(regs[at + 1], gamma), _gamma(regs[at + 2], gamma)
    regs[out], regs[out + 1], regs[out + 2] = r, g, b


@compiled(inline="always")
def blackbody_rec709(t):
    """Cycles' fitted colour of a black body at t kelvin, in Rec.709 (negative outside its gamut)."""
    if t >= 12000.0:
        return _BLACKBODY_HOT
    if t < 800.0:
        return _BLACKBODY_COLD
    i = 0
    while i < 6 and t >= _BLACKBODY_FROM[i]:
        i += 1
    r, g, b = _BLACKBODY_R, _BLACKBODY_G, _BLACKBODY_B
    return (r[i, 0] / t + r[i, 1] * t + r[i, 2], g[i, 0] / t + g[i, 1] * t + g[i, 2],
            ((b[i, 0] * t + b[i, 1]) * t + b[i, 2]) * t + b[i, 3])


@compiled(inline="always")
def wavelength_xyz(nm):
    """The CIE colour matching functions at nm nanometres, linear between the table's 5 nm steps (0
    outside 380-780 nm)."""
    x = (nm - 380.0) * 0.2
    if not math.isfinite(x) or x <= -1.0 or x >= 80.0:
        return 0.0, 0.0, 0.0
    i = int(x)                                      # towards zero, as C's conversion
    f = x - i
    k = 3 * i
    return (_lerp(_CIE_XYZ[k], _CIE_XYZ[k + 3], f), _lerp(_CIE_XYZ[k + 1], _CIE_XYZ[k + 4], f),
            _lerp(_CIE_XYZ[k + 2], _CIE_XYZ[k + 5], f))


@compiled()
def _spectral(op, code, a, regs):
    """Blackbody and Wavelength: a colour from a fit or a table, into the working space, no channel below 0."""
    value, m, out = regs[code[a]], code[a + 1], code[a + 2]
    if op == OP_BLACKBODY:
        x, y, z = blackbody_rec709(value)
        scale = 1.0
    else:
        x, y, z = wavelength_xyz(value)
        scale = _WAVELENGTH_SCALE
    for i in range(3):
        c = regs[m + 3 * i] * x + regs[m + 3 * i + 1] * y + regs[m + 3 * i + 2] * z
        regs[out + i] = max(c * scale, 0.0)


# --- tables: Color Ramp and the curves -------------------------------------------------------------------

@compiled(inline="always")
def table_lookup(code, table, stride, channel, entries, f, interpolate, extrapolate):
    """Channel `channel` of a table of `entries` entries of `stride` words from word `table`, at f in [0, 1]
    (linear between entries when interpolate; beyond [0, 1] along the end entries' slope when
    extrapolate, else the end entry), as Cycles looks its ramp tables up."""
    last = entries - 1
    if extrapolate and (f < 0.0 or f > 1.0):
        if f < 0.0:
            t0 = word_float(code[table + channel])
            dy = t0 - word_float(code[table + stride + channel])
            f = -f
        else:
            t0 = word_float(code[table + last * stride + channel])
            dy = t0 - word_float(code[table + (last - 1) * stride + channel])
            f = f - 1.0
        return t0 + dy * f * last
    f = _saturate(f) * last if f == f else 0.0
    i = min(max(int(f), 0), last)
    t = f - i
    value = word_float(code[table + i * stride + channel])
    if interpolate and t > 0.0:
        value = (1.0 - t) * value + t * word_float(code[table + (i + 1) * stride + channel])
    return value


@compiled(inline="always")
def _relative(x, low, high):
    span = high - low
    if span != 0.0:
        return (x - low) / span
    return 0.0 if x == low else (math.inf if x > low else -math.inf)


@compiled()
def _tables(op, code, a, regs):
    fac = regs[code[a]]
    if op == OP_RAMP:
        entries, table = code[a + 4], a + 5
        interpolate = code[a + 3] != 0
        out, alpha = code[a + 1], code[a + 2]
        for c in range(3):
            regs[out + c] = table_lookup(code, table, 4, c, entries, fac, interpolate, False)
        regs[alpha] = table_lookup(code, table, 4, 3, entries, fac, interpolate, False)
        return
    at, out, extrapolate = code[a + 1], code[a + 2], code[a + 3] != 0
    low, high, entries, table = regs[code[a + 4]], regs[code[a + 5]], code[a + 6], a + 7
    channels = 3 if op == OP_CURVES else 1
    for c in range(channels):
        x = regs[at + c]
        y = table_lookup(code, table, channels, c, entries, _relative(x, low, high), True, extrapolate)
        regs[out + c] = (1.0 - fac) * x + fac * y


@compiled()
def run(op, code, a, regs):
    if op == OP_RGB_TO_BW:
        _adjust(op, code, a, regs)
    elif op <= OP_MIX_VECTOR:
        _mix(op, code, a, regs)
    elif op <= OP_COMBINE_COLOR:
        _separate_combine(op, code, a, regs)
    elif op <= OP_GAMMA:
        _adjust(op, code, a, regs)
    elif op <= OP_WAVELENGTH:
        _spectral(op, code, a, regs)
    else:
        _tables(op, code, a, regs)
