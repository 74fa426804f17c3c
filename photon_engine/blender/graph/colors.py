"""The colour nodes' instructions (core.surfaces.nodes_color): Mix, Color Ramp, curves, Separate and
Combine Color, Hue/Saturation/Value, Invert, Bright/Contrast, Gamma, RGB to BW, Blackbody, Wavelength.

Color Ramp and the curves become tables as Cycles makes them: Blender evaluates the ramp (ColorRamp.evaluate)
or each curve (CurveMapping.evaluate) at TABLE_SIZE + 1 evenly spaced points, over [0, 1] for a ramp and
over the curves' own x range (their first to their last point) for curves; the kernel interpolates, and
extrapolates curves along the end slopes where the mapping's Extend is Extrapolated. The old MixRGB's Alpha
option is ignored, as Cycles ignores it (sockets carry no alpha).
"""

import numpy as np

from ...core.surfaces import nodes_color as nc
from .compiler import FLOAT, RGBA, VECTOR, Unsupported, Value, emitter

# XYZ (D65) to Linear Rec.709 as Blender's OpenColorIO configuration defines its working space, and as
# Cycles takes it from there (through ACES2065-1); and the Rec.709 matrix Cycles' Blackbody fit is relative
# to (its built-in XYZ to Rec.709): the fit's colour is taken through that matrix's inverse, then this one.
_XYZ_TO_LINEAR_REC709 = np.array([[3.2409699, -1.5373832, -0.4986108], [-0.9692436, 1.8759675, 0.0415551],
                                  [0.0556301, -0.2039770, 1.0569715]])
_XYZ_TO_REC709_CYCLES = np.array([[3.2404542, -1.5371385, -0.4985314], [-0.9692660, 1.8760108, 0.0415560],
                                  [0.0556434, -0.2040259, 1.0572252]])
_WORKING_SPACE = "Linear Rec.709"
# Cycles' Blackbody fit (Rec.709 by its built-in matrix) into the working space
_BLACKBODY_TO_WORKING = _XYZ_TO_LINEAR_REC709 @ np.linalg.inv(_XYZ_TO_REC709_CYCLES)
# RGB to BW's weights: the Y row of that matrix's inverse, as Cycles derives them (not the rounded 0.2126,
# 0.7152, 0.0722)
_LUMINANCE = np.linalg.inv(_XYZ_TO_LINEAR_REC709)[1]


def _by_identifier(node, identifier):
    """The input whose identifier is `identifier` (the Mix node's inputs share names across data types)."""
    found = next((s for s in node.inputs if s.identifier == identifier), None)
    if found is None:
        raise Unsupported(f"the {node.bl_label} node ('{node.name}') has no input '{identifier}' in this Blender")
    return found


def _color_out(node, out):
    return {node.outputs[0].identifier: Value(out, RGBA)}


@emitter("ShaderNodeMix")
def mix(c, node):
    kind = node.data_type
    clamp = int(bool(node.clamp_factor))
    if kind == "FLOAT":
        fac, a, b = (c.socket(_by_identifier(node, i), FLOAT).register for i in ("Factor_Float", "A_Float", "B_Float"))
        out = c.temp()
        c.emit(nc.OP_MIX_FLOAT, clamp, fac, a, b, out)
        return {"Result_Float": Value(out, FLOAT)}
    if kind == "VECTOR":
        uniform = node.factor_mode == "UNIFORM"
        fac = c.socket(_by_identifier(node, "Factor_Float" if uniform else "Factor_Vector"),
                       FLOAT if uniform else VECTOR).register
        a, b = (c.socket(_by_identifier(node, i), VECTOR).register for i in ("A_Vector", "B_Vector"))
        out = c.temp(3)
        c.emit(nc.OP_MIX_VECTOR, clamp, int(not uniform), fac, a, b, out)
        return {"Result_Vector": Value(out, VECTOR)}
    if kind == "RGBA":
        fac = c.socket(_by_identifier(node, "Factor_Float"), FLOAT).register
        a, b = (c.socket(_by_identifier(node, i), RGBA).register for i in ("A_Color", "B_Color"))
        out = c.temp(3)
        c.emit(nc.OP_MIX_COLOR, _blend(node), clamp, int(bool(node.clamp_result)), fac, a, b, out)
        return {"Result_Color": Value(out, RGBA)}
    raise Unsupported(f"the Mix node ('{node.name}') of data type {kind}")


def _blend(node):
    if node.blend_type not in nc.BLENDS:
        raise Unsupported(f"the {node.bl_label} node ('{node.name}') with blend mode {node.blend_type}")
    return nc.BLENDS.index(node.blend_type)


@emitter("ShaderNodeMixRGB")
def mix_rgb(c, node):
    """The old MixRGB: its factor always clamped (as Cycles' Mix of that node), its result when Clamp is on."""
    fac, a, b = c.input(node, 0, FLOAT).register, c.input(node, 1, RGBA).register, c.input(node, 2, RGBA).register
    out = c.temp(3)
    c.emit(nc.OP_MIX_COLOR, _blend(node), 1, int(bool(node.use_clamp)), fac, a, b, out)
    return _color_out(node, out)


def _mode(node):
    mode = getattr(node, "mode", "RGB")
    if mode not in nc.COLOR_MODES:
        raise Unsupported(f"the {node.bl_label} node ('{node.name}') in mode {mode}")
    return nc.COLOR_MODES.index(mode)


def _separate(c, node, mode):
    color = c.input(node, 0, RGBA).register
    out = c.temp(3)
    c.emit(nc.OP_SEPARATE_COLOR, mode, color, out)
    return {s.identifier: Value(out.at(i), FLOAT) for i, s in enumerate(node.outputs[:3])}


def _combine(c, node, mode):
    r, g, b = (c.input(node, i, FLOAT).register for i in range(3))
    out = c.temp(3)
    c.emit(nc.OP_COMBINE_COLOR, mode, r, g, b, out)
    return _color_out(node, out)


@emitter("ShaderNodeSeparateColor")
def separate_color(c, node):
    return _separate(c, node, _mode(node))


@emitter("ShaderNodeCombineColor")
def combine_color(c, node):
    return _combine(c, node, _mode(node))


@emitter("ShaderNodeSeparateRGB", "ShaderNodeSeparateHSV")
def separate_old(c, node):
    return _separate(c, node, nc.COLOR_MODES.index("HSV" if node.bl_idname.endswith("HSV") else "RGB"))


@emitter("ShaderNodeCombineRGB", "ShaderNodeCombineHSV")
def combine_old(c, node):
    return _combine(c, node, nc.COLOR_MODES.index("HSV" if node.bl_idname.endswith("HSV") else "RGB"))


# The nodes that adjust a colour: their opcode and their inputs' kinds, in the order of the node's inputs
# (Hue, Saturation, Value, Fac, Color; Fac, Color; Color, Bright, Contrast; Color, Gamma)
_ADJUSTERS = {"ShaderNodeHueSaturation": (nc.OP_HUE_SATURATION, (FLOAT, FLOAT, FLOAT, FLOAT, RGBA)),
              "ShaderNodeInvert": (nc.OP_INVERT, (FLOAT, RGBA)),
              "ShaderNodeBrightContrast": (nc.OP_BRIGHT_CONTRAST, (RGBA, FLOAT, FLOAT)),
              "ShaderNodeGamma": (nc.OP_GAMMA, (RGBA, FLOAT))}


@emitter(*_ADJUSTERS)
def adjust(c, node):
    op, kinds = _ADJUSTERS[node.bl_idname]
    operands = [c.input(node, i, kind).register for i, kind in enumerate(kinds)]
    out = c.temp(3)
    c.emit(op, *operands, out)
    return _color_out(node, out)


@emitter("ShaderNodeRGBToBW")
def rgb_to_bw(c, node):
    _working_space(node)
    color = c.input(node, 0, RGBA).register
    out = c.temp()
    c.emit(nc.OP_RGB_TO_BW, color, c.constant(*_LUMINANCE), out)
    return {node.outputs[0].identifier: Value(out, FLOAT)}


def _working_space(node):
    import bpy
    space = getattr(getattr(bpy.data, "colorspace", None), "working_space", _WORKING_SPACE)
    if space != _WORKING_SPACE:
        raise Unsupported(f"the {node.bl_label} node ('{node.name}') in the working colour space {space} "
                          f"(Photon Map has its colours in {_WORKING_SPACE} only)")


def _spectral(c, node, op, matrix):
    _working_space(node)
    value = c.input(node, 0, FLOAT).register
    out = c.temp(3)
    c.emit(op, value, c.constant(*matrix.ravel()), out)
    return _color_out(node, out)


@emitter("ShaderNodeBlackbody")
def blackbody(c, node):
    return _spectral(c, node, nc.OP_BLACKBODY, _BLACKBODY_TO_WORKING)


def blackbody_color(kelvin):
    """(3,) float64 the colour of a black body at `kelvin` as Cycles computes it for the Principled Volume's
    blackbody emission: its fit (core.surfaces.nodes_color.blackbody_rec709) taken into the working space,
    without the Blackbody node's clamp at 0."""
    fit = getattr(nc.blackbody_rec709, "py_func", nc.blackbody_rec709)    # (Python's own: nothing compiled)
    return _BLACKBODY_TO_WORKING @ np.array(fit(float(kelvin)), np.float64)


@emitter("ShaderNodeWavelength")
def wavelength(c, node):
    return _spectral(c, node, nc.OP_WAVELENGTH, _XYZ_TO_LINEAR_REC709)


# --- tables ---------------------------------------------------------------------------------------------

@emitter("ShaderNodeValToRGB")
def color_ramp(c, node):
    ramp = node.color_ramp
    steps = np.arange(nc.TABLE_SIZE + 1, dtype=np.float32) / np.float32(nc.TABLE_SIZE)
    table = np.array([tuple(ramp.evaluate(float(t))) for t in steps], np.float32)
    fac = c.input(node, "Fac", FLOAT).register
    out, alpha = c.temp(3), c.temp()
    c.emit(nc.OP_RAMP, fac, out, alpha, int(ramp.interpolation != "CONSTANT"), len(table),
           *nc.table_words(table).tolist())
    return {node.outputs["Color"].identifier: Value(out, RGBA), node.outputs["Alpha"].identifier: Value(alpha, FLOAT)}


def _curve_table(mapping, curves, through_first):
    """(min x, max x, table (TABLE_SIZE + 1, len(curves))) of a curve mapping's curves, as Cycles fills it:
    each curve at evenly spaced x over the curves' common range (and through curve 3, RGB Curves' combined
    curve, first, when through_first)."""
    mapping.update()
    mapping.initialize()
    maps = list(mapping.curves)
    used = maps[:4] if through_first else maps[:curves]
    low = min(m.points[0].location[0] for m in used)
    high = max(m.points[len(m.points) - 1].location[0] for m in used)
    table = np.empty((nc.TABLE_SIZE + 1, curves), np.float32)
    span = np.float32(high) - np.float32(low)
    for i in range(nc.TABLE_SIZE + 1):
        x = float(np.float32(low) + np.float32(i) / np.float32(nc.TABLE_SIZE) * span)
        if through_first:
            x = mapping.evaluate(maps[3], x)
        for k in range(curves):
            table[i, k] = mapping.evaluate(maps[k], x)
    return low, high, table


def _curves(c, node, op, value, curves, through_first):
    mapping = node.mapping
    low, high, table = _curve_table(mapping, curves, through_first)
    fac = c.input(node, 0, FLOAT).register
    out = c.temp(curves)
    c.emit(op, fac, value.register, out, int(mapping.extend == "EXTRAPOLATED"), c.constant(low), c.constant(high),
           len(table), *nc.table_words(table).tolist())
    return {node.outputs[0].identifier: Value(out, value.kind)}


@emitter("ShaderNodeRGBCurve")
def rgb_curves(c, node):
    return _curves(c, node, nc.OP_CURVES, c.input(node, "Color", RGBA), 3, True)


@emitter("ShaderNodeVectorCurve")
def vector_curves(c, node):
    return _curves(c, node, nc.OP_CURVES, c.input(node, "Vector", VECTOR), 3, False)


@emitter("ShaderNodeFloatCurve")
def float_curve(c, node):
    return _curves(c, node, nc.OP_CURVE, c.input(node, "Value", FLOAT), 1, False)
