"""The number and vector nodes' instructions (core.surfaces.nodes_math): Math, Vector Math, Map Range,
Clamp, Mapping, Vector Rotate, Vector Transform, Separate and Combine XYZ."""

from ...core.surfaces import nodes_math as nm
from .compiler import FLOAT, VECTOR, Unsupported, Value, emitter


# the operations nodes_math.math_operation computes so far
_DONE = {"ADD", "SUBTRACT", "MULTIPLY", "DIVIDE", "MINIMUM", "MAXIMUM", "SNAP", "MULTIPLY_ADD"}


@emitter("ShaderNodeMath")
def math_node(c, node):
    if node.operation not in nm.MATH or node.operation not in _DONE:
        raise Unsupported(f"the Math node ('{node.name}') with operation {node.operation}")
    a, b, k = (c.input(node, i, FLOAT).register for i in range(3))
    out = c.temp()
    c.emit(nm.OP_MATH, nm.MATH.index(node.operation), int(bool(node.use_clamp)), a, b, k, out)
    return {node.outputs[0].identifier: Value(out, FLOAT)}


@emitter("ShaderNodeSeparateXYZ")
def separate_xyz(c, node):
    vector = c.input(node, "Vector", VECTOR).register
    return {s.identifier: Value(vector.at(i), FLOAT) for i, s in enumerate(node.outputs)}


@emitter("ShaderNodeCombineXYZ")
def combine_xyz(c, node):
    x, y, z = (c.input(node, name, FLOAT).register for name in ("X", "Y", "Z"))
    out = c.temp(3)
    c.emit(nm.OP_COMBINE3, x, y, z, out)
    return {node.outputs[0].identifier: Value(out, VECTOR)}
