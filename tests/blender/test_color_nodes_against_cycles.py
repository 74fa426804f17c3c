"""Colour nodes between an Image Texture and a shader's colour, against the colour Cycles gives the same
texels (its Diffuse Color pass, our Albedo pass, at the texels' centres)."""

import math

import numpy as np
import pytest

import blend
import make_samples

pytestmark = [pytest.mark.blender]

N = 4           # texels across the image
SIZE = 64       # pixels across the render: 16 per texel


def random_image(bpy, seed=3):
    image = bpy.data.images.new("Random", N, N, float_buffer=True)
    rgb = np.random.default_rng(seed).uniform(0.05, 0.95, (N, N, 3))
    image.pixels.foreach_set(np.concatenate([rgb, np.ones((N, N, 1))], axis=2).astype(np.float32).ravel())
    image.pack()
    return image


def chain_hsv_multiply_gamma(tree, color):
    hsv = tree.nodes.new("ShaderNodeHueSaturation")
    hsv.inputs["Hue"].default_value, hsv.inputs["Saturation"].default_value = 0.62, 1.4
    hsv.inputs["Value"].default_value = 0.9
    tree.links.new(color, hsv.inputs["Color"])
    mix = tree.nodes.new("ShaderNodeMix")
    mix.data_type, mix.blend_type = "RGBA", "MULTIPLY"
    mix.inputs["Factor"].default_value = 0.7
    mix.inputs[7].default_value = (0.9, 0.6, 0.3, 1.0)          # B, the colour one
    tree.links.new(hsv.outputs["Color"], mix.inputs[6])         # A
    gamma = tree.nodes.new("ShaderNodeGamma")
    gamma.inputs["Gamma"].default_value = 1.4
    tree.links.new(mix.outputs[2], gamma.inputs["Color"])
    bc = tree.nodes.new("ShaderNodeBrightContrast")
    bc.inputs["Bright"].default_value, bc.inputs["Contrast"].default_value = 0.05, 0.3
    tree.links.new(gamma.outputs["Color"], bc.inputs["Color"])
    return bc.outputs["Color"]


def chain_ramp_of_a_channel(tree, color):
    separate = tree.nodes.new("ShaderNodeSeparateColor")
    tree.links.new(color, separate.inputs["Color"])
    ramp = tree.nodes.new("ShaderNodeValToRGB")
    elements = ramp.color_ramp.elements
    elements[0].position, elements[0].color = 0.2, (0.1, 0.2, 0.8, 1.0)
    elements[1].position, elements[1].color = 0.8, (0.9, 0.8, 0.1, 1.0)
    middle = elements.new(0.5)
    middle.color = (0.8, 0.1, 0.1, 1.0)
    tree.links.new(separate.outputs["Green"], ramp.inputs["Fac"])
    invert = tree.nodes.new("ShaderNodeInvert")
    invert.inputs["Fac"].default_value = 0.6
    tree.links.new(ramp.outputs["Color"], invert.inputs["Color"])
    return invert.outputs["Color"]


def chain_channels_recombined(tree, color):
    """Blue and red swapped, green through Math (x 0.5 + 0.2) and a screen Mix with the original colour."""
    separate = tree.nodes.new("ShaderNodeSeparateColor")
    tree.links.new(color, separate.inputs["Color"])
    scale = tree.nodes.new("ShaderNodeMath")
    scale.operation = "MULTIPLY"
    scale.inputs[1].default_value = 0.5
    tree.links.new(separate.outputs["Green"], scale.inputs[0])
    shift = tree.nodes.new("ShaderNodeMath")
    shift.operation = "ADD"
    shift.inputs[1].default_value = 0.2
    tree.links.new(scale.outputs[0], shift.inputs[0])
    combine = tree.nodes.new("ShaderNodeCombineColor")
    tree.links.new(separate.outputs["Blue"], combine.inputs["Red"])
    tree.links.new(shift.outputs[0], combine.inputs["Green"])
    tree.links.new(separate.outputs["Red"], combine.inputs["Blue"])
    mix = tree.nodes.new("ShaderNodeMix")
    mix.data_type, mix.blend_type = "RGBA", "SCREEN"
    mix.inputs["Factor"].default_value = 0.4
    tree.links.new(combine.outputs["Color"], mix.inputs[6])
    tree.links.new(color, mix.inputs[7])
    return mix.outputs[2]


CHAINS = {"hsv, multiply, gamma, brightness": chain_hsv_multiply_gamma,
          "color ramp of a channel, inverted": chain_ramp_of_a_channel,
          "channels recombined, math, screen": chain_channels_recombined}


def textured_plane(bpy, chain):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    material = make_samples.textured_material("Chained", random_image(bpy), interpolation="Closest", socket=None)
    tree = material.node_tree
    tex = next(n for n in tree.nodes if n.type == "TEX_IMAGE")
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_DIFFUSE")
    tree.links.new(chain(tree, tex.outputs["Color"]), bsdf.inputs["Color"])
    plane = blend.add_plane(bpy, scene, size=2.0, material=material)
    make_samples.unit_square_uvs(plane)
    blend.add_camera(bpy, scene, location=(0.0, 0.0, 5.0), ortho_scale=2.0)
    blend.add_light(bpy, scene, "SUN", energy=2.0)
    make_samples.black_world(scene)
    blend.small_render(scene, SIZE, SIZE, samples=4)
    return scene


@pytest.mark.parametrize("name", list(CHAINS))
def test_a_colour_chain_gives_each_texel_the_colour_cycles_gives_it(bpy, tmp_path, name):
    from photon_engine.blender.export import scene_from_depsgraph
    scene = textured_plane(bpy, CHAINS[name])
    _, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert not warnings, warnings
    blend.use_cycles(scene, 4, seed=1)
    theirs = blend.render_passes(bpy, scene, tmp_path / "cycles.exr", "CYCLES")["Diffuse Color"][..., :3]
    ours = blend.render_passes(bpy, scene, tmp_path / "ours.exr")["Albedo"][..., :3]
    step = SIZE // N
    centres = (np.arange(N) * step + step // 2)[:, None] + np.arange(-3, 3)[None, :]
    rows, cols = np.ix_(centres.ravel(), centres.ravel())
    assert theirs[rows, cols].std() > 0.05          # the texels differ: the comparison can fail
    np.testing.assert_allclose(ours[rows, cols], theirs[rows, cols], atol=2e-3)


def test_a_node_the_chain_cannot_evaluate_is_named_and_baked_or_the_socket_value_used(bpy):
    from photon_engine.blender.export import scene_from_depsgraph

    def with_noise(tree, color):
        # a node the shader programs do not compute either (a Wireframe), so that the chain is baked
        noise = tree.nodes.new("ShaderNodeWireframe")
        mix = tree.nodes.new("ShaderNodeMix")
        mix.data_type = "RGBA"
        tree.links.new(color, mix.inputs[6])
        tree.links.new(noise.outputs["Fac"], mix.inputs[7])
        return mix.outputs[2]

    scene = textured_plane(bpy, with_noise)
    # with baking off, the socket's value, named
    scene.photon_map.bake_resolution = 0
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert any("'Chained'" in w and "Wireframe" in w and "socket's own value" in w for w in warnings), warnings
    assert len(built.textures) == 0
    # with it on, Cycles bakes the whole chain (image and noise) into one image of its own
    scene.photon_map.bake_resolution = 64
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert any("'Chained'" in w and "Wireframe" in w and "baked it into a 64 x 64" in w for w in warnings)
    assert len(built.textures) == 1 and tuple(built.textures.info[0][1:3]) == (64, 64)
