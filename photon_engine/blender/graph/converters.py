"""The number and vector nodes' instructions (core.surfaces.nodes_math): Math, Vector Math, Map Range,
Clamp, Mapping, Vector Rotate, Vector Transform, Separate and Combine XYZ."""

from ...core.surfaces import nodes_math as nm
from ...core.surfaces import programs as pg
from .compiler import FLOAT, VECTOR, Unsupported, Value, emitter


def _option(node, name, table, what):
    """The index in `table` of the node's option `name`, or Unsupported naming the node and the option."""
    value = getattr(node, name)
    if value not in table:
        raise Unsupported(f"the {node.bl_label} node ('{node.name}') with {what} {value}")
    return table.index(value)


def _by_identifier(c, node, identifier, kind):
    """An input found by its identifier (nodes whose inputs share names, such as Map Range's). Inputs are
    read by index or identifier throughout: Blender finds no socket the node's options hide by its name."""
    socket = next((s for s in node.inputs if s.identifier == identifier), None)
    if socket is None:
        raise Unsupported(f"the {node.bl_label} node ('{node.name}') has no input '{identifier}' in this Blender")
    return c.socket(socket, kind).register


@emitter("ShaderNodeMath")
def math_node(c, node):
    operation = _option(node, "operation", nm.MATH, "operation")
    a, b, k = (c.input(node, i, FLOAT).register for i in range(3))
    out = c.temp()
    c.emit(nm.OP_MATH, operation, int(bool(node.use_clamp)), a, b, k, out)
    return {node.outputs[0].identifier: Value(out, FLOAT)}


@emitter("ShaderNodeVectorMath")
def vector_math(c, node):
    operation = _option(node, "operation", nm.VECTOR_MATH, "operation")
    a, b, k = (c.input(node, i, VECTOR).register for i in range(3))
    scale = c.input(node, 3, FLOAT).register                # Scale (Refract's IOR)
    out = c.temp(4)
    c.emit(nm.OP_VECTOR_MATH, operation, a, b, k, scale, out)
    return {node.outputs[0].identifier: Value(out, VECTOR), node.outputs[1].identifier: Value(out.at(3), FLOAT)}


_MAP_RANGE_FLOAT = ("Value", "From Min", "From Max", "To Min", "To Max", "Steps")
_MAP_RANGE_VECTOR = ("Vector", "From_Min_FLOAT3", "From_Max_FLOAT3", "To_Min_FLOAT3", "To_Max_FLOAT3",
                     "Steps_FLOAT3")


@emitter("ShaderNodeMapRange")
def map_range(c, node):
    kind = _option(node, "interpolation_type", nm.MAP_RANGE, "interpolation")
    clamp = int(bool(node.clamp))
    if node.data_type == "FLOAT":
        operands = [_by_identifier(c, node, i, FLOAT) for i in _MAP_RANGE_FLOAT]
        out = c.temp()
        c.emit(nm.OP_MAP_RANGE, kind, clamp, *operands, out)
        return {node.outputs[0].identifier: Value(out, FLOAT),          # the hidden Vector output: 0
                node.outputs[1].identifier: Value(c.constant(0.0, 0.0, 0.0), VECTOR)}
    if node.data_type != "FLOAT_VECTOR":
        raise Unsupported(f"the Map Range node ('{node.name}') of data type {node.data_type}")
    operands = [_by_identifier(c, node, i, VECTOR) for i in _MAP_RANGE_VECTOR]
    out = c.temp(3)
    c.emit(nm.OP_MAP_RANGE3, kind, clamp, *operands, out)
    return {node.outputs[0].identifier: Value(c.constant(0.0), FLOAT), node.outputs[1].identifier: Value(out, VECTOR)}


@emitter("ShaderNodeClamp")
def clamp(c, node):
    kind = _option(node, "clamp_type", ("MINMAX", "RANGE"), "type")
    value, low, high = (c.input(node, i, FLOAT).register for i in range(3))
    out = c.temp()
    c.emit(nm.OP_CLAMP, kind, value, low, high, out)
    return {node.outputs[0].identifier: Value(out, FLOAT)}


@emitter("ShaderNodeMapping")
def mapping(c, node):
    kind = _option(node, "vector_type", nm.MAPPING, "type")
    vector, location, rotation, scale = (c.input(node, i, VECTOR).register for i in range(4))
    out = c.temp(3)
    c.emit(nm.OP_MAPPING, kind, vector, location, rotation, scale, out)
    return {node.outputs[0].identifier: Value(out, VECTOR)}


@emitter("ShaderNodeVectorRotate")
def vector_rotate(c, node):
    kind = _option(node, "rotation_type", nm.ROTATE, "type")
    vector, centre, axis = (c.input(node, i, VECTOR).register for i in range(3))
    angle, rotation = c.input(node, 3, FLOAT).register, c.input(node, 4, VECTOR).register
    out = c.temp(3)
    c.emit(nm.OP_VECTOR_ROTATE, kind, int(bool(node.invert)), vector, centre, axis, angle, rotation, out)
    return {node.outputs[0].identifier: Value(out, VECTOR)}


# Each step of Vector Transform: the matrix a point or direction goes by, and the one whose transpose a
# normal goes by (the inverse of the first), as Cycles composes them (camera <-> object through the world)
_STEP = {("WORLD", "OBJECT"): (pg.MATRIX_WORLD_TO_OBJECT, pg.MATRIX_OBJECT_TO_WORLD),
         ("OBJECT", "WORLD"): (pg.MATRIX_OBJECT_TO_WORLD, pg.MATRIX_WORLD_TO_OBJECT),
         ("WORLD", "CAMERA"): (pg.MATRIX_WORLD_TO_CAMERA, pg.MATRIX_CAMERA_TO_WORLD),
         ("CAMERA", "WORLD"): (pg.MATRIX_CAMERA_TO_WORLD, pg.MATRIX_WORLD_TO_CAMERA)}
_TRANSFORM_KIND = {"POINT": nm.TRANSFORM_POINT, "VECTOR": nm.TRANSFORM_VECTOR, "NORMAL": nm.TRANSFORM_NORMAL}


@emitter("ShaderNodeVectorTransform")
def vector_transform(c, node):
    kind = _TRANSFORM_KIND.get(node.vector_type)
    if kind is None:
        raise Unsupported(f"the Vector Transform node ('{node.name}') of type {node.vector_type}")
    start, end = node.convert_from, node.convert_to
    spaces = [start] if start == end else ([start, "WORLD", end] if "WORLD" not in (start, end) else [start, end])
    value = c.input(node, 0, VECTOR).register
    for here, there in zip(spaces, spaces[1:]):
        step = _STEP.get((here, there))
        if step is None:
            raise Unsupported(f"the Vector Transform node ('{node.name}') from {start} to {end}")
        matrix, out = c.temp(12), c.temp(3)
        c.emit(pg.OP_MATRIX, step[1] if kind == nm.TRANSFORM_NORMAL else step[0], matrix)
        c.emit(nm.OP_TRANSFORM, kind, matrix, value, out)
        value = out
    return {node.outputs[0].identifier: Value(value, VECTOR)}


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
