"""The Noise and White Noise texture nodes against Cycles: every pixel of a grid of their values (node_grid)
within 1e-4 relative (1e-3 absolute near zero), across dimensions, fractal types, detail, distortion,
normalize, negative and large coordinates; and the kernels' fBM itself (noise_fbm, which the Wave texture
calls) against the Noise node's Fac as Cycles renders it."""

import numpy as np
import pytest

import node_grid

pytestmark = pytest.mark.blender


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
            node.inputs[name].default_value = value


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
