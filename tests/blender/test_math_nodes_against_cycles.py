"""The number and vector nodes (Math, Vector Math, Map Range, Clamp, Mapping, Vector Rotate, Vector
Transform) on grids of inputs, against the values Cycles gives: one tile of node_grid's grid per operation
or setting, many tiles to a render, every pixel within 1e-4 relative (node_grid.relative_error's floor).

A tile's operands come from its cell's coordinate (x, y in [-4, 4), snapped to 0.5 apart), moved to
a = x - 0.25 and b = y - 0.25 (so that zero, whole and half numbers are among them) and scaled per tile
(large values in their own tiles). The operands are dyadic numbers of few bits, which float32 (Cycles)
and float64 (the machine) hold alike, so where float arithmetic rounds it is in the operation itself."""

import math

import numpy as np
import pytest

import node_grid

pytestmark = [pytest.mark.blender]

SIZE = 16                   # cells (pixels) across a tile
LOW, SPAN = (-4.0, -4.0), 8.0
TOLERANCE = 1e-4


def operands(nodes, links, vector):
    """Sockets a and b: the cell's x and y moved by -0.25 and multiplied by the Math nodes 'scale a' and
    'scale b' (1 unless a tile sets them)."""
    separate = nodes.new("ShaderNodeSeparateXYZ")
    links.new(vector, separate.inputs[0])
    out = []
    for axis, name in ((0, "scale a"), (1, "scale b")):
        shift = nodes.new("ShaderNodeMath")
        shift.operation = "SUBTRACT"
        links.new(separate.outputs[axis], shift.inputs[0])
        shift.inputs[1].default_value = 0.25
        scale = nodes.new("ShaderNodeMath")
        scale.name, scale.operation = name, "MULTIPLY"
        links.new(shift.outputs[0], scale.inputs[0])
        scale.inputs[1].default_value = 1.0
        out.append(scale.outputs[0])
    return out


def combine(nodes, links, x, y, z):
    """A Combine XYZ of sockets or numbers."""
    node = nodes.new("ShaderNodeCombineXYZ")
    for i, value in enumerate((x, y, z)):
        if isinstance(value, (int, float)):
            node.inputs[i].default_value = value
        else:
            links.new(value, node.inputs[i])
    return node.outputs[0]


def times(nodes, links, socket, factor):
    node = nodes.new("ShaderNodeMath")
    node.operation = "MULTIPLY"
    links.new(socket, node.inputs[0])
    node.inputs[1].default_value = factor
    return node.outputs[0]


def vectors(nodes, links, vector):
    """Three vector sockets that vary across the grid, from a and b: A = (a, b, 0.75),
    B = (b / 2, a, b - 1), C = (0.25, -a, 1.5)."""
    a, b = operands(nodes, links, vector)
    minus_one = nodes.new("ShaderNodeMath")
    minus_one.operation = "SUBTRACT"
    links.new(b, minus_one.inputs[0])
    minus_one.inputs[1].default_value = 1.0
    return (combine(nodes, links, a, b, 0.75), combine(nodes, links, times(nodes, links, b, 0.5), a,
                                                       minus_one.outputs[0]),
            combine(nodes, links, 0.25, times(nodes, links, a, -1.0), 1.5), a, b)


def tiles(bpy, build, settings, columns):
    """node_grid's scene with one tile per setting: tile k (left to right, then down) a copy of the grid's
    plane and material with settings[k](material's nodes) applied. The scene and the tiles' objects."""
    scene = node_grid.grid(bpy, build, size=SIZE, low=LOW, span=SPAN)
    plane = bpy.data.objects["Grid"]
    material = plane.data.materials[0]
    rows = -(-len(settings) // columns)
    objects = []
    for k, setting in enumerate(settings):
        if k == 0:
            tile, own = plane, material
        else:
            tile, own = plane.copy(), material.copy()
            tile.data = plane.data.copy()
            tile.data.materials[0] = own
            scene.collection.objects.link(tile)
        tile.location = ((k % columns) * SPAN, -(k // columns) * SPAN, 0.0)
        setting(own.node_tree.nodes)
        objects.append(tile)
    x0, y0 = LOW
    scene.camera.location = (x0 + columns * SPAN / 2.0, y0 + SPAN - rows * SPAN / 2.0, 5.0)
    scene.camera.data.ortho_scale = max(columns, rows) * SPAN
    scene.render.resolution_x, scene.render.resolution_y = columns * SIZE, rows * SIZE
    return scene, objects


def compare(bpy, scene, tmp_path, names, columns, rotated=0, floor=1e-3):
    """Render with both engines; assert every pixel within TOLERANCE (relative, above `floor`), naming the
    tiles that are not (`names` as the tiles; the image turned back by `rotated` quarter turns for the
    naming)."""
    theirs = node_grid.cycles(bpy, scene, tmp_path)
    ours = node_grid.ours(bpy, scene, tmp_path)
    assert np.isfinite(ours).all()
    finite = np.isfinite(theirs).all(axis=-1)
    error = np.where(finite, node_grid.relative_error(ours, np.where(np.isfinite(theirs), theirs, 0.0), floor), 0.0)
    error = np.rot90(error, rotated)
    ours_t, theirs_t = np.rot90(ours, rotated), np.rot90(theirs, rotated)
    bad = []
    for k, name in enumerate(names):
        r, c = k // columns, k % columns
        block = (slice(r * SIZE, (r + 1) * SIZE), slice(c * SIZE, (c + 1) * SIZE))
        worst = error[block].max()
        if not worst < TOLERANCE:
            i, j = np.unravel_index(error[block].argmax(), error[block].shape)
            bad.append(f"{name}: {worst:.2e} at cell {i, j}: ours {ours_t[block][i, j]} Cycles {theirs_t[block][i, j]}")
    assert not bad, "\n".join(bad)
    assert finite.mean() > 0.95
    return ours, theirs


def set_values(**values):
    """A setting: node name -> {property or input index: value}."""
    def setting(nodes):
        for name, props in values.items():
            node = nodes[name]
            for key, value in props.items():
                if isinstance(key, int):
                    node.inputs[key].default_value = value
                else:
                    setattr(node, key, value)
    return setting


def math_grid(nodes, links, vector):
    a, b = operands(nodes, links, vector)
    node = nodes.new("ShaderNodeMath")
    node.name = "under test"
    links.new(a, node.inputs[0])
    links.new(b, node.inputs[1])
    node.inputs[2].default_value = 0.5
    return node.outputs[0]


# large operands per operation: a x 64 and b x 16, but where the result would leave float32's range
_LARGE = {"POWER": (64.0, 1.0), "EXPONENT": (16.0, 1.0), "SINH": (16.0, 1.0), "COSH": (16.0, 1.0)}


def test_every_math_operation_with_and_without_clamp_gives_what_cycles_gives(bpy, tmp_path):
    from photon_engine.core.surfaces.nodes_math import MATH
    settings, names = [], []
    for op in MATH:
        big = _LARGE.get(op, (64.0, 16.0))
        for label, scale_a, scale_b, c, clamp in (("", 1.0, 1.0, 0.5, False), (" large", *big, -1.25, False),
                                                  (" clamped", 1.0, 1.0, 1.5, True)):
            settings.append(set_values(**{"under test": {"operation": op, "use_clamp": clamp, 2: c},
                                          "scale a": {1: scale_a}, "scale b": {1: scale_b}}))
            names.append(op + label)
    columns = 12
    scene, _ = tiles(bpy, math_grid, settings, columns)
    compare(bpy, scene, tmp_path, names, columns)


def vector_math_grid(nodes, links, vector):
    va, vb, vc, a, b = vectors(nodes, links, vector)
    node = nodes.new("ShaderNodeVectorMath")
    node.name = "under test"
    for i, socket in enumerate((va, vb, vc)):
        links.new(socket, node.inputs[i])
    links.new(a, node.inputs[3])
    shown = nodes.new("ShaderNodeVectorMath")           # Vector + Value: whichever the operation makes
    shown.operation = "ADD"
    links.new(node.outputs[0], shown.inputs[0])        # by index: a socket the operation hides has no name
    links.new(node.outputs[1], shown.inputs[1])
    return shown.outputs[0]


def test_every_vector_math_operation_gives_the_vector_and_value_cycles_gives(bpy, tmp_path):
    from photon_engine.core.surfaces.nodes_math import VECTOR_MATH
    settings, names = [], []
    for op in VECTOR_MATH:
        for label, scale_a, scale_b in (("", 1.0, 1.0), (" large", 64.0, 16.0) if op != "POWER" else (" large", 16.0, 1.0)):
            settings.append(set_values(**{"under test": {"operation": op}, "scale a": {1: scale_a},
                                          "scale b": {1: scale_b}}))
            names.append(op + label)
    columns = 10
    scene, _ = tiles(bpy, vector_math_grid, settings, columns)
    compare(bpy, scene, tmp_path, names, columns)


def map_range_grid(nodes, links, vector):
    va, vb, vc, a, b = vectors(nodes, links, vector)
    node = nodes.new("ShaderNodeMapRange")
    node.name = "under test"
    links.new(a, node.inputs[0])                        # Value, From Min, From Max
    links.new(b, node.inputs[1])
    node.inputs[2].default_value = 1.5
    links.new(va, node.inputs[6])                       # the vector ones
    links.new(vb, node.inputs[7])
    node.inputs[8].default_value = (1.5, -2.0, 0.5)
    node.inputs[10].default_value = (2.0, 1.0, -1.0)    # To Max (To Min set per tile)
    node.inputs[11].default_value = (4.0, 0.0, 2.5)     # Steps
    clamp = nodes.new("ShaderNodeClamp")
    clamp.name = "clamp"
    links.new(a, clamp.inputs[0])
    links.new(b, clamp.inputs[1])
    clamp.inputs[2].default_value = 1.0
    pick = nodes.new("ShaderNodeVectorMath")            # the float Map Range's Result or the vector one's
    pick.operation = "ADD"                              # Vector: the other, hidden, is 0
    links.new(node.outputs[0], pick.inputs[0])
    links.new(node.outputs[1], pick.inputs[1])
    both = nodes.new("ShaderNodeVectorMath")
    both.operation = "ADD"
    links.new(pick.outputs[0], both.inputs[0])
    links.new(clamp.outputs[0], both.inputs[1])
    both.name = "shown"
    return both.outputs[0]


def test_map_range_and_clamp_of_floats_and_vectors_give_what_cycles_gives(bpy, tmp_path):
    settings, names = [], []
    for data in ("FLOAT", "FLOAT_VECTOR"):
        for kind in ("LINEAR", "STEPPED", "SMOOTHSTEP", "SMOOTHERSTEP"):
            for clamp in (False, True):
                for to_min in (-1.0, 3.0):
                    settings.append(set_values(**{
                        "under test": {"data_type": data, "interpolation_type": kind, "clamp": clamp, 3: to_min,
                                       4: 2.0, 5: 4.0 if to_min < 0 else 2.5, 9: (to_min, 0.0, 2.0)},
                        "clamp": {"clamp_type": "MINMAX", 0: 0.0, 1: 0.0, 2: 0.0}}))
                    names.append(f"{data} {kind} clamp {clamp} to min {to_min}")
    # the Clamp node alone: the Map Range's float maps onto the range [0, 0]
    for kind in ("MINMAX", "RANGE"):
        settings.append(set_values(**{"under test": {"data_type": "FLOAT", "interpolation_type": "LINEAR",
                                                     3: 0.0, 4: 0.0},
                                      "clamp": {"clamp_type": kind}}))
        names.append(f"Clamp {kind}")
    columns = 6
    scene, objects = tiles(bpy, map_range_grid, settings, columns)
    for tile, name in zip(objects, names):
        if not name.startswith("Clamp"):                # the Clamp's own inputs at 0 there: it adds 0
            tree = tile.data.materials[0].node_tree
            for socket in tree.nodes["clamp"].inputs:
                for link in list(socket.links):
                    tree.links.remove(link)
    compare(bpy, scene, tmp_path, names, columns)


def mapping_grid(nodes, links, vector):
    va, vb, vc, a, b = vectors(nodes, links, vector)
    quarter_a, quarter_b = times(nodes, links, a, 0.25), times(nodes, links, b, 0.25)
    # A at a sixteenth: where a rotation's terms cancel, float32 (Cycles) rounds ~1e-7 of their size,
    # which must stay below the 1e-7 that 1e-4 of the floor allows
    small = nodes.new("ShaderNodeVectorMath")
    small.operation = "SCALE"
    links.new(va, small.inputs[0])
    small.inputs[3].default_value = 0.0625
    mapping = nodes.new("ShaderNodeMapping")
    mapping.name = "mapping"
    links.new(small.outputs[0], mapping.inputs[0])     # Vector, Location, Rotation, Scale
    mapping.inputs[1].default_value = (0.125, -0.0625, 0.25)
    mapping.inputs[2].default_value = (0.3, -0.7, 1.1)
    links.new(combine(nodes, links, 1.5, -0.5, times(nodes, links, b, 0.5)), mapping.inputs[3])
    rotation = combine(nodes, links, quarter_a, 0.7, quarter_b)
    rotation.node.name = "linked rotation"
    rotate = nodes.new("ShaderNodeVectorRotate")
    rotate.name = "rotate"
    links.new(mapping.outputs[0], rotate.inputs[0])    # Vector, Center, Axis, Angle, Rotation
    rotate.inputs[1].default_value = (0.125, -0.0625, 0.03125)
    links.new(vb, rotate.inputs[2])
    links.new(times(nodes, links, a, 0.5), rotate.inputs[3])
    links.new(rotation, rotate.inputs[4])
    return rotate.outputs[0]


def test_mapping_and_vector_rotate_of_every_type_give_what_cycles_gives(bpy, tmp_path):
    settings, names = [], []
    for kind in ("POINT", "TEXTURE", "VECTOR", "NORMAL"):
        for linked in (False, True):
            settings.append(set_values(mapping={"vector_type": kind}))
            names.append(f"Mapping {kind}{' rotation linked' if linked else ''}")
    for kind in ("AXIS_ANGLE", "X_AXIS", "Y_AXIS", "Z_AXIS", "EULER_XYZ"):
        for invert in (False, True):
            settings.append(set_values(mapping={"vector_type": "POINT"}, rotate={"rotation_type": kind,
                                                                                 "invert": invert}))
            names.append(f"Vector Rotate {kind}{' inverted' if invert else ''}")
    columns = 6
    scene, objects = tiles(bpy, mapping_grid, settings, columns)
    for tile, name in zip(objects, names):
        tree = tile.data.materials[0].node_tree
        mapping = tree.nodes["mapping"]
        if name.startswith("Mapping") and name.endswith("linked"):
            tree.links.new(tree.nodes["linked rotation"].outputs[0], mapping.inputs[2])
        if name.startswith("Mapping"):                  # the Mapping shown, not rotated after
            emission = next(n for n in tree.nodes if n.type == "EMISSION")
            tree.links.new(mapping.outputs[0], emission.inputs[0])
    compare(bpy, scene, tmp_path, names, columns)


def transform_grid(nodes, links, vector):
    va, vb, vc, a, b = vectors(nodes, links, vector)
    small = nodes.new("ShaderNodeVectorMath")
    small.operation = "SCALE"
    links.new(va, small.inputs[0])
    small.inputs[3].default_value = 0.25
    node = nodes.new("ShaderNodeVectorTransform")
    node.name = "under test"
    links.new(small.outputs[0], node.inputs[0])
    return node.outputs[0]


def test_vector_transform_between_world_object_and_camera_gives_what_cycles_gives(bpy, tmp_path):
    settings, names = [], []
    spaces = ("WORLD", "OBJECT", "CAMERA")
    for kind in ("POINT", "VECTOR", "NORMAL"):
        for start in spaces:
            for end in spaces:
                settings.append(set_values(**{"under test": {"vector_type": kind, "convert_from": start,
                                                             "convert_to": end}}))
                names.append(f"{kind} {start} to {end}")
    settings, names = settings + settings[:9], names + [n + " again" for n in names[:9]]   # a square of tiles
    columns = 6
    scene, objects = tiles(bpy, transform_grid, settings, columns)
    # the tiles turned a quarter about their normal and stretched along it (which leaves each tile's
    # pixels its cells), the camera turned a quarter about its view and moved: matrices of every part
    for tile in objects:
        tile.rotation_euler = (0.0, 0.0, math.pi / 2.0)
        tile.scale = (1.0, 1.0, 2.5)
    scene.camera.rotation_euler = (0.0, 0.0, math.pi / 2.0)
    # Cycles' matrices are float32: a point through them carries their rounding times the tiles' and the
    # camera's distances (up to 40 units), ~40 x 1e-7 where its terms cancel; the floor scales with them
    compare(bpy, scene, tmp_path, names, columns, rotated=1, floor=40 * 1e-3)


def test_math_operation_edge_cases_follow_cycles_safe_rules_and_make_no_nan():
    from photon_engine.core.surfaces.nodes_math import MATH, math_operation, vector_math
    op = MATH.index
    assert math_operation(op("DIVIDE"), 3.0, 0.0, 0.0) == 0.0
    assert math_operation(op("MODULO"), 3.0, 0.0, 0.0) == 0.0
    assert math_operation(op("FLOORED_MODULO"), -1.0, 3.0, 0.0) == 2.0
    assert math_operation(op("MODULO"), -1.0, 3.0, 0.0) == -1.0
    assert math_operation(op("SNAP"), 3.0, 0.0, 0.0) == 0.0
    assert math_operation(op("POWER"), -2.0, 0.5, 0.0) == 0.0
    assert math_operation(op("POWER"), -2.0, 3.0, 0.0) == -8.0
    assert math_operation(op("LOGARITHM"), -2.0, 10.0, 0.0) == 0.0
    assert math_operation(op("LOGARITHM"), 8.0, 1.0, 0.0) == 0.0            # a base of 1: log 1 is 0
    assert math_operation(op("LOGARITHM"), 8.0, 2.0, 0.0) == pytest.approx(3.0)
    assert math_operation(op("SQRT"), -4.0, 0.0, 0.0) == 0.0
    assert math_operation(op("INVERSE_SQRT"), 0.0, 0.0, 0.0) == 0.0
    assert math_operation(op("ARCSINE"), 2.0, 0.0, 0.0) == pytest.approx(math.pi / 2)
    assert math_operation(op("ARCCOSINE"), -3.0, 0.0, 0.0) == pytest.approx(math.pi)
    assert math_operation(op("ARCTAN2"), -0.0, -0.0, 0.0) == 0.0
    assert math_operation(op("WRAP"), 5.0, 1.0, 1.0, ) == 1.0               # an empty range: its end
    assert math_operation(op("PINGPONG"), 5.0, 0.0, 0.0) == 0.0
    assert math_operation(op("SIGN"), 0.0, 0.0, 0.0) == 0.0
    assert math_operation(op("COMPARE"), 1.0, 1.0 + 1e-8, 0.0) == 1.0      # float32's epsilon at the least
    assert math_operation(op("SMOOTH_MIN"), 1.0, 2.0, 0.0) == 1.0
    assert math_operation(op("MINIMUM"), math.nan, 2.0, 0.0) == 2.0
    nan_free = [math_operation(i, a, b, c) for i in range(len(MATH))
                for a in (-1e30, -3.0, -1.0, -0.5, 0.0, 0.5, 1.0, 3.0, 1e30) for b in (-2.0, 0.0, 0.5, 2.0)
                for c in (0.0, 1.0)]
    assert not np.isnan(nan_free).any()
    # Vector Math: a zero normal or projection axis gives no NaN
    assert vector_math(6, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0) == (0.0, 0.0, 0.0, 0.0)
    assert vector_math(14, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0) == (0.0, 0.0, 0.0, 0.0)
    assert not np.isnan(vector_math(8, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.5)).any()
