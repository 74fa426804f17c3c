"""The Noise and White Noise texture nodes against Cycles: every pixel of a grid of their values (node_grid)
within 1e-4 relative (1e-3 absolute near zero), across dimensions, fractal types, detail, distortion,
normalize, negative and large coordinates; and the kernels' fBM itself (noise_fbm, which the Wave texture
calls) against the Noise node's Fac as Cycles renders it."""

import numpy as np
import pytest

import node_grid

pytestmark = pytest.mark.blender


def _skip_where_cycles_noise_differs(bpy):
    """Programs compute the Noise texture as Cycles does from Blender 5.1 on. An older Blender's Cycles
    differs where these tests look (more octaves, distortion, far from the origin), and the export names the
    node in a warning (test_programs_against_cycles.py, test_a_node_whose_cycles_changed_is_named_...)."""
    if bpy.app.version < (5, 1, 0):
        pytest.skip(f"Blender {bpy.app.version_string}'s Cycles computes this Noise otherwise (named in a warning)")


def _f32(x):
    return float(np.float32(x))


def _noise_node(nodes, links, vector, **settings):
    node = nodes.new("ShaderNodeTexNoise")
    if vector is not None:
        links.new(vector, node.inputs["Vector"])
    _set(node, **settings)
    return node


def _set(node, **settings):
    """A node's properties (noise_type, normalize, ...) and its inputs' values (Scale, Detail, ...)."""
    for name, value in settings.items():
        if name in node.bl_rna.properties:
            setattr(node, name, value)
        else:
            # by identifier: a socket the node's dimensions or type leave out is not found by name
            next(s for s in node.inputs if s.identifier == name).default_value = value


def _node(bpy, idname):
    tree = bpy.data.materials["Grid"].node_tree
    return next(n for n in tree.nodes if n.bl_idname == idname)


def test_noise_fbm_gives_cycles_fbm_as_the_noise_node_fac_shows_it(bpy, tmp_path):
    from photon_engine.core.surfaces import nodes_noise as nn
    scene = node_grid.grid(bpy, lambda nodes, links, vector: _noise_node(
        nodes, links, vector, noise_dimensions="3D", noise_type="FBM").outputs["Fac"],
        size=16, low=(-1.25, 0.5), span=2.0, z=0.375)
    cells = node_grid.cells(bpy, scene, tmp_path)
    node = _node(bpy, "ShaderNodeTexNoise")
    for scale, detail, roughness, lacunarity, normalize in ((3.7, 3.5, 0.6, 2.3, True), (2.0, 0.0, 0.5, 2.0, True),
                                                            (1.3, 6.25, 0.8, 1.7, False)):
        _set(node, Scale=scale, Detail=detail, Roughness=roughness, Lacunarity=lacunarity, normalize=normalize)
        theirs = node_grid.cycles(bpy, scene, tmp_path)[..., 0]
        s = _f32(scale)
        ours = np.array([[nn.noise_fbm(3, _f32(_f32(x) * s), _f32(_f32(y) * s), _f32(_f32(z) * s), 0.0,
                                       _f32(detail), _f32(roughness), _f32(lacunarity), normalize)
                          for x, y, z in row] for row in cells])
        error = node_grid.relative_error(ours[..., None], theirs[..., None])
        assert error.max() < 1e-4, (scale, detail, normalize, error.max())


def _texture_grid(bpy, idname, value, color, low, span=1.0, z=0.375, size=16, linked=True):
    """A grid of a texture node (vector: the cell's coordinate, or unlinked; W: 3x + y of it, exact in
    float32) showing (value output, colour output's green, its blue): both outputs in one image."""
    def build(nodes, links, vector):
        node = nodes.new(idname)
        node.noise_dimensions = "4D"                # every input available to link
        if linked:
            links.new(vector, node.inputs["Vector"])
        axes = nodes.new("ShaderNodeSeparateXYZ")
        links.new(vector, axes.inputs["Vector"])
        w = nodes.new("ShaderNodeMath")
        w.operation = "MULTIPLY_ADD"
        links.new(axes.outputs["X"], w.inputs[0])
        w.inputs[1].default_value = 3.0
        links.new(axes.outputs["Y"], w.inputs[2])
        links.new(w.outputs[0], node.inputs["W"])
        channels = nodes.new("ShaderNodeSeparateXYZ")
        links.new(node.outputs[color], channels.inputs["Vector"])
        shown = nodes.new("ShaderNodeCombineXYZ")
        links.new(node.outputs[value], shown.inputs["X"])
        links.new(channels.outputs["Y"], shown.inputs["Y"])
        links.new(channels.outputs["Z"], shown.inputs["Z"])
        return shown.outputs["Vector"]
    return node_grid.grid(bpy, build, size=size, low=low, span=span, z=z)


def _against_cycles(bpy, tmp_path, idname, settings, floor=1e-3):
    """Each settings' grid as Photon Map and Cycles render it: the largest relative error per setting
    (relative to the larger of Cycles' value and floor)."""
    node = _node(bpy, idname)
    errors = []
    for setting in settings:
        _set(node, **setting)
        theirs = node_grid.cycles(bpy, bpy.context.scene, tmp_path)
        ours = node_grid.ours(bpy, bpy.context.scene, tmp_path)
        assert np.ptp(theirs[..., 0]) > 1e-3, setting           # a grid that shows the texture, not a constant
        errors.append((node_grid.relative_error(ours, theirs, floor).max(), setting))
    return errors


def _assert_within(errors, limit=1e-4):
    """Every setting's largest relative error under limit (the message lists each setting's)."""
    listed = "\n".join(f"{float(e):.3g} {setting}" for e, setting in errors)
    assert max(e for e, _ in errors) < limit, listed


def test_white_noise_in_every_dimension_gives_cycles_values_and_colors(bpy, tmp_path):
    _texture_grid(bpy, "ShaderNodeTexWhiteNoise", "Value", "Color", low=(-0.5, 0.25), z=-0.625)
    settings = [dict(noise_dimensions=d) for d in ("1D", "2D", "3D", "4D")]
    errors = _against_cycles(bpy, tmp_path, "ShaderNodeTexWhiteNoise", settings)
    _assert_within(errors)


def _noise_settings(dims, kind, detail, roughness=0.5, lacunarity=2.0, distortion=0.0, normalize=True,
                    offset=0.0, gain=1.0, scale=5.0):
    return dict(noise_dimensions=dims, noise_type=kind, normalize=normalize, Detail=detail, Roughness=roughness,
                Lacunarity=lacunarity, Distortion=distortion, Offset=offset, Gain=gain, Scale=scale)


def test_noise_fbm_in_every_dimension_with_detail_distortion_and_normalize(bpy, tmp_path):
    _skip_where_cycles_noise_differs(bpy)
    _texture_grid(bpy, "ShaderNodeTexNoise", "Fac", "Color", low=(-0.75, 0.25))
    settings = [_noise_settings("1D", "FBM", 0.0, scale=2.5),
                _noise_settings("2D", "FBM", 2.5, distortion=0.7, normalize=False),
                _noise_settings("3D", "FBM", 15.0, roughness=0.7, lacunarity=2.1, scale=3.0),
                _noise_settings("4D", "FBM", 1.3, distortion=1.5, scale=1.7)]
    errors = _against_cycles(bpy, tmp_path, "ShaderNodeTexNoise", settings)
    _assert_within(errors)
    # Strong distortion: Cycles' float32 noise moves the point by a float32 step more or less than ours now
    # and then (measured: Fac 1e-6 apart at values near 0.01, and 2.7e-5 in a colour channel whose offset
    # then rounds the other way), so this one is held in absolute terms.
    strong = [_noise_settings("3D", "FBM", 4.6, roughness=0.55, distortion=-2.0, normalize=False)]
    _assert_within(_against_cycles(bpy, tmp_path, "ShaderNodeTexNoise", strong, floor=1.0))


def test_noise_fractal_types_give_cycles_values(bpy, tmp_path):
    _skip_where_cycles_noise_differs(bpy)
    _texture_grid(bpy, "ShaderNodeTexNoise", "Fac", "Color", low=(-7.5, -3.25), span=2.0)
    settings = [_noise_settings("3D", "MULTIFRACTAL", 3.5, roughness=0.6, lacunarity=2.2, scale=1.5),
                _noise_settings("2D", "MULTIFRACTAL", 2.0, roughness=0.3, distortion=0.4, scale=1.5),
                _noise_settings("3D", "HYBRID_MULTIFRACTAL", 4.25, offset=0.8, gain=1.2, scale=1.5),
                _noise_settings("4D", "HYBRID_MULTIFRACTAL", 2.5, roughness=0.7, offset=0.3, gain=3.0, scale=1.5),
                _noise_settings("3D", "RIDGED_MULTIFRACTAL", 3.0, offset=1.0, gain=2.0, scale=1.5),
                _noise_settings("1D", "RIDGED_MULTIFRACTAL", 5.5, roughness=0.4, offset=0.9, gain=1.5, scale=1.5),
                _noise_settings("3D", "HETERO_TERRAIN", 2.75, offset=0.4, scale=1.5),
                _noise_settings("2D", "HETERO_TERRAIN", 1.5, roughness=0.8, lacunarity=1.8, offset=1.1,
                                distortion=0.3, scale=1.5)]
    errors = _against_cycles(bpy, tmp_path, "ShaderNodeTexNoise", settings)
    _assert_within(errors)


def test_noise_far_from_the_origin_where_cycles_wraps_and_corrects_its_coordinates(bpy, tmp_path):
    _skip_where_cycles_noise_differs(bpy)
    # cells at x 1200..1201: scale 80 puts them near 10^5 (the wrap), 1000 past 10^6 (the half-cell shift)
    _texture_grid(bpy, "ShaderNodeTexNoise", "Fac", "Color", low=(1200.0, -1536.5), z=-2048.25)
    settings = [_noise_settings("3D", "FBM", 2.5, scale=80.0), _noise_settings("2D", "FBM", 1.0, scale=1000.0),
                _noise_settings("4D", "FBM", 0.5, distortion=0.8, scale=3.0),
                _noise_settings("1D", "FBM", 3.0, scale=1000.0, normalize=False)]
    errors = _against_cycles(bpy, tmp_path, "ShaderNodeTexNoise", settings)
    _assert_within(errors)


def test_unlinked_texture_vectors_read_generated_coordinates_and_white_noise_its_own_value(bpy, tmp_path):
    # Unlinked, the coordinate is where in its pixel a sample lands (0.005 px apart in the two engines):
    # a low frequency keeps that below 1e-4, while Object coordinates (0.5 off in x and z) would be far off.
    _texture_grid(bpy, "ShaderNodeTexNoise", "Fac", "Color", low=(-0.5, 0.25), linked=False)
    errors = _against_cycles(bpy, tmp_path, "ShaderNodeTexNoise", [_noise_settings("3D", "FBM", 0.0, scale=0.02)])
    _assert_within(errors)
    # White Noise's W still varies (linked); its unlinked Vector is (0, 0, 0), not the surface's coordinates
    _texture_grid(bpy, "ShaderNodeTexWhiteNoise", "Value", "Color", low=(-0.5, 0.25), linked=False)
    errors = _against_cycles(bpy, tmp_path, "ShaderNodeTexWhiteNoise", [dict(noise_dimensions="4D")])
    _assert_within(errors)


def test_a_noise_node_with_a_texture_mapping_of_its_own_is_refused_by_name(bpy, empty_blend):
    from photon_engine.blender.graph.compiler import Unsupported, compile_socket
    material = bpy.data.materials.new("Mapped")
    if material.node_tree is None:
        material.use_nodes = True
    nodes = material.node_tree.nodes
    nodes.clear()
    node = nodes.new("ShaderNodeTexNoise")
    emission = nodes.new("ShaderNodeEmission")
    material.node_tree.links.new(node.outputs["Fac"], emission.inputs["Color"])
    assert len(compile_socket(emission.inputs["Color"], material.name, []).words) > 4
    node.texture_mapping.scale[0] = 2.0
    with pytest.raises(Unsupported, match=f"'{node.name}'.*Texture Mapping"):
        compile_socket(emission.inputs["Color"], material.name, [])
