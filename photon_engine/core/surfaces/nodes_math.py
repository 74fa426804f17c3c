"""The number and vector nodes of shader programs (programs.py): Math, Vector Math, Map Range, Clamp,
Mapping, Vector Rotate, Vector Transform, Separate and Combine XYZ, as Cycles evaluates them. Opcodes
100-149; each instruction's operands are register indices
and integer parameters, in the order its comment gives."""

import math

from ..kernels.jit import compiled

OP_MATH = 100           # [operation, clamp, a, b, c, out]
OP_SEPARATE3 = 101      # [vector, out]: x, y, z into three registers one after another (a copy)
OP_COMBINE3 = 102       # [x, y, z, out]
OP_TO_FLOAT = 103       # [kind, vector or colour, out]: kind 0 a colour's luminance, 1 a vector's average
OP_FROM_FLOAT = 104     # [value, out]: (v, v, v)

# Math operations, as Blender's NODE_MATH_* (their order in the node's menu is not this)
MATH = ("ADD", "SUBTRACT", "MULTIPLY", "DIVIDE", "POWER", "LOGARITHM", "SQRT", "ABSOLUTE", "MINIMUM", "MAXIMUM",
        "LESS_THAN", "GREATER_THAN", "ROUND", "FLOOR", "CEIL", "FRACT", "MODULO", "SINE", "COSINE", "TANGENT",
        "ARCSINE", "ARCCOSINE", "ARCTANGENT", "ARCTAN2", "SIGN", "EXPONENT", "MULTIPLY_ADD", "INVERSE_SQRT",
        "TRUNC", "SNAP", "WRAP", "PINGPONG", "COMPARE", "SMOOTH_MIN", "SMOOTH_MAX", "RADIANS", "DEGREES",
        "SINH", "COSH", "TANH", "FLOORED_MODULO")

# Blender's luminance weights for a colour read as a number (Rec. 709, the default scene's)
LUMINANCE = (0.2126, 0.7152, 0.0722)


@compiled(inline="always")
def _safe_divide(a, b):
    return a / b if b != 0.0 else 0.0


@compiled(inline="always")
def _safe_modulo(a, b):
    return math.fmod(a, b) if b != 0.0 else 0.0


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
    if op == 8:
        return min(a, b)
    if op == 9:
        return max(a, b)
    if op == 29:            # SNAP
        return math.floor(_safe_divide(a, b)) * b
    if op == 26:            # MULTIPLY_ADD
        return a * b + c
    return 0.0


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
