"""The Noise and White Noise textures' instructions (core.surfaces.nodes_noise): the node's dimensions, type
and inputs read as Cycles reads them, an unlinked Vector as the Generated coordinates."""

from ...core.surfaces import nodes_noise as nn
from .compiler import FLOAT, RGBA, VECTOR, Unsupported, Value, emitter

_DIMENSIONS = {"1D": 1, "2D": 2, "3D": 3, "4D": 4}
_TYPES = {"FBM": nn.NOISE_FBM, "MULTIFRACTAL": nn.NOISE_MULTIFRACTAL,
          "HYBRID_MULTIFRACTAL": nn.NOISE_HYBRID_MULTIFRACTAL,
          "RIDGED_MULTIFRACTAL": nn.NOISE_RIDGED_MULTIFRACTAL, "HETERO_TERRAIN": nn.NOISE_HETERO_TERRAIN}
# Blender's Noise node's inputs after the Vector, with Cycles' defaults for a Blender without one
_NOISE_INPUTS = (("W", 0.0), ("Scale", 5.0), ("Detail", 2.0), ("Roughness", 0.5), ("Lacunarity", 2.0),
                 ("Offset", 0.0), ("Gain", 1.0), ("Distortion", 0.0))


def _dimensions(node):
    name = getattr(node, "noise_dimensions", "3D")
    if name not in _DIMENSIONS:
        raise Unsupported(f"the {node.bl_label} node ('{node.name}') in {name} dimensions")
    return _DIMENSIONS[name]


def _float_input(c, node, name, default):
    """An input's Value, or a constant where the node leaves it out (a socket its dimensions or type do not
    read, unavailable and not found by name; or one this Blender's node lacks)."""
    if node.inputs.get(name) is None:
        return Value(c.constant(default), FLOAT)
    return c.input(node, name, FLOAT)


def _outputs(c, node, names):
    """Registers for the outputs among `names` (value, colour) the program needs: (value register or -1,
    colour or -1, the Values by identifier)."""
    value_name, color_name = names
    values, value_out, color_out = {}, -1, -1
    for socket in node.outputs:
        if socket.identifier == value_name and c.needed(socket):
            value_out = c.temp(1)
            values[socket.identifier] = Value(value_out, FLOAT)
        elif socket.identifier == color_name and c.needed(socket):
            color_out = c.temp(3)
            values[socket.identifier] = Value(color_out, RGBA)
    return value_out, color_out, values


@emitter("ShaderNodeTexNoise")
def noise_texture(c, node):
    dims = _dimensions(node)
    kind = getattr(node, "noise_type", "FBM")
    if kind not in _TYPES:
        raise Unsupported(f"the {node.bl_label} node ('{node.name}') of type {kind}")
    vector = c.texture_vector(node)
    inputs = [_float_input(c, node, name, default).register for name, default in _NOISE_INPUTS]
    fac, color, values = _outputs(c, node, ("Fac", "Color"))
    if fac == -1 and color == -1:
        return values
    normalize = 1 if getattr(node, "normalize", True) else 0
    c.emit(nn.OP_NOISE, dims, _TYPES[kind], normalize, vector.register, *inputs, fac, color)
    return values


@emitter("ShaderNodeTexWhiteNoise")
def white_noise_texture(c, node):
    dims = _dimensions(node)
    # Cycles' White Noise has no default coordinates: an unlinked Vector is the socket's own value
    vector = (c.input(node, "Vector", VECTOR) if node.inputs.get("Vector") is not None
              else Value(c.constant(0.0, 0.0, 0.0), VECTOR))
    w = _float_input(c, node, "W", 0.0)
    value, color, values = _outputs(c, node, ("Value", "Color"))
    if value != -1 or color != -1:
        c.emit(nn.OP_WHITE_NOISE, dims, vector.register, w.register, value, color)
    return values
