"""The pattern textures' instructions (core.surfaces.nodes_patterns): Checker, Gradient, Wave, Magic, Brick,
Gabor."""

from ...core.surfaces import nodes_patterns as pt
from .compiler import FLOAT, RGBA, VECTOR, Unsupported, Value, emitter

def _colour_and_fac(node, out):
    """The outputs of a texture whose instruction writes a colour at `out` and its factor after it."""
    return {node.outputs["Color"].identifier: Value(out, RGBA),
            node.outputs["Fac"].identifier: Value(out.at(3), FLOAT)}


def _floats(c, node, *names):
    return [c.input(node, name, FLOAT).register for name in names]


def _colours(c, node, *names):
    return [c.input(node, name, RGBA).register for name in names]


@emitter("ShaderNodeTexChecker")
def checker(c, node):
    vector = c.texture_vector(node).register
    colour1, colour2 = _colours(c, node, "Color1", "Color2")
    (scale,) = _floats(c, node, "Scale")
    out = c.temp(4)
    c.emit(pt.OP_CHECKER, vector, colour1, colour2, scale, out)
    return _colour_and_fac(node, out)


@emitter("ShaderNodeTexGradient")
def gradient(c, node):
    if node.gradient_type not in pt.GRADIENT:
        raise Unsupported(f"the Gradient Texture node ('{node.name}') of type {node.gradient_type}")
    vector, out = c.texture_vector(node).register, c.temp(4)
    c.emit(pt.OP_GRADIENT, pt.GRADIENT.index(node.gradient_type), vector, out)
    return _colour_and_fac(node, out)


@emitter("ShaderNodeTexMagic")
def magic(c, node):
    vector = c.texture_vector(node).register
    scale, distortion = _floats(c, node, "Scale", "Distortion")
    out = c.temp(4)
    c.emit(pt.OP_MAGIC, int(node.turbulence_depth), vector, scale, distortion, out)
    return _colour_and_fac(node, out)


@emitter("ShaderNodeTexBrick")
def brick(c, node):
    vector = c.texture_vector(node).register
    colours = _colours(c, node, "Color1", "Color2", "Mortar")
    numbers = _floats(c, node, "Scale", "Mortar Size", "Mortar Smooth", "Bias", "Brick Width", "Row Height")
    offset, squash = c.constant(node.offset), c.constant(node.squash)
    out = c.temp(4)
    c.emit(pt.OP_BRICK, int(node.offset_frequency), int(node.squash_frequency), vector, *colours, *numbers,
           offset, squash, out)
    return _colour_and_fac(node, out)


_WAVE_DIRECTIONS = {"BANDS": ("X", "Y", "Z", "DIAGONAL"), "RINGS": ("X", "Y", "Z", "SPHERICAL")}
_WAVE_PROFILES = ("SIN", "SAW", "TRI")


@emitter("ShaderNodeTexWave")
def wave(c, node):
    kind = node.wave_type
    direction = node.bands_direction if kind == "BANDS" else node.rings_direction
    known = kind in _WAVE_DIRECTIONS and direction in _WAVE_DIRECTIONS[kind]
    if not known or node.wave_profile not in _WAVE_PROFILES:
        raise Unsupported(f"the Wave Texture node ('{node.name}') of type {kind}, direction {direction}, profile "
                          f"{node.wave_profile}")
    vector = c.texture_vector(node).register
    numbers = _floats(c, node, "Scale", "Distortion", "Detail", "Detail Scale", "Detail Roughness", "Phase Offset")
    out = c.temp(4)
    c.emit(pt.OP_WAVE, 0 if kind == "BANDS" else 1, _WAVE_DIRECTIONS[kind].index(direction),
           _WAVE_PROFILES.index(node.wave_profile), vector, *numbers, out)
    return _colour_and_fac(node, out)


def _input_by_identifier(c, node, identifier, kind):
    """An input found by its identifier (the Gabor node's two inputs are both named Orientation)."""
    socket = next((s for s in node.inputs if s.identifier == identifier), None)
    if socket is None:
        raise Unsupported(f"the {node.bl_label} node ('{node.name}') has no input '{identifier}' in this Blender")
    return c.socket(socket, kind).register


@emitter("ShaderNodeTexGabor")
def gabor(c, node):
    if node.gabor_type not in ("2D", "3D"):
        raise Unsupported(f"the Gabor Texture node ('{node.name}') of type {node.gabor_type}")
    vector = c.texture_vector(node).register
    scale, frequency, anisotropy = _floats(c, node, "Scale", "Frequency", "Anisotropy")
    orientation_2d = _input_by_identifier(c, node, "Orientation 2D", FLOAT)
    orientation_3d = _input_by_identifier(c, node, "Orientation 3D", VECTOR)
    out = c.temp(3)
    c.emit(pt.OP_GABOR, 0 if node.gabor_type == "2D" else 1, vector, scale, frequency, anisotropy, orientation_2d,
           orientation_3d, out)
    return {node.outputs[name].identifier: Value(out.at(i), FLOAT)
            for i, name in enumerate(("Value", "Phase", "Intensity"))}
