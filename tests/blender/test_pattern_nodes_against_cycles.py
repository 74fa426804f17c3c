"""The pattern textures (Checker, Gradient, Magic, Brick, Wave, Gabor) in shader programs against Cycles: each
node's outputs on a grid of coordinates (node_grid), every pixel within 1e-4 of Cycles' value (relative, above
relative_error's floor), for each of the node's options; an unlinked Vector input reads Generated
coordinates.

The grids' cells are 1/32 of a power of two wide and start on multiples of it, so that the snapped
coordinates are the same numbers in float32 (Cycles) and float64 (Photon Map's Math nodes): the textures
are then compared on the same inputs, not on inputs a rounding apart (which the magic texture's and the
Gabor texture's steep slopes would turn into differences of 1e-5)."""

import pytest

import node_grid

pytestmark = [pytest.mark.blender, pytest.mark.slow]

TOLERANCE = 1e-4


def _set(node, settings):
    """Sets a node's properties, or its inputs' values where a name is an input's (or its identifier)."""
    for name, value in settings.items():
        socket = next((s for s in node.inputs if s.identifier == name), None) or node.inputs.get(name)
        if socket is not None:
            socket.default_value = value
        else:
            setattr(node, name, value)


def _textures(idname, outputs, count=1, linked=True, **settings):
    """A build function for node_grid.grid: `count` texture nodes `idname` (named Texture0, Texture1, ...)
    fed the grid's coordinate (unless linked is False), their outputs (a list of (node, output) pairs) shown
    as the red, green and blue of a Combine XYZ, or one colour output alone."""
    def build(nodes, links, vector):
        made = []
        for i in range(count):
            node = nodes.new(idname)
            node.name = f"Texture{i}"
            if linked:
                links.new(vector, node.inputs["Vector"])
            _set(node, settings)
            made.append(node)
        if len(outputs) == 1:
            k, name = outputs[0]
            return made[k].outputs[name]
        combine = nodes.new("ShaderNodeCombineXYZ")
        for channel, (k, name) in enumerate(outputs):
            links.new(made[k].outputs[name], combine.inputs[channel])
        return combine.outputs[0]
    return build


def _node(bpy, k=0):
    return bpy.data.materials["Grid"].node_tree.nodes[f"Texture{k}"]


def _compare(bpy, scene, tmp_path, cases, label):
    """Renders the grid in both engines with each case's settings ({texture index: settings}, applied on
    top of the previous case's): {case: (largest relative error, the range of Cycles' values)}."""
    worst = {}
    for i, case in enumerate(cases):
        for k, settings in case.items():
            _set(_node(bpy, k), settings)
        theirs = node_grid.cycles(bpy, scene, tmp_path, f"{label}-cycles{i}")
        ours = node_grid.ours(bpy, scene, tmp_path, f"{label}-ours{i}")
        worst[f"{label} {case}"] = (float(node_grid.relative_error(ours, theirs).max()),
                                    float((theirs.max(axis=(0, 1)) - theirs.min(axis=(0, 1))).min()))
    return worst


def _assert_close(worst):
    bad = {k: v[0] for k, v in worst.items() if not v[0] < TOLERANCE}
    assert not bad, f"cases beyond {TOLERANCE} relative of Cycles: {bad}"
    # a channel that shows one value across the grid would test nothing
    flat = [k for k, v in worst.items() if v[1] == 0.0]
    assert not flat, f"cases with a channel that is one value over the whole grid: {flat}"


def test_checker_colour_and_factor(bpy, tmp_path):
    build = _textures("ShaderNodeTexChecker", [(0, "Color")], Color1=(0.9, 0.2, 0.1, 1.0),
                      Color2=(0.1, 0.3, 0.7, 1.0))
    scene = node_grid.grid(bpy, build, size=32, low=(-0.75, -0.375), span=1.0, z=0.375)
    worst = _compare(bpy, scene, tmp_path, [{0: {"Scale": 5.0}}, {0: {"Scale": 2.7}}], "colour")
    tree = bpy.data.materials["Grid"].node_tree
    emission = next(n for n in tree.nodes if n.type == "EMISSION")
    tree.links.new(_node(bpy).outputs["Fac"], emission.inputs["Color"])
    worst.update(_compare(bpy, scene, tmp_path, [{0: {"Scale": 3.3}}], "fac"))
    _assert_close(worst)


def test_checker_without_a_vector_reads_generated_coordinates(bpy, tmp_path):
    """The plane spans (-0.75, -0.375) to (1.25, 1.625): its Generated coordinates are (object - low) / 2,
    not its Object coordinates, and the checker's cells (no pixel centre near an edge) show which."""
    build = _textures("ShaderNodeTexChecker", [(0, "Fac")], linked=False, Scale=5.0)
    scene = node_grid.grid(bpy, build, size=32, low=(-0.75, -0.375), span=2.0, z=0.0)
    theirs = node_grid.cycles(bpy, scene, tmp_path, "generated-cycles")
    ours = node_grid.ours(bpy, scene, tmp_path, "generated-ours")
    assert node_grid.relative_error(ours, theirs).max() < TOLERANCE
    # the same checker on Object coordinates is another image: the comparison above can tell them apart
    tree = bpy.data.materials["Grid"].node_tree
    coordinates = tree.nodes.new("ShaderNodeTexCoord")
    tree.links.new(coordinates.outputs["Object"], _node(bpy).inputs["Vector"])
    on_object = node_grid.cycles(bpy, scene, tmp_path, "object-cycles")
    assert (node_grid.relative_error(on_object, theirs) > 0.5).mean() > 0.2


def test_gradient_every_type(bpy, tmp_path):
    build = _textures("ShaderNodeTexGradient", [(0, "Fac"), (1, "Fac"), (2, "Fac")], count=3)
    scene = node_grid.grid(bpy, build, size=32, low=(-1.25, -1.0), span=2.0, z=0.25)
    cases = [{0: {"gradient_type": "LINEAR"}, 1: {"gradient_type": "QUADRATIC"}, 2: {"gradient_type": "EASING"}},
             {0: {"gradient_type": "DIAGONAL"}, 1: {"gradient_type": "SPHERICAL"},
              2: {"gradient_type": "QUADRATIC_SPHERE"}},
             {0: {"gradient_type": "RADIAL"}}]
    worst = _compare(bpy, scene, tmp_path, cases, "fac")
    _assert_close(worst)


def test_gradient_colour_output(bpy, tmp_path):
    build = _textures("ShaderNodeTexGradient", [(0, "Color")], gradient_type="RADIAL")
    scene = node_grid.grid(bpy, build, size=16, low=(-1.0, -1.0), span=2.0, z=0.25)
    _assert_close(_compare(bpy, scene, tmp_path, [{}], "colour"))


def test_magic_depths_and_distortions(bpy, tmp_path):
    build = _textures("ShaderNodeTexMagic", [(0, "Color")])
    scene = node_grid.grid(bpy, build, size=32, low=(-0.5, 0.25), span=2.0, z=0.4375)
    cases = [{0: {"turbulence_depth": 0, "Distortion": 1.0}}, {0: {"turbulence_depth": 2, "Scale": 3.1}},
             {0: {"turbulence_depth": 5, "Distortion": 2.3}}, {0: {"turbulence_depth": 10, "Distortion": 0.7}},
             {0: {"turbulence_depth": 0, "Distortion": 0.0, "Scale": 6.0}}]
    worst = _compare(bpy, scene, tmp_path, cases, "colour")
    _assert_close(worst)


def test_magic_factor(bpy, tmp_path):
    build = _textures("ShaderNodeTexMagic", [(0, "Fac")], turbulence_depth=4, Distortion=1.6)
    scene = node_grid.grid(bpy, build, size=16, low=(-0.5, 0.25), span=2.0, z=0.4375)
    _assert_close(_compare(bpy, scene, tmp_path, [{}], "fac"))


def test_brick_every_setting(bpy, tmp_path):
    build = _textures("ShaderNodeTexBrick", [(0, "Color")], Color1=(0.8, 0.3, 0.1, 1.0),
                      Color2=(0.2, 0.6, 0.3, 1.0), Mortar=(0.05, 0.1, 0.9, 1.0))
    scene = node_grid.grid(bpy, build, size=32, low=(-0.5, -0.375), span=1.0, z=0.25)
    cases = [{0: {"Scale": 5.0}},
             {0: {"offset": 0.3, "offset_frequency": 3, "Mortar Size": 0.05, "Mortar Smooth": 0.4}},
             {0: {"squash": 0.6, "squash_frequency": 2, "Bias": 0.3, "Mortar Smooth": 0.0}},
             {0: {"Brick Width": 0.37, "Row Height": 0.19, "Bias": -0.4, "Mortar Size": 0.03,
                  "Mortar Smooth": 0.8}},
             {0: {"Scale": 2.2, "offset": 0.8, "squash": 1.7, "squash_frequency": 3, "offset_frequency": 1}}]
    worst = _compare(bpy, scene, tmp_path, cases, "colour")
    tree = bpy.data.materials["Grid"].node_tree
    emission = next(n for n in tree.nodes if n.type == "EMISSION")
    tree.links.new(_node(bpy).outputs["Fac"], emission.inputs["Color"])
    worst.update(_compare(bpy, scene, tmp_path, [{0: {"Mortar Size": 0.08, "Mortar Smooth": 0.5}}], "fac"))
    _assert_close(worst)


def _waves(nodes, links, vector):
    """Three Wave textures on the grid's (x, y, x + y) (so that every direction varies over the grid), their
    factors as red, green and blue."""
    separate = nodes.new("ShaderNodeSeparateXYZ")
    links.new(vector, separate.inputs[0])
    diagonal = nodes.new("ShaderNodeMath")
    diagonal.operation = "ADD"
    links.new(separate.outputs[0], diagonal.inputs[0])
    links.new(separate.outputs[1], diagonal.inputs[1])
    leaning = nodes.new("ShaderNodeCombineXYZ")
    for i, socket in enumerate((separate.outputs[0], separate.outputs[1], diagonal.outputs[0])):
        links.new(socket, leaning.inputs[i])
    combine = nodes.new("ShaderNodeCombineXYZ")
    for i in range(3):
        node = nodes.new("ShaderNodeTexWave")
        node.name = f"Texture{i}"
        links.new(leaning.outputs[0], node.inputs["Vector"])
        links.new(node.outputs["Fac"], combine.inputs[i])
    return combine.outputs[0]


def _wave(kind, direction, profile, **inputs):
    key = "bands_direction" if kind == "BANDS" else "rings_direction"
    return {"wave_type": kind, key: direction, "wave_profile": profile, "Distortion": 0.0, **inputs}


def test_wave_every_direction_and_profile(bpy, tmp_path):
    scene = node_grid.grid(bpy, _waves, size=32, low=(-0.5, -0.25), span=1.0, z=0.0)
    cases = [{0: _wave("BANDS", "X", "SIN"), 1: _wave("BANDS", "Y", "SAW"), 2: _wave("BANDS", "Z", "TRI")},
             {0: _wave("BANDS", "DIAGONAL", "SIN", **{"Phase Offset": 1.3}), 1: _wave("RINGS", "X", "SAW"),
              2: _wave("RINGS", "Y", "TRI", Scale=2.6)},
             {0: _wave("RINGS", "Z", "SIN"), 1: _wave("RINGS", "SPHERICAL", "SAW", Scale=2.1),
              2: _wave("BANDS", "DIAGONAL", "TRI", **{"Phase Offset": -4.2})}]
    _assert_close(_compare(bpy, scene, tmp_path, cases, "fac"))


def test_wave_distortion_and_detail(bpy, tmp_path):
    scene = node_grid.grid(bpy, _waves, size=32, low=(-0.5, -0.25), span=1.0, z=0.0)
    cases = [{0: _wave("BANDS", "X", "SIN", Distortion=2.5),
              1: _wave("RINGS", "SPHERICAL", "SIN", Distortion=4.0, Detail=3.6, **{"Detail Scale": 1.7,
                                                                                    "Detail Roughness": 0.7}),
              2: _wave("BANDS", "Y", "TRI", Distortion=1.2, Detail=0.0, **{"Detail Scale": 3.3,
                                                                            "Detail Roughness": 0.3})},
             {0: _wave("RINGS", "X", "TRI", Distortion=-1.7, Detail=6.0, **{"Phase Offset": 0.4}),
              1: _wave("BANDS", "DIAGONAL", "SIN", Distortion=0.8, Detail=15.0, **{"Detail Roughness": 1.0})}]
    _assert_close(_compare(bpy, scene, tmp_path, cases, "fac"))


@pytest.mark.xfail(strict=True, reason="measured 3.4e-4 relative at a pixel where the saw is 8e-4: the "
                   "distortion's fBM (nodes_noise.noise_fbm) differs from Cycles' by about 3e-7 there, which a "
                   "distortion of 3 and the saw's value near 0 make more than 1e-4")
def test_wave_saw_distorted_near_zero(bpy, tmp_path):
    scene = node_grid.grid(bpy, _waves, size=32, low=(-0.5, -0.25), span=1.0, z=0.0)
    cases = [{0: _wave("BANDS", "Z", "SAW", Distortion=3.0, Detail=1.5)}]
    _assert_close(_compare(bpy, scene, tmp_path, cases, "fac"))


def test_wave_colour_output(bpy, tmp_path):
    build = _textures("ShaderNodeTexWave", [(0, "Color")], wave_type="RINGS", Distortion=1.5)
    scene = node_grid.grid(bpy, build, size=16, low=(-0.5, -0.25), span=1.0, z=0.25)
    _assert_close(_compare(bpy, scene, tmp_path, [{}], "colour"))


def test_gabor_value_phase_and_intensity(bpy, tmp_path):
    if bpy.app.version < (4, 3, 0):
        pytest.skip("the Gabor Texture node is Blender 4.3's")
    build = _textures("ShaderNodeTexGabor", [(0, "Value"), (0, "Phase"), (0, "Intensity")])
    scene = node_grid.grid(bpy, build, size=32, low=(-0.5, 0.25), span=2.0, z=0.4375)
    cases = [{0: {"gabor_type": "2D"}}, {0: {"gabor_type": "3D"}},
             {0: {"gabor_type": "2D", "Anisotropy": 0.3, "Orientation 2D": 1.3, "Frequency": 3.1}},
             {0: {"gabor_type": "3D", "Orientation 3D": (0.3, -0.8, 0.5), "Scale": 3.7}}]
    _assert_close(_compare(bpy, scene, tmp_path, cases, "outputs"))


def test_a_texture_mapping_is_refused_with_the_node_named(bpy):
    from photon_engine.blender.graph.compiler import Unsupported, compile_socket
    build = _textures("ShaderNodeTexChecker", [(0, "Color")])
    node_grid.grid(bpy, build, size=4)
    node = _node(bpy)
    node.texture_mapping.scale[0] = 2.0
    emission = next(n for n in bpy.data.materials["Grid"].node_tree.nodes if n.type == "EMISSION")
    with pytest.raises(Unsupported, match="Checker Texture node \\('Texture0'\\) with a Texture Mapping"):
        compile_socket(emission.inputs["Color"], "Grid", [])
