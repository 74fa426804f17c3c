"""The number and vector nodes of shader programs (programs.py): Math, Vector Math, Map Range, Clamp,
Mapping, Vector Rotate, Vector Transform, Separate and Combine XYZ, as Cycles evaluates them. Opcodes
100-149; each instruction's operands are register indices and integer parameters, in the order its comment
gives. Where a value cannot be computed (a division by zero, the root of a negative number) the result is
what Cycles' safe_* rules give, never a NaN of the machine's own making."""

import math

import numpy as np

from ..kernels.jit import compiled
from ..kernels.vectors import dot as _dot

OP_MATH = 100           # [operation, clamp, a, b, c, out]
OP_SEPARATE3 = 101      # [vector, out]: x, y, z into three registers one after another (a copy)
OP_COMBINE3 = 102       # [x, y, z, out]
OP_TO_FLOAT = 103       # [kind, vector or colour, out]: kind 0 a colour's luminance, 1 a vector's average
OP_FROM_FLOAT = 104     # [value, out]: (v, v, v)
OP_VECTOR_MATH = 105    # [operation, a, b, c, scale, out]: the vector (3) at out, the value at out + 3
OP_MAP_RANGE = 106      # [interpolation, clamp, value, from min, from max, to min, to max, steps, out]
OP_MAP_RANGE3 = 107     # the same of vectors (every operand but the first two three registers)
OP_CLAMP = 108          # [type (CLAMP_*), value, min, max, out]
OP_MAPPING = 109        # [type (MAPPING_*), vector, location, rotation, scale, out]
OP_VECTOR_ROTATE = 110  # [type (ROTATE_*), invert, vector, center, axis, angle, rotation, out]
OP_TRANSFORM = 111      # [type (TRANSFORM_*), matrix (12 registers: 3 x 4 rows), vector, out]

# Math operations, as Blender's NODE_MATH_* (their order in the node's menu is not this)
MATH = ("ADD", "SUBTRACT", "MULTIPLY", "DIVIDE", "POWER", "LOGARITHM", "SQRT", "ABSOLUTE", "MINIMUM", "MAXIMUM",
        "LESS_THAN", "GREATER_THAN", "ROUND", "FLOOR", "CEIL", "FRACT", "MODULO", "SINE", "COSINE", "TANGENT",
        "ARCSINE", "ARCCOSINE", "ARCTANGENT", "ARCTAN2", "SIGN", "EXPONENT", "MULTIPLY_ADD", "INVERSE_SQRT",
        "TRUNC", "SNAP", "WRAP", "PINGPONG", "COMPARE", "SMOOTH_MIN", "SMOOTH_MAX", "RADIANS", "DEGREES",
        "SINH", "COSH", "TANH", "FLOORED_MODULO")
# Vector Math operations, in the order of the node's menu in Blender 5.2 (4.2 lacks POWER, SIGN and ROUND)
VECTOR_MATH = ("ADD", "SUBTRACT", "MULTIPLY", "DIVIDE", "MULTIPLY_ADD", "CROSS_PRODUCT", "PROJECT", "REFLECT",
               "REFRACT", "FACEFORWARD", "DOT_PRODUCT", "DISTANCE", "LENGTH", "SCALE", "NORMALIZE", "ABSOLUTE",
               "POWER", "SIGN", "MINIMUM", "MAXIMUM", "ROUND", "FLOOR", "CEIL", "FRACTION", "MODULO", "WRAP",
               "SNAP", "SINE", "COSINE", "TANGENT")
MAP_RANGE = ("LINEAR", "STEPPED", "SMOOTHSTEP", "SMOOTHERSTEP")
CLAMP_MINMAX, CLAMP_RANGE = 0, 1
MAPPING = ("POINT", "TEXTURE", "VECTOR", "NORMAL")
ROTATE = ("AXIS_ANGLE", "X_AXIS", "Y_AXIS", "Z_AXIS", "EULER_XYZ")
# How OP_TRANSFORM applies its matrix M: a point M p + t, a direction M v, a normal normalize(M^T n)
# (a normal goes by the inverse transpose: the compiler gives the matrix of the opposite way)
TRANSFORM_POINT, TRANSFORM_VECTOR, TRANSFORM_NORMAL = 0, 1, 2

# Blender's luminance weights for a colour read as a number (Rec. 709, the default scene's)
LUMINANCE = (0.2126390059, 0.7151686788, 0.0721923154)
# Compare's least tolerance: float32's machine epsilon, as Cycles has it
FLT_EPSILON = 1.1920928955078125e-07


@compiled(inline="always")
def _safe_divide(a, b):
    return a / b if b != 0.0 else 0.0


@compiled(inline="always")
def _safe_modulo(a, b):
    return np.fmod(a, b) if b != 0.0 else 0.0


@compiled(inline="always")
def _safe_power(a, b):
    """a^b; 0 where a is negative and b not a whole number (no real power), and 0 for a negative power of
    zero (Cycles gives no infinity there: its clamped power of zero is 0, not 1)."""
    if a < 0.0 and b != math.floor(b):
        return 0.0
    if a == 0.0 and b < 0.0:
        return 0.0
    return a ** b


@compiled(inline="always")
def _sign(a):
    if a == 0.0:
        return 0.0
    return -1.0 if a < 0.0 else 1.0


@compiled(inline="always")
def _wrap(value, high, low):
    span = high - low
    return value - span * math.floor((value - low) / span) if span != 0.0 else low


@compiled(inline="always")
def _smooth_min(a, b, k):
    if k != 0.0:
        h = max(k - abs(a - b), 0.0) / k
        return min(a, b) - h * h * h * k * (1.0 / 6.0)
    return min(a, b)


@compiled(inline="always")
def _clamp(x, low, high):
    return min(max(x, low), high)


@compiled(inline="always")
def _rounding(op, a, b, c):
    """Math's operations that round, wrap or compare (ROUND ... SMOOTH_MAX)."""
    if op == 12:            # ROUND
        return math.floor(a + 0.5)
    if op == 13:
        return math.floor(a)
    if op == 14:
        return math.ceil(a)
    if op == 15:            # FRACT
        return a - math.floor(a)
    if op == 16:            # MODULO: the remainder with a's sign (C's fmod)
        return _safe_modulo(a, b)
    if op == 40:            # FLOORED_MODULO: the remainder with b's sign
        return a - math.floor(a / b) * b if b != 0.0 else 0.0
    if op == 28:            # TRUNC
        return math.floor(a) if a >= 0.0 else math.ceil(a)
    if op == 29:            # SNAP
        return math.floor(_safe_divide(a, b)) * b
    if op == 30:            # WRAP a into [c, b)
        return _wrap(a, b, c)
    if op == 31:            # PINGPONG
        if b == 0.0:
            return 0.0
        x = (a - b) / (b * 2.0)
        return abs((x - math.floor(x)) * b * 2.0 - b)
    if op == 32:            # COMPARE
        return 1.0 if a == b or abs(a - b) <= max(c, FLT_EPSILON) else 0.0
    if op == 33:
        return _smooth_min(a, b, c)
    if op == 34:            # SMOOTH_MAX
        return -_smooth_min(-a, -b, c)
    return 0.0


@compiled(inline="always")
def _functions(op, a, b):
    """Math's functions of one or two numbers (POWER ... DEGREES but for the rounding ones)."""
    if op == 4:
        return _safe_power(a, b)
    if op == 5:             # LOGARITHM of a to base b
        if a <= 0.0 or b <= 0.0:
            return 0.0
        return _safe_divide(math.log(a), math.log(b))
    if op == 6:             # SQRT
        return math.sqrt(a) if a > 0.0 else 0.0
    if op == 27:            # INVERSE_SQRT
        return 1.0 / math.sqrt(a) if a > 0.0 else 0.0
    if op == 7:
        return abs(a)
    if op == 10:
        return 1.0 if a < b else 0.0
    if op == 11:
        return 1.0 if a > b else 0.0
    if op == 17:
        return math.sin(a)
    if op == 18:
        return math.cos(a)
    if op == 19:
        return math.tan(a)
    if op == 20:            # ARCSINE, ARCCOSINE of a clamped into [-1, 1]
        return math.asin(_clamp(a, -1.0, 1.0))
    if op == 21:
        return math.acos(_clamp(a, -1.0, 1.0))
    if op == 22:
        return math.atan(a)
    if op == 23:            # ARCTAN2 (a is y, b is x); 0 at the origin, whatever its zeros' signs
        return 0.0 if a == 0.0 and b == 0.0 else math.atan2(a, b)
    if op == 24:
        return _sign(a)
    if op == 25:
        return math.exp(a) if a < 709.0 else math.inf
    if op == 35:
        return a * (math.pi / 180.0)
    if op == 36:
        return a * (180.0 / math.pi)
    if op == 37:
        return math.sinh(a) if abs(a) < 709.0 else math.copysign(math.inf, a)
    if op == 38:
        return math.cosh(a) if abs(a) < 709.0 else math.inf
    if op == 39:
        return math.tanh(a)
    return 0.0


@compiled()
def math_operation(op, a, b, c):
    """Blender's Math node's `op` (an index into MATH) of a, b, c, as Cycles' svm_math computes it."""
    if op == 0:
        return a + b
    if op == 1:
        return a - b
    if op == 2:
        return a * b
    if op == 3:
        return _safe_divide(a, b)
    if op == 8:             # MINIMUM, MAXIMUM: of a NaN, the other (C's fminf / fmaxf)
        return b if a != a else (a if b != b else min(a, b))
    if op == 9:
        return b if a != a else (a if b != b else max(a, b))
    if op == 26:            # MULTIPLY_ADD
        return a * b + c
    if op == 12 or op == 13 or op == 14 or op == 15 or op == 16 or 28 <= op <= 34 or op == 40:
        return _rounding(op, a, b, c)
    return _functions(op, a, b)


@compiled(inline="always")
def _safe_normalize(x, y, z):
    """The unit vector along (x, y, z); the zero vector stays itself."""
    length = math.sqrt(x * x + y * y + z * z)
    if length != 0.0:
        s = 1.0 / length
        return x * s, y * s, z * s
    return x, y, z


@compiled(inline="always")
def _each(op, a, b, c):
    """Vector Math's operations that act on each component alone (ABSOLUTE ... TANGENT, DIVIDE)."""
    if op == 3:                     # DIVIDE
        return _safe_divide(a, b)
    if op == 15:
        return abs(a)
    if op == 16:
        return _safe_power(a, b)
    if op == 17:
        return _sign(a)
    if op == 18:
        return min(a, b)
    if op == 19:
        return max(a, b)
    if op == 20:                    # ROUND
        return math.floor(a + 0.5)
    if op == 21:
        return math.floor(a)
    if op == 22:
        return math.ceil(a)
    if op == 23:                    # FRACTION
        return a - math.floor(a)
    if op == 24:
        return _safe_modulo(a, b)
    if op == 25:
        return _wrap(a, b, c)
    if op == 26:                    # SNAP
        return math.floor(_safe_divide(a, b)) * b
    if op == 27:
        return math.sin(a)
    if op == 28:
        return math.cos(a)
    if op == 29:
        return math.tan(a)
    return 0.0


@compiled()
def vector_math(op, ax, ay, az, bx, by, bz, cx, cy, cz, scale):
    """Blender's Vector Math node's `op` (an index into VECTOR_MATH) of vectors a, b, c and Scale: its
    Vector (x, y, z) and Value outputs, as Cycles' svm_vector_math computes them (the output an operation
    does not make is 0)."""
    if op == 0:
        return ax + bx, ay + by, az + bz, 0.0
    if op == 1:
        return ax - bx, ay - by, az - bz, 0.0
    if op == 2:
        return ax * bx, ay * by, az * bz, 0.0
    if op == 4:                     # MULTIPLY_ADD
        return ax * bx + cx, ay * by + cy, az * bz + cz, 0.0
    if op == 5:                     # CROSS_PRODUCT
        return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx, 0.0
    if op == 6:                     # PROJECT a onto b
        square = _dot(bx, by, bz, bx, by, bz)
        s = _dot(ax, ay, az, bx, by, bz) / square if square != 0.0 else 0.0
        return s * bx, s * by, s * bz, 0.0
    if op == 7 or op == 8:          # REFLECT, REFRACT a at the plane of normal b
        nx, ny, nz = _safe_normalize(bx, by, bz)
        d = _dot(nx, ny, nz, ax, ay, az)
        if op == 7:
            return ax - 2.0 * nx * d, ay - 2.0 * ny * d, az - 2.0 * nz * d, 0.0
        k = 1.0 - scale * scale * (1.0 - d * d)
        if k < 0.0:
            return 0.0, 0.0, 0.0, 0.0
        t = scale * d + math.sqrt(k)
        return scale * ax - t * nx, scale * ay - t * ny, scale * az - t * nz, 0.0
    if op == 9:                     # FACEFORWARD: a, turned to face against incident b by reference c
        if _dot(cx, cy, cz, bx, by, bz) < 0.0:
            return ax, ay, az, 0.0
        return -ax, -ay, -az, 0.0
    if op == 10:
        return 0.0, 0.0, 0.0, _dot(ax, ay, az, bx, by, bz)
    if op == 11:                    # DISTANCE
        dx, dy, dz = ax - bx, ay - by, az - bz
        return 0.0, 0.0, 0.0, math.sqrt(dx * dx + dy * dy + dz * dz)
    if op == 12:
        return 0.0, 0.0, 0.0, math.sqrt(ax * ax + ay * ay + az * az)
    if op == 13:
        return ax * scale, ay * scale, az * scale, 0.0
    if op == 14:
        x, y, z = _safe_normalize(ax, ay, az)
        return x, y, z, 0.0
    return _each(op, ax, bx, cx), _each(op, ay, by, cy), _each(op, az, bz, cz), 0.0


@compiled(inline="always")
def _smoothstep(low, high, x):
    if x < low:
        return 0.0
    if x >= high:
        return 1.0
    t = (x - low) / (high - low)
    return (3.0 - 2.0 * t) * t * t


@compiled(inline="always")
def _smootherstep(low, high, x):
    t = _clamp(_safe_divide(x - low, high - low), 0.0, 1.0)
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


@compiled(inline="always")
def _range_clamp(x, low, high):
    """Clamp's Range: between low and high whichever is the larger."""
    return _clamp(x, high, low) if low > high else _clamp(x, low, high)


@compiled()
def map_range(kind, clamp, value, from_min, from_max, to_min, to_max, steps):
    """The float Map Range node (kind an index into MAP_RANGE): 0 where the from range is empty; Clamp
    holds the result within the to range, whichever way round (of every kind: an empty from range's 0 too)."""
    if from_max == from_min:
        result = 0.0
    else:
        if kind == 2 or kind == 3:
            if from_min > from_max:
                s = _smoothstep(from_max, from_min, value) if kind == 2 else _smootherstep(from_max, from_min, value)
                factor = 1.0 - s
            else:
                factor = _smoothstep(from_min, from_max, value) if kind == 2 else \
                    _smootherstep(from_min, from_max, value)
        else:
            factor = (value - from_min) / (from_max - from_min)
            if kind == 1:
                factor = math.floor(factor * (steps + 1.0)) / steps if steps > 0.0 else 0.0
        result = to_min + factor * (to_max - to_min)
    if clamp != 0:
        result = _range_clamp(result, to_min, to_max)
    return result


@compiled(inline="always")
def _map_range3(kind, clamp, value, from_min, from_max, to_min, to_max, steps):
    """One component of the vector Map Range, whose factor is a safe division (no empty-range case), and
    whose Clamp holds Linear and Stepped results alone."""
    factor = _safe_divide(value - from_min, from_max - from_min)
    if kind == 1:
        factor = math.floor(factor * (steps + 1.0)) / steps if steps > 0.0 else 0.0
    elif kind == 2:
        factor = _clamp(factor, 0.0, 1.0)
        factor = (3.0 - 2.0 * factor) * factor * factor
    elif kind == 3:
        factor = _clamp(factor, 0.0, 1.0)
        factor = factor * factor * factor * (factor * (factor * 6.0 - 15.0) + 10.0)
    result = to_min + factor * (to_max - to_min)
    if clamp != 0 and kind < 2:
        result = _range_clamp(result, to_min, to_max)
    return result


@compiled()
def _map_range_vector(code, a, regs):
    kind, clamp = code[a], code[a + 1]
    out = code[a + 8]
    for i in range(3):
        regs[out + i] = _map_range3(kind, clamp, regs[code[a + 2] + i], regs[code[a + 3] + i], regs[code[a + 4] + i],
                                    regs[code[a + 5] + i], regs[code[a + 6] + i], regs[code[a + 7] + i])


@compiled(inline="always")
def euler_xyz(rx, ry, rz):
    """Blender's XYZ Euler rotation (about X, then Y, then Z: Rz Ry Rx) as its 3 x 3 rows."""
    cx, sx = math.cos(rx), math.sin(rx)
    cy, sy = math.cos(ry), math.sin(ry)
    cz, sz = math.cos(rz), math.sin(rz)
    return ((cy * cz, sy * sx * cz - cx * sz, sy * cx * cz + sx * sz),
            (cy * sz, sy * sx * sz + cx * cz, sy * cx * sz - sx * cz),
            (-sy, cy * sx, cy * cx))


@compiled(inline="always")
def _rotate(m, x, y, z, transposed):
    if transposed:
        return (m[0][0] * x + m[1][0] * y + m[2][0] * z, m[0][1] * x + m[1][1] * y + m[2][1] * z,
                m[0][2] * x + m[1][2] * y + m[2][2] * z)
    return (m[0][0] * x + m[0][1] * y + m[0][2] * z, m[1][0] * x + m[1][1] * y + m[1][2] * z,
            m[2][0] * x + m[2][1] * y + m[2][2] * z)


@compiled()
def _mapping(code, a, regs):
    """The Mapping node: Point scales, rotates and moves; Texture undoes that; Vector scales and rotates;
    Normal divides by the scale, rotates and normalises (a division by a zero scale gives 0)."""
    kind, v, loc, rot, sc, out = code[a], code[a + 1], code[a + 2], code[a + 3], code[a + 4], code[a + 5]
    m = euler_xyz(regs[rot], regs[rot + 1], regs[rot + 2])
    x, y, z = regs[v], regs[v + 1], regs[v + 2]
    sx, sy, sz = regs[sc], regs[sc + 1], regs[sc + 2]
    if kind == 0 or kind == 2:
        x, y, z = _rotate(m, x * sx, y * sy, z * sz, False)
        if kind == 0:
            x, y, z = x + regs[loc], y + regs[loc + 1], z + regs[loc + 2]
    elif kind == 1:
        x, y, z = _rotate(m, x - regs[loc], y - regs[loc + 1], z - regs[loc + 2], True)
        x, y, z = _safe_divide(x, sx), _safe_divide(y, sy), _safe_divide(z, sz)
    else:
        x, y, z = _rotate(m, _safe_divide(x, sx), _safe_divide(y, sy), _safe_divide(z, sz), False)
        x, y, z = _safe_normalize(x, y, z)
    regs[out], regs[out + 1], regs[out + 2] = x, y, z


@compiled()
def _vector_rotate(code, a, regs):
    """The Vector Rotate node: about Center, by an angle about an axis (right-handed) or by an XYZ Euler;
    Invert rotates the other way. An axis of no length leaves the vector as it is."""
    kind, invert = code[a], code[a + 1]
    v, centre, ax, out = code[a + 2], code[a + 3], code[a + 4], code[a + 7]
    px, py, pz = regs[v] - regs[centre], regs[v + 1] - regs[centre + 1], regs[v + 2] - regs[centre + 2]
    if kind == 4:
        r = code[a + 6]
        x, y, z = _rotate(euler_xyz(regs[r], regs[r + 1], regs[r + 2]), px, py, pz, invert != 0)
    else:
        kx, ky, kz = (1.0 if kind == 1 else 0.0), (1.0 if kind == 2 else 0.0), (1.0 if kind == 3 else 0.0)
        if kind == 0:
            kx, ky, kz = regs[ax], regs[ax + 1], regs[ax + 2]
        length = math.sqrt(kx * kx + ky * ky + kz * kz)
        if length == 0.0:
            regs[out], regs[out + 1], regs[out + 2] = regs[v], regs[v + 1], regs[v + 2]
            return
        kx, ky, kz = kx / length, ky / length, kz / length
        angle = -regs[code[a + 5]] if invert != 0 else regs[code[a + 5]]
        c, s = math.cos(angle), math.sin(angle)
        d = (kx * px + ky * py + kz * pz) * (1.0 - c)
        # Rodrigues: p cos + (k x p) sin + k (k . p)(1 - cos)
        x = px * c + (ky * pz - kz * py) * s + kx * d
        y = py * c + (kz * px - kx * pz) * s + ky * d
        z = pz * c + (kx * py - ky * px) * s + kz * d
    regs[out], regs[out + 1], regs[out + 2] = x + regs[centre], y + regs[centre + 1], z + regs[centre + 2]


@compiled()
def _transform(code, a, regs):
    """A vector through a 3 x 4 matrix in registers (rows), as a point, a direction or a normal."""
    kind, m, v, out = code[a], code[a + 1], code[a + 2], code[a + 3]
    x, y, z = regs[v], regs[v + 1], regs[v + 2]
    if kind == TRANSFORM_NORMAL:
        x, y, z = _safe_normalize(regs[m] * x + regs[m + 4] * y + regs[m + 8] * z,
                                  regs[m + 1] * x + regs[m + 5] * y + regs[m + 9] * z,
                                  regs[m + 2] * x + regs[m + 6] * y + regs[m + 10] * z)
    else:
        w = 1.0 if kind == TRANSFORM_POINT else 0.0
        x, y, z = (regs[m] * x + regs[m + 1] * y + regs[m + 2] * z + w * regs[m + 3],
                   regs[m + 4] * x + regs[m + 5] * y + regs[m + 6] * z + w * regs[m + 7],
                   regs[m + 8] * x + regs[m + 9] * y + regs[m + 10] * z + w * regs[m + 11])
    regs[out], regs[out + 1], regs[out + 2] = x, y, z


@compiled()
def _vector_math_op(code, a, regs):
    va, vb, vc = code[a + 1], code[a + 2], code[a + 3]
    out = code[a + 5]
    x, y, z, value = vector_math(code[a], regs[va], regs[va + 1], regs[va + 2], regs[vb], regs[vb + 1],
                                 regs[vb + 2], regs[vc], regs[vc + 1], regs[vc + 2], regs[code[a + 4]])
    regs[out], regs[out + 1], regs[out + 2], regs[out + 3] = x, y, z, value


@compiled()
def run(op, code, a, regs):
    if op == OP_MATH:
        value = math_operation(code[a], regs[code[a + 2]], regs[code[a + 3]], regs[code[a + 4]])
        if code[a + 1] != 0:
            value = min(max(value, 0.0), 1.0)
        regs[code[a + 5]] = value
    elif op == OP_SEPARATE3:
        src, out = code[a], code[a + 1]
        for i in range(3):
            regs[out + i] = regs[src + i]
    elif op == OP_COMBINE3:
        out = code[a + 3]
        regs[out], regs[out + 1], regs[out + 2] = regs[code[a]], regs[code[a + 1]], regs[code[a + 2]]
    elif op == OP_TO_FLOAT:
        src, out = code[a + 1], code[a + 2]
        if code[a] == 0:
            regs[out] = LUMINANCE[0] * regs[src] + LUMINANCE[1] * regs[src + 1] + LUMINANCE[2] * regs[src + 2]
        else:
            regs[out] = (regs[src] + regs[src + 1] + regs[src + 2]) * (1.0 / 3.0)
    elif op == OP_FROM_FLOAT:
        value, out = regs[code[a]], code[a + 1]
        regs[out] = regs[out + 1] = regs[out + 2] = value
    elif op == OP_VECTOR_MATH:
        _vector_math_op(code, a, regs)
    elif op == OP_MAP_RANGE:
        regs[code[a + 8]] = map_range(code[a], code[a + 1], regs[code[a + 2]], regs[code[a + 3]], regs[code[a + 4]],
                                      regs[code[a + 5]], regs[code[a + 6]], regs[code[a + 7]])
    elif op == OP_MAP_RANGE3:
        _map_range_vector(code, a, regs)
    elif op == OP_CLAMP:
        value, low, high = regs[code[a + 1]], regs[code[a + 2]], regs[code[a + 3]]
        regs[code[a + 4]] = _range_clamp(value, low, high) if code[a] == CLAMP_RANGE else _clamp(value, low, high)
    elif op == OP_MAPPING:
        _mapping(code, a, regs)
    elif op == OP_VECTOR_ROTATE:
        _vector_rotate(code, a, regs)
    elif op == OP_TRANSFORM:
        _transform(code, a, regs)
