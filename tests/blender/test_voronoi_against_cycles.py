"""The Voronoi Texture node in shader programs against Cycles: every feature, metric and dimension, the fractal
settings, negative and large coordinates, cell boundaries where distances tie, and Generated coordinates where
its Vector is unlinked. Each pixel of a 32 x 32 grid shows one node's output at its cell's centre; the grid is
cut into 16 tiles of 8 x 8 pixels, each a plane of its own with its own node (a setting per tile), so that one
render compares sixteen settings. The coordinates a tile's node is given are exact in float32 (dyadic), so
that both renderers find the same cells, and every pixel must agree within 1e-4 (relative_error's floor)."""

import numpy as np
import pytest

import node_grid

pytestmark = [pytest.mark.blender, pytest.mark.slow]

SIZE, TILES = 32, 4                 # pixels across; tiles across
LOW, SPAN = (-0.5, 0.25), 1.0
STEP = SPAN / SIZE


def _voronoi(nodes, links, vector, setting):
    """A Voronoi Texture node set as `setting` says (node properties and input values by name), fed the
    tile's coordinate mapped by (scale, offset) as setting['map'] gives, and W from it; its shown output."""
    setting = dict(setting)
    output = setting.pop("output", "Distance")
    k, offset = setting.pop("map", (8.0, -3.0))
    separate = nodes.new("ShaderNodeSeparateXYZ")
    links.new(vector, separate.inputs[0])
    combine = nodes.new("ShaderNodeCombineXYZ")
    mapped = []
    for axis in range(3):
        m = nodes.new("ShaderNodeMath")
        m.operation = "MULTIPLY_ADD"
        links.new(separate.outputs[axis], m.inputs[0])
        m.inputs[1].default_value = k
        m.inputs[2].default_value = offset + 0.375 * axis
        links.new(m.outputs[0], combine.inputs[axis])
        mapped.append(m)
    w = nodes.new("ShaderNodeMath")             # W = mapped x + y / 2: varies across the tile for 1D
    w.operation = "MULTIPLY_ADD"
    links.new(separate.outputs[1], w.inputs[0])
    w.inputs[1].default_value = k / 2.0
    links.new(mapped[0].outputs[0], w.inputs[2])
    node = nodes.new("ShaderNodeTexVoronoi")
    for name, value in setting.items():         # the node's settings first: they make inputs available
        if not name[0].isupper():
            setattr(node, name, value)
    for name, value in setting.items():
        if name[0].isupper():
            node.inputs[name].default_value = value
    for name, socket in (("Vector", combine.outputs[0]), ("W", w.outputs[0])):
        if node.inputs.get(name) is not None:        # 1D has no Vector, 2D and 3D no W
            links.new(socket, node.inputs[name])
    return node.outputs[output]


def _material(bpy, name, build):
    material = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    nodes, links = material.node_tree.nodes, material.node_tree.links
    for node in list(nodes):
        nodes.remove(node)
    vector = node_grid.snapped_coordinates(nodes, links, STEP, 0.0)
    emission = nodes.new("ShaderNodeEmission")
    links.new(build(nodes, links, vector), emission.inputs["Color"])
    output = nodes.new("ShaderNodeOutputMaterial")
    links.new(emission.outputs["Emission"], output.inputs["Surface"])
    return material


def tiled(bpy, settings):
    """The grid with tile t (row-major from the bottom-left) showing a Voronoi node set as settings[t]."""
    scene = node_grid.grid(bpy, lambda nodes, links, vector: _voronoi(nodes, links, vector, settings[0]),
                           size=SIZE, low=LOW, span=SPAN)
    side = SPAN / TILES
    for t, setting in enumerate(settings):
        x0, y0 = LOW[0] + side * (t % TILES), LOW[1] + side * (t // TILES)
        mesh = bpy.data.meshes.new(f"Tile {t}")
        mesh.from_pydata([(x0, y0, 0.001), (x0 + side, y0, 0.001), (x0 + side, y0 + side, 0.001),
                          (x0, y0 + side, 0.001)], [], [(0, 1, 2, 3)])
        mesh.materials.append(_material(bpy, f"Tile {t}",
                                        lambda nodes, links, vector, s=setting: _voronoi(nodes, links, vector, s)))
        scene.collection.objects.link(bpy.data.objects.new(f"Tile {t}", mesh))
    return scene


def _tile(values, t):
    """Tile t's pixels of a (SIZE, SIZE, ...) image (row 0 at the top, as the passes are read)."""
    side = SIZE // TILES
    i, j = t % TILES, TILES - 1 - t // TILES
    return values[j * side:(j + 1) * side, i * side:(i + 1) * side]


def compare(bpy, tmp_path, settings, name):
    """Render the tiles in both engines; the largest relative error per tile, and both images."""
    scene = tiled(bpy, settings)
    theirs = node_grid.cycles(bpy, scene, tmp_path, f"{name}_cycles")
    ours = node_grid.ours(bpy, scene, tmp_path, f"{name}_ours")
    error = node_grid.relative_error(ours, theirs)
    return [float(_tile(error, t).max()) for t in range(len(settings))], ours, theirs


def _assert_agree(errors, settings):
    bad = [(s, e) for s, e in zip(settings, errors) if not e < 1e-4]
    assert not bad, f"tiles beyond 1e-4 relative: {bad}"


# each dimension's outputs (1D has no Position, 2D and 3D no W), and three more tiles
_OUTPUTS = ([("1D", o) for o in ("Distance", "Color", "W")] + [("2D", o) for o in ("Distance", "Color", "Position")]
            + [("3D", o) for o in ("Distance", "Color", "Position")]
            + [("4D", o) for o in ("Distance", "Color", "Position", "W")])


def _each_output(feature, extra=None):
    """F1, F2 or Smooth F1 in 1D-4D, each dimension's outputs, and three of them again at Randomness 0.5."""
    extra = extra or {}
    return ([dict(feature=feature, voronoi_dimensions=d, output=o, **extra) for d, o in _OUTPUTS]
            + [dict(feature=feature, voronoi_dimensions=d, output=o, **dict(extra, Randomness=0.5))
               for d, o in (("2D", "Color"), ("3D", "Distance"), ("4D", "W"))])


@pytest.mark.parametrize("feature, extra", [("F1", None), ("F2", {"Randomness": 0.75}),
                                            ("SMOOTH_F1", {"Smoothness": 0.6, "Scale": 1.5})])
def test_features_in_every_dimension(bpy, tmp_path, feature, extra):
    settings = _each_output(feature, extra)
    errors, ours, theirs = compare(bpy, tmp_path, settings, feature)
    _assert_agree(errors, settings)
    assert np.ptp(theirs) > 0.5                     # the tiles show values that vary


def test_metrics(bpy, tmp_path):
    settings = ([dict(distance=m, voronoi_dimensions=d, output=o) for m in ("MANHATTAN", "CHEBYCHEV")
                 for d in ("2D", "3D", "4D") for o in ("Distance", "Color")]
                + [dict(distance="MINKOWSKI", voronoi_dimensions="2D", Exponent=0.5),
                   dict(distance="MINKOWSKI", voronoi_dimensions="3D", Exponent=1.5, output="Color"),
                   dict(distance="MINKOWSKI", voronoi_dimensions="4D", Exponent=3.0),
                   dict(distance="MINKOWSKI", voronoi_dimensions="3D", Exponent=2.5, feature="SMOOTH_F1")])
    errors, _, _ = compare(bpy, tmp_path, settings, "metrics")
    _assert_agree(errors, settings)


def test_edges_and_radii(bpy, tmp_path):
    settings = ([dict(feature="DISTANCE_TO_EDGE", voronoi_dimensions=d) for d in ("1D", "2D", "3D", "4D")]
                + [dict(feature="N_SPHERE_RADIUS", voronoi_dimensions=d, output="Radius")
                   for d in ("1D", "2D", "3D", "4D")]
                + [dict(feature="DISTANCE_TO_EDGE", voronoi_dimensions=d, Randomness=0.4, distance="MANHATTAN")
                   for d in ("1D", "2D", "3D", "4D")]
                + [dict(feature="N_SPHERE_RADIUS", voronoi_dimensions=d, output="Radius", Randomness=0.6)
                   for d in ("1D", "2D", "3D", "4D")])
    errors, _, _ = compare(bpy, tmp_path, settings, "edges")
    _assert_agree(errors, settings)


def test_fractal(bpy, tmp_path):
    """Detail (whole, fractional, the most), Roughness, Lacunarity (also not dyadic) and Normalize."""
    fractal = [dict(Detail=2.0), dict(Detail=3.5, Roughness=0.7), dict(Detail=15.0, Lacunarity=1.3),
               dict(Detail=1.25, Lacunarity=2.7, normalize=True)]
    settings = ([dict(voronoi_dimensions="3D", output=o, **f) for f, o in zip(fractal, ("Distance", "Color",
                                                                                        "Position", "Distance"))]
                + [dict(voronoi_dimensions="2D", feature="F2", output="Distance", **f) for f in fractal[1:3]]
                + [dict(voronoi_dimensions="1D", feature="F1", output="W", normalize=True, Detail=2.5),
                   dict(voronoi_dimensions="4D", feature="SMOOTH_F1", output="Color", normalize=True, Detail=1.5),
                   dict(voronoi_dimensions="2D", feature="SMOOTH_F1", output="Position", Detail=2.0,
                        distance="CHEBYCHEV"),
                   dict(voronoi_dimensions="2D", distance="MINKOWSKI", Exponent=1.5, normalize=True, Detail=2.0),
                   dict(voronoi_dimensions="3D", feature="F2", normalize=True, Detail=0.5)]
                + [dict(feature="DISTANCE_TO_EDGE", voronoi_dimensions=d, **f)
                   for d, f in zip(("1D", "2D", "3D", "4D"), fractal)]
                + [dict(feature="DISTANCE_TO_EDGE", voronoi_dimensions="2D", normalize=True, Detail=3.0,
                        Roughness=0.0)])
    errors, _, _ = compare(bpy, tmp_path, settings, "fractal")
    _assert_agree(errors, settings)


def test_large_and_negative_coordinates(bpy, tmp_path):
    """Far from the origin (float32 holds a cell's inside coarsely there) and on both sides of it."""
    far = [(8.0, 20000.0), (8.0, -50000.0), (16.0, -3000.0), (4.0, 1000000.0)]
    rows = [("F1", "Color"), ("F2", "Position"), ("SMOOTH_F1", "Distance"), ("DISTANCE_TO_EDGE", "Distance")]
    settings = [dict(map=m, voronoi_dimensions=d, feature=f,
                     output="W" if (d, o) == ("1D", "Position") else o)
                for f, o in rows for m, d in zip(far, ("1D", "2D", "3D", "4D"))]
    errors, _, _ = compare(bpy, tmp_path, settings, "far")
    _assert_agree(errors, settings)


def test_ties_on_cell_boundaries(bpy, tmp_path):
    """Randomness 0 puts every feature point on a cell's corner, and these coordinates (eighths of a cell,
    z and many x halfway) sit where two or more points are equally near: the outputs that name a point
    (Color, Position) follow the first of the tied points in Cycles' order of cells, and must still agree.
    Cycles' own F1 and F2 distances count the ties (equal where the nearest two tie): 576 of the first 12
    tiles' 768 pixels, and none of them differs."""
    shown = [dict(voronoi_dimensions=d, distance=m, Randomness=0.0, Scale=1.0, map=(8.0, -3.25), output=o,
                  feature=f)
             for d, m, f, o in [("2D", "EUCLIDEAN", "F1", "Color"), ("3D", "EUCLIDEAN", "F1", "Color"),
                                ("4D", "EUCLIDEAN", "F1", "Position"), ("2D", "MANHATTAN", "F1", "Color"),
                                ("3D", "MANHATTAN", "F1", "Position"), ("4D", "MANHATTAN", "F1", "Color"),
                                ("2D", "CHEBYCHEV", "F1", "Position"), ("3D", "CHEBYCHEV", "F1", "Color"),
                                ("4D", "CHEBYCHEV", "F1", "W"), ("2D", "EUCLIDEAN", "F2", "Color"),
                                ("3D", "MANHATTAN", "F2", "Color"), ("4D", "CHEBYCHEV", "F2", "Position"),
                                ("1D", "EUCLIDEAN", "F1", "Color"), ("1D", "EUCLIDEAN", "F2", "W"),
                                ("3D", "MINKOWSKI", "F1", "Color"), ("2D", "EUCLIDEAN", "SMOOTH_F1", "Color")]]
    errors, _, _ = compare(bpy, tmp_path, shown, "ties")
    _assert_agree(errors, shown)
    # the ties: where F1's distance is F2's (the settings above with Distance shown, by Cycles)
    distances = {}
    for feature in ("F1", "F2"):
        scene = tiled(bpy, [dict(s, feature=feature, output="Distance") for s in shown])
        distances[feature] = node_grid.cycles(bpy, scene, tmp_path, f"ties_{feature}")[..., 0]
    tied = distances["F1"] == distances["F2"]
    counted = sum(int(_tile(tied[..., None], t).sum()) for t in range(12))
    assert counted > 500, f"only {counted} of the 768 pixels of the first 12 tiles sit on a tie"


def test_unlinked_vector_is_generated(bpy, tmp_path):
    """An unlinked Vector reads Generated coordinates (here the plane's own 0-1 square, z 0.5; its Object
    coordinates would differ). The pixels are not snapped, so the scale is small enough that the samples'
    spread within a pixel (both renderers sample near its centre) changes the values by less than 1e-5."""
    def build(nodes, links, vector):
        node = nodes.new("ShaderNodeTexVoronoi")
        node.inputs["Scale"].default_value = 0.02
        node.voronoi_dimensions = "3D"
        return node.outputs["Distance"]
    scene = node_grid.grid(bpy, build, size=16, low=LOW, span=SPAN)
    theirs = node_grid.cycles(bpy, scene, tmp_path)
    ours = node_grid.ours(bpy, scene, tmp_path)
    assert node_grid.relative_error(ours, theirs).max() < 1e-4
    tree = bpy.data.materials["Grid"].node_tree
    voronoi = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeTexVoronoi")
    coordinates = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeTexCoord")
    tree.links.new(coordinates.outputs["Object"], voronoi.inputs["Vector"])
    other = node_grid.cycles(bpy, scene, tmp_path, "object")
    # Object coordinates give values 0.2-0.4% away: twenty times what the comparison allows
    assert node_grid.relative_error(other, theirs).max() > 2e-3

