"""The colour nodes in shader programs (core.surfaces.nodes_color) against Cycles: each node and mode on a
grid of inputs made from the cell's coordinate (values outside [0, 1] too), rendered by both engines through
Emission, every pixel within 1e-4 relative (relative_error's floor) of Cycles'.

A grid holds several settings side by side: its columns are cut into `count` blocks, each block's node made
by make(k, u, v) from the cell's coordinate within its block (u, v in (LOW, HIGH)), and a chain of Mix
nodes with factors exactly 0 or 1 shows block k's node in block k.
"""

import numpy as np
import pytest

import node_grid

pytestmark = pytest.mark.blender

SIZE = 32
# the range u and v sweep within a block, beyond [0, 1]; with a block's width a power of 2 in cells, u, v and
# the colours made of them below are float32 numbers exactly (in either engine's arithmetic), so that only
# the node under test can tell the engines apart
LOW, HIGH = -0.25, 1.25


def _math(nodes, links, operation, a, b=None, c=None, clamp=False):
    node = nodes.new("ShaderNodeMath")
    node.operation = operation
    node.use_clamp = clamp
    for i, value in enumerate((a, b, c)):
        if value is None:
            continue
        if isinstance(value, (int, float)):
            node.inputs[i].default_value = value
        else:
            links.new(value, node.inputs[i])
    return node.outputs[0]


def _combine(nodes, links, x, y, z):
    node = nodes.new("ShaderNodeCombineXYZ")
    for i, value in enumerate((x, y, z)):
        if isinstance(value, (int, float)):
            node.inputs[i].default_value = value
        else:
            links.new(value, node.inputs[i])
    return node.outputs[0]


def blocks(count, make):
    """A grid's build function: `count` blocks side by side, block k showing make(nodes, links, k, u, v)."""
    def build(nodes, links, vector):
        separate = nodes.new("ShaderNodeSeparateXYZ")
        links.new(vector, separate.inputs[0])
        x, y = separate.outputs[0], separate.outputs[1]
        width = 1.0 / count
        start = _math(nodes, links, "SNAP", x, width)
        local = _math(nodes, links, "SUBTRACT", x, start)
        u = _math(nodes, links, "MULTIPLY_ADD", local, count * (HIGH - LOW), LOW)
        v = _math(nodes, links, "MULTIPLY_ADD", y, HIGH - LOW, LOW)
        shown = None
        for k in range(count):
            socket = make(nodes, links, k, u, v)
            if shown is None:
                shown = socket
                continue
            # 1 from block k on (cell centres are half a cell from a block's edge), else 0
            pick = _math(nodes, links, "MULTIPLY_ADD", x, 4.0 * SIZE, -4.0 * SIZE * k * width, clamp=True)
            chain = nodes.new("ShaderNodeMix")
            chain.data_type = "RGBA"
            links.new(pick, chain.inputs["Factor"])
            links.new(shown, chain.inputs[6])
            links.new(socket, chain.inputs[7])
            shown = chain.outputs[2]
        return shown
    return build


def _compare(bpy, scene, tmp_path, name):
    theirs = node_grid.cycles(bpy, scene, tmp_path, f"{name}_cycles")
    ours = node_grid.ours(bpy, scene, tmp_path, f"{name}_ours")
    assert np.isfinite(theirs).all()
    error = node_grid.relative_error(ours, theirs)
    worst = np.unravel_index(np.argmax(error), error.shape)
    assert error.max() < 1e-4, (name, error.max(), worst, ours[worst], theirs[worst])
    return theirs


def _colours(nodes, links, u, v):
    """Two colours and a factor from the cell: a = (u, v, u v), b = (v, 1 - u, 0.5 + u - v), factor 0.625 u +
    0.5 v - 0.125 (all outside [0, 1] somewhere)."""
    uv = _math(nodes, links, "MULTIPLY", u, v)
    a = _combine(nodes, links, u, v, uv)
    one_minus_u = _math(nodes, links, "MULTIPLY_ADD", u, -1.0, 1.0)
    u_minus_v = _math(nodes, links, "SUBTRACT", u, v)
    b = _combine(nodes, links, v, one_minus_u, _math(nodes, links, "ADD", u_minus_v, 0.5))
    fac = _math(nodes, links, "MULTIPLY_ADD", u, 0.625, _math(nodes, links, "MULTIPLY_ADD", v, 0.5, -0.125))
    return a, b, fac


BLENDS = ("MIX", "DARKEN", "MULTIPLY", "BURN", "LIGHTEN", "SCREEN", "DODGE", "ADD", "OVERLAY", "SOFT_LIGHT",
          "LINEAR_LIGHT", "DIFFERENCE", "EXCLUSION", "SUBTRACT", "DIVIDE", "HUE", "SATURATION", "COLOR", "VALUE")


def test_mix_color_every_blend_mode(bpy, tmp_path):
    """The Mix node on colours, every blend mode, with and without its factor and its result clamped."""
    per = 4
    nodes_by_block = {}

    def make(nodes, links, k, u, v):
        a, b, fac = _colours(nodes, links, u, v)
        node = nodes.new("ShaderNodeMix")
        node.data_type = "RGBA"
        node.name = f"under test {k}"
        links.new(fac, node.inputs[0])
        links.new(a, node.inputs[6])
        links.new(b, node.inputs[7])
        nodes_by_block[k] = node
        return node.outputs[2]

    scene = node_grid.grid(bpy, blocks(per, make), size=SIZE, low=(0.0, 0.0), span=1.0)
    for first in range(0, len(BLENDS), per):
        for k in range(per):
            node = nodes_by_block[k]
            node.blend_type = BLENDS[(first + k) % len(BLENDS)]
            node.clamp_factor = first % 8 == 0
            node.clamp_result = first == 8
        _compare(bpy, scene, tmp_path, f"mix_{first}")


def test_mix_numbers_vectors_and_the_old_mix_rgb(bpy, tmp_path):
    """Mix on numbers, on vectors by one factor and by a factor per component, and the old MixRGB (its
    factor always clamped, its result when Clamp is on), each with clamping off and on."""
    made = []

    def make(nodes, links, k, u, v):
        a, b, fac = _colours(nodes, links, u, v)
        if k == 3:
            node = nodes.new("ShaderNodeMixRGB")
            node.blend_type = "DODGE"
            links.new(fac, node.inputs[0])
            links.new(a, node.inputs[1])
            links.new(b, node.inputs[2])
            made.append(node)
            return node.outputs[0]
        node = nodes.new("ShaderNodeMix")
        node.data_type = ("FLOAT", "VECTOR", "VECTOR")[k]
        node.factor_mode = "NON_UNIFORM" if k == 2 else "UNIFORM"
        if k == 0:
            links.new(fac, node.inputs[0])
            links.new(u, node.inputs[2])
            links.new(v, node.inputs[3])
            out = node.outputs[0]
        else:
            if k == 2:
                links.new(_combine(nodes, links, fac, u, v), node.inputs[1])
            else:
                links.new(fac, node.inputs[0])
            links.new(a, node.inputs[4])
            links.new(b, node.inputs[5])
            out = node.outputs[1]
        made.append(node)
        return out

    scene = node_grid.grid(bpy, blocks(4, make), size=SIZE, low=(0.0, 0.0), span=1.0)
    for clamp in (False, True):
        for node in made:
            if node.bl_idname == "ShaderNodeMixRGB":
                node.use_clamp = clamp
            else:
                node.clamp_factor = clamp
                node.clamp_result = clamp
        _compare(bpy, scene, tmp_path, f"mix_kinds_{clamp}")


def _ramp_stops(ramp):
    elements = ramp.elements
    elements[0].position, elements[0].color = 0.1, (0.9, 0.1, 0.2, 1.0)
    elements[1].position, elements[1].color = 0.85, (0.1, 0.3, 1.0, 0.2)
    elements.new(0.4).color = (0.2, 1.0, 0.1, 0.6)
    elements.new(0.55).color = (1.0, 0.8, 0.0, 0.0)


def test_color_ramp_every_interpolation_and_colour_mode(bpy, tmp_path):
    """Color Ramp with each interpolation side by side, in RGB, HSV and HSL with each hue interpolation, its
    factor from below 0 to above 1; then its Alpha output."""
    ramps = []

    def make(nodes, links, k, u, v):
        node = nodes.new("ShaderNodeValToRGB")
        _ramp_stops(node.color_ramp)
        node.color_ramp.interpolation = ("EASE", "CARDINAL", "LINEAR", "B_SPLINE", "CONSTANT")[k % 5]
        # a factor between the table's entries (k / 256), where Cycles interpolates
        links.new(_math(nodes, links, "MULTIPLY_ADD", u, 0.93 if k < 5 else 0.71, 0.0123), node.inputs[0])
        ramps.append(node)
        return node.outputs["Color"]

    scene = node_grid.grid(bpy, blocks(8, make), size=SIZE, low=(0.0, 0.0), span=1.0)
    for mode, hue in (("RGB", "NEAR"), ("HSV", "NEAR"), ("HSV", "FAR"), ("HSL", "CW"), ("HSL", "CCW")):
        for node in ramps:
            node.color_ramp.color_mode = mode
            node.color_ramp.hue_interpolation = hue
        _compare(bpy, scene, tmp_path, f"ramp_{mode}_{hue}")
    tree = bpy.data.materials["Grid"].node_tree
    for node in ramps:
        for link in list(node.outputs["Color"].links):
            tree.links.new(node.outputs["Alpha"], link.to_socket)
    _compare(bpy, scene, tmp_path, "ramp_alpha")


def _bend(curve, points, handle):
    """Set a curve's points to `points` (x, y), each with handle type `handle`."""
    while len(curve.points) < len(points):
        curve.points.new(0.5, 0.5)
    for point, (x, y) in zip(curve.points, points):
        point.location = (x, y)
        point.handle_type = handle


def test_curves_rgb_vector_and_float(bpy, tmp_path):
    """RGB Curves (each channel's curve and the combined one), Vector Curves and Float Curve, extrapolated and
    extended past their points, with a factor from below 0 to above 1, then with vector handles."""
    made = []

    def make(nodes, links, k, u, v):
        a, b, fac = _colours(nodes, links, u, v)
        kind = ("ShaderNodeRGBCurve", "ShaderNodeVectorCurve", "ShaderNodeFloatCurve", "ShaderNodeRGBCurve")[k % 4]
        node = nodes.new(kind)
        node.mapping.extend = "EXTRAPOLATED" if k < 4 else "HORIZONTAL"
        links.new(fac, node.inputs[0])
        links.new(u if kind == "ShaderNodeFloatCurve" else a, node.inputs[1])
        made.append(node)
        return node.outputs[0]

    shapes = ([(0.0, 0.1), (0.3, 0.6), (1.0, 0.9)], [(0.1, 0.0), (0.5, 0.2), (0.9, 1.0)],
              [(0.0, 1.0), (0.6, 0.3), (1.0, 0.2)], [(0.0, 0.0), (0.4, 0.7), (1.0, 1.0)])
    scene = node_grid.grid(bpy, blocks(8, make), size=SIZE, low=(0.0, 0.0), span=1.0)
    for handle in ("AUTO", "VECTOR"):
        for node in made:
            for curve, shape in zip(node.mapping.curves, shapes):
                if node.bl_idname == "ShaderNodeVectorCurve":
                    shape = [(2.0 * x - 1.0, 2.0 * y - 1.0) for x, y in shape]
                _bend(curve, shape, handle)
            node.mapping.update()
        _compare(bpy, scene, tmp_path, f"curves_{handle}")


def test_color_converters(bpy, tmp_path):
    """Separate and Combine Color in RGB, HSV and HSL; Hue/Saturation/Value, Invert, Bright/Contrast, Gamma and
    RGB to BW on the same colours."""
    modal = []

    def make(nodes, links, k, u, v):
        a, b, fac = _colours(nodes, links, u, v)
        if k == 0:
            node = nodes.new("ShaderNodeSeparateColor")
            links.new(a, node.inputs[0])
            modal.append(node)
            return _combine(nodes, links, *node.outputs[:3])
        if k == 1:
            node = nodes.new("ShaderNodeCombineColor")
            for i, socket in enumerate((u, v, fac)):
                links.new(socket, node.inputs[i])
            modal.append(node)
            return node.outputs[0]
        if k == 2:
            node = nodes.new("ShaderNodeHueSaturation")
            links.new(u, node.inputs["Hue"])
            links.new(_math(nodes, links, "MULTIPLY", v, 2.0), node.inputs["Saturation"])
            links.new(fac, node.inputs["Value"])
            links.new(_math(nodes, links, "ADD", fac, 0.2), node.inputs["Fac"])
            links.new(b, node.inputs["Color"])
            return node.outputs[0]
        if k == 3:
            node = nodes.new("ShaderNodeInvert")
            links.new(fac, node.inputs["Fac"])
            links.new(a, node.inputs["Color"])
            return node.outputs[0]
        if k == 4:
            node = nodes.new("ShaderNodeBrightContrast")
            links.new(a, node.inputs["Color"])
            links.new(_math(nodes, links, "SUBTRACT", v, 0.5), node.inputs["Bright"])
            links.new(_math(nodes, links, "MULTIPLY", u, 2.0), node.inputs["Contrast"])
            return node.outputs[0]
        if k == 5:
            node = nodes.new("ShaderNodeGamma")
            links.new(b, node.inputs["Color"])
            links.new(_math(nodes, links, "MULTIPLY_ADD", u, 2.0, 0.5), node.inputs["Gamma"])
            return node.outputs[0]
        node = nodes.new("ShaderNodeRGBToBW")
        links.new(a if k == 6 else b, node.inputs[0])
        return node.outputs[0]

    scene = node_grid.grid(bpy, blocks(8, make), size=SIZE, low=(0.0, 0.0), span=1.0)
    for mode in ("RGB", "HSV", "HSL"):
        for node in modal:
            node.mode = mode
        _compare(bpy, scene, tmp_path, f"converters_{mode}")


def test_blackbody_and_wavelength(bpy, tmp_path):
    """Blackbody from below 800 K to above 12000 K (every piece of Cycles' fit) and Wavelength from below
    380 nm to above 780 nm."""
    def make(nodes, links, k, u, v):
        if k < 2:
            node = nodes.new("ShaderNodeBlackbody")
            spread = 8000.0 if k == 0 else 4000.0
            start = 600.0 if k == 0 else 9000.0
            value = _math(nodes, links, "MULTIPLY_ADD", _math(nodes, links, "ADD", u, v), spread / 2.5, start)
        else:
            node = nodes.new("ShaderNodeWavelength")
            value = _math(nodes, links, "MULTIPLY_ADD", _math(nodes, links, "ADD", u, v), 450.0 / 2.5, 320.0 + 40 * k)
        links.new(value, node.inputs[0])
        return node.outputs[0]

    scene = node_grid.grid(bpy, blocks(4, make), size=SIZE, low=(0.0, 0.0), span=1.0)
    _compare(bpy, scene, tmp_path, "spectral")


def test_table_words_carry_float32_numbers_exactly():
    """The ramp and curve tables travel in instruction words as float32 bits: read back, every number is the
    float32 it was, subnormals and infinities included."""
    from photon_engine.core.surfaces import nodes_color as nc
    values = np.array([0.0, -0.0, 1.0, -2.5, 0.1, 1e-40, -3e-45, 3.4e38, np.inf, -np.inf, 0.7071067], np.float32)
    back = np.array([nc.word_float(w) for w in nc.table_words(values)])
    assert np.array_equal(back, values.astype(np.float64))
    assert np.isnan(nc.word_float(nc.table_words(np.array([np.nan]))[0]))
