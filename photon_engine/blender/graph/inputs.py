"""The input nodes of shader programs: Texture Coordinate, Geometry, Object Info, Attribute, Color
Attribute, UV Map, Value, RGB, Fresnel, Layer Weight, Light Path and Image Texture."""

from ...core.surfaces import programs as pg
from .compiler import FLOAT, RGBA, VECTOR, Unsupported, Value, emitter

_COORDINATES = {"Generated": pg.COORD_GENERATED, "Normal": pg.COORD_NORMAL, "UV": pg.COORD_UV,
                "Object": pg.COORD_OBJECT, "Camera": pg.COORD_CAMERA, "Window": pg.COORD_WINDOW,
                "Reflection": pg.COORD_REFLECTION}


def _outputs(c, node, table, op, kinds):
    """Every linked output of an input node whose outputs are (op, kind) readings."""
    values = {}
    for socket in node.outputs:
        if not socket.is_linked or socket.name not in table:
            continue
        kind = kinds.get(socket.name, VECTOR)
        out = c.temp(3 if kind != FLOAT else 1)
        c.emit(op, table[socket.name], out)
        values[socket.identifier] = Value(out, kind)
    return values


def uv_attribute(name):
    """The attribute name under which a mesh's UV map `name` ("" the active render one) is read."""
    return f"uv:{name}"


@emitter("ShaderNodeTexCoord")
def texture_coordinate(c, node):
    if getattr(node, "object", None) is not None:
        c.warn(f"the Texture Coordinate node ('{node.name}') reads Object coordinates of another object "
               f"('{node.object.name}'); Photon Map gives the surface's own object's")
    if any(s.is_linked for s in node.outputs if s.name == "Window"):
        c.warn(f"the Texture Coordinate node's Window output ('{node.name}') is read as its Camera output")
    values = {}
    for socket in node.outputs:
        if not socket.is_linked:
            continue
        out = c.temp(3)
        if socket.name == "UV":
            c.emit(pg.OP_ATTRIBUTE, c.attribute(uv_attribute("")), out)
            c.temp(1)                               # the attribute's fourth number
        else:
            c.emit(pg.OP_COORDINATES, _COORDINATES[socket.name], out)
        values[socket.identifier] = Value(out, VECTOR)
    return values


_GEOMETRY = {"Position": pg.GEOMETRY_POSITION, "Normal": pg.GEOMETRY_NORMAL,
             "True Normal": pg.GEOMETRY_TRUE_NORMAL, "Incoming": pg.GEOMETRY_INCOMING,
             "Parametric": pg.GEOMETRY_PARAMETRIC, "Backfacing": pg.GEOMETRY_BACKFACING}
# Geometry outputs that the exporter computes from the mesh, as Cycles does when it syncs one: read as the
# mesh's attributes of these names (meshes.corner_attribute)
_MEASURED = {"Pointiness": "geometry:pointiness", "Random Per Island": "geometry:island"}


@emitter("ShaderNodeNewGeometry")
def geometry(c, node):
    values = _outputs(c, node, _GEOMETRY, pg.OP_GEOMETRY, {"Backfacing": FLOAT})
    tangent = node.outputs["Tangent"]
    if c.needed(tangent):       # Cycles' default tangent: around the object's Z axis
        out = c.temp(4)
        c.emit(pg.OP_TANGENT, pg.TANGENT_RADIAL_Z, out)
        values[tangent.identifier] = Value(out, VECTOR)
    for name, attribute in _MEASURED.items():
        socket = node.outputs[name]
        if c.needed(socket):
            out = c.temp(4)
            c.emit(pg.OP_ATTRIBUTE, c.attribute(attribute), out)
            values[socket.identifier] = Value(out, FLOAT)
    return values


_INFO = {"Location": pg.INFO_LOCATION, "Color": pg.INFO_COLOR, "Alpha": pg.INFO_ALPHA,
         "Object Index": pg.INFO_OBJECT_INDEX, "Material Index": pg.INFO_MATERIAL_INDEX, "Random": pg.INFO_RANDOM}


@emitter("ShaderNodeTangent")
def tangent(c, node):
    if node.direction_type == "UV_MAP":
        # (Blender's MikkTSpace tangents differ from those Cycles computes by a percent or two)
        raise Unsupported(f"the Tangent node ('{node.name}') along a UV map")
    out = c.temp(4)
    axis = {"X": pg.TANGENT_RADIAL_X, "Y": pg.TANGENT_RADIAL_Y, "Z": pg.TANGENT_RADIAL_Z}[node.axis]
    c.emit(pg.OP_TANGENT, axis, out)
    return {node.outputs[0].identifier: Value(out, VECTOR)}


@emitter("ShaderNodeObjectInfo")
def object_info(c, node):
    kinds = {"Location": VECTOR, "Color": RGBA}
    return _outputs(c, node, _INFO, pg.OP_OBJECT_INFO, {k: kinds.get(k, FLOAT) for k in _INFO})


def _attribute_outputs(c, node, name):
    out = c.temp(4)
    c.emit(pg.OP_ATTRIBUTE, c.attribute(name), out)
    values = {}
    for socket in node.outputs:
        if socket.name == "Color":
            values[socket.identifier] = Value(out, RGBA)
        elif socket.name == "Vector":
            values[socket.identifier] = Value(out, VECTOR)
        elif socket.name == "Alpha":
            values[socket.identifier] = Value(out.at(3), FLOAT)
        elif socket.name == "Fac":
            # (Cycles' Fac of a colour or vector attribute is its components' mean, not a luminance)
            values[socket.identifier] = c.convert(Value(out, VECTOR), FLOAT) if socket.is_linked else Value(out, FLOAT)
    return values


@emitter("ShaderNodeAttribute")
def attribute(c, node):
    kind = getattr(node, "attribute_type", "GEOMETRY")
    if kind in ("OBJECT", "INSTANCER"):
        return _attribute_outputs(c, node, f"{kind.lower()}:{node.attribute_name}")
    if kind != "GEOMETRY":
        c.warn(f"the Attribute node ('{node.name}') reads a {kind.replace('_', ' ').title()} attribute "
               f"('{node.attribute_name}'), which Photon Map does not read; it gives 0")
        return _attribute_outputs(c, node, "none:")
    return _attribute_outputs(c, node, f"attr:{node.attribute_name}")


@emitter("ShaderNodeVertexColor")
def color_attribute(c, node):
    return _attribute_outputs(c, node, f"color:{node.layer_name}")


@emitter("ShaderNodeUVMap")
def uv_map(c, node):
    if getattr(node, "from_instancer", False):
        c.warn(f"the UV Map node ('{node.name}') reads the instancer's UV map, which Photon Map reads as the "
               "surface's own")
    out = c.temp(4)
    c.emit(pg.OP_ATTRIBUTE, c.attribute(uv_attribute(node.uv_map)), out)
    return {node.outputs[0].identifier: Value(out, VECTOR)}


@emitter("ShaderNodeValue")
def value(c, node):
    return {node.outputs[0].identifier: Value(c.constant(node.outputs[0].default_value), FLOAT)}


@emitter("ShaderNodeRGB")
def rgb(c, node):
    return {node.outputs[0].identifier: Value(c.constant(*node.outputs[0].default_value[:3]), RGBA)}


def _normal_input(c, node):
    socket = node.inputs.get("Normal")
    if socket is not None and socket.is_linked:
        return c.socket(socket, VECTOR).register
    out = c.temp(3)
    c.emit(pg.OP_GEOMETRY, pg.GEOMETRY_NORMAL, out)
    return out


@emitter("ShaderNodeFresnel")
def fresnel(c, node):
    ior, normal, out = c.input(node, "IOR", FLOAT).register, _normal_input(c, node), c.temp()
    c.emit(pg.OP_FRESNEL, ior, normal, out)
    return {node.outputs["Fac"].identifier: Value(out, FLOAT)}


@emitter("ShaderNodeLayerWeight")
def layer_weight(c, node):
    blend, normal, out = c.input(node, "Blend", FLOAT).register, _normal_input(c, node), c.temp(2)
    c.emit(pg.OP_LAYER_WEIGHT, blend, normal, out)
    return {node.outputs["Fresnel"].identifier: Value(out, FLOAT),
            node.outputs["Facing"].identifier: Value(out.at(1), FLOAT)}


_LIGHT_PATH = {"Is Camera Ray": pg.LIGHT_CAMERA, "Is Shadow Ray": pg.LIGHT_SHADOW,
               "Is Diffuse Ray": pg.LIGHT_DIFFUSE, "Is Glossy Ray": pg.LIGHT_GLOSSY,
               "Is Singular Ray": pg.LIGHT_SINGULAR, "Is Reflection Ray": pg.LIGHT_REFLECTION,
               "Is Transmission Ray": pg.LIGHT_TRANSMISSION, "Ray Length": pg.LIGHT_RAY_LENGTH,
               "Ray Depth": pg.LIGHT_RAY_DEPTH, "Diffuse Depth": pg.LIGHT_DIFFUSE_DEPTH,
               "Glossy Depth": pg.LIGHT_GLOSSY_DEPTH, "Transparent Depth": pg.LIGHT_TRANSPARENT_DEPTH,
               "Transmission Depth": pg.LIGHT_TRANSMISSION_DEPTH}


@emitter("ShaderNodeLightPath")
def light_path(c, node):
    honest = {"Is Camera Ray", "Is Shadow Ray", "Is Diffuse Ray", "Is Glossy Ray", "Is Transmission Ray",
              "Is Reflection Ray", "Ray Depth"}
    for socket in node.outputs:
        if socket.is_linked and socket.name not in honest:
            c.warn(f"the Light Path node's {socket.name} output ('{node.name}') is not tracked by Photon Map; it "
                   "reads 0")
    return _outputs(c, node, _LIGHT_PATH, pg.OP_LIGHT_PATH, {k: FLOAT for k in _LIGHT_PATH})


@emitter("ShaderNodeTexImage")
def image_texture(c, node):
    from ..nodes.textures import _image_texture
    if node.outputs["Alpha"].is_linked:
        c.warn(f"the Image Texture node's Alpha output ('{node.name}') is read as 1 inside a node graph")
    projection = getattr(node, "projection", "FLAT")
    if projection != "FLAT":
        raise Unsupported(f"the Image Texture node ('{node.name}') with {projection.title()} projection")
    vector = node.inputs["Vector"]
    if vector.is_linked:
        at = c.socket(vector, VECTOR).register
    else:
        at = c.temp(4)
        c.emit(pg.OP_ATTRIBUTE, c.attribute(uv_attribute("")), at)
    texture = _image_texture(node, c.material, c.warnings, c.reading, coordinates=False)
    out = c.temp(4)
    c.emit(pg.OP_IMAGE, c.image(texture), at, out)
    return {node.outputs["Color"].identifier: Value(out, RGBA), node.outputs["Alpha"].identifier: Value(out.at(3), FLOAT)}
