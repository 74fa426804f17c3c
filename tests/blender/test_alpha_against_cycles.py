"""Alpha as Blender gives it (Principled's Alpha from an image's alpha channel, a Mix Shader with a Transparent
BSDF), read from the node tree and rendered against Cycles."""

import math

import numpy as np
import pytest

import blend
import make_samples
from test_against_cycles import assert_direct_matches

pytestmark = [pytest.mark.blender]


def leaf_image(bpy):
    """An 8-bit RGBA image of 4 x 4 texels, packed: a green and yellow checker whose alpha is 1 on the
    green texels and 0 on the yellow ones, but for one yellow texel at alpha 1."""
    image = bpy.data.images.new("Leaf", 4, 4, alpha=True)
    i, j = np.meshgrid(np.arange(4), np.arange(4))
    green = (i + j) % 2 == 0
    rgba = np.zeros((4, 4, 4), np.float32)
    rgba[green] = (0.2, 0.6, 0.1, 1.0)
    rgba[~green] = (0.8, 0.7, 0.1, 0.0)
    rgba[0, 1, 3] = 1.0
    image.pixels.foreach_set(rgba.ravel())
    image.pack()
    return image


def leaf_over_floor(bpy, build):
    """A 2 m leaf of the material build(bpy) makes (UVs across it) 1 m above a grey floor, a sun leaning 25 degrees, seen from
    above at 40 degrees."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    blend.add_plane(bpy, scene, size=8.0, material=make_samples.diffuse_material("Grey", (0.6, 0.6, 0.6)))
    leaf = blend.add_plane(bpy, scene, name="Leaf", size=2.0, material=build(bpy), location=(0.0, 0.0, 1.0))
    make_samples.unit_square_uvs(leaf)
    blend.add_camera(bpy, scene, location=(0.0, -3.2, 4.6), rotation=(math.radians(35.0), 0.0, 0.0), lens=40.0)
    blend.add_light(bpy, scene, "SUN", location=(0.0, 0.0, 5.0), rotation=(math.radians(25.0), 0.0, 0.0),
                    energy=3.0, angle=0.0)
    make_samples.black_world(scene)
    blend.small_render(scene, 96, 96)
    return scene


def principled_leaf(bpy):
    material = make_samples.textured_material("Leaf", leaf_image(bpy), "ShaderNodeBsdfPrincipled", "Base Color",
                                              interpolation="Closest")
    tree = material.node_tree
    tex = next(n for n in tree.nodes if n.type == "TEX_IMAGE")
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Roughness"].default_value = 1.0
    tree.links.new(tex.outputs["Alpha"], bsdf.inputs["Alpha"])
    return material


def test_an_images_alpha_on_principled_alpha_cuts_holes_that_cycles_sees_through(bpy, tmp_path):
    """Principled's Alpha from the image's alpha channel: the floor seen through the holes, lit through them,
    and the leaf's shadow with holes, per block as Cycles' direct light (assert_direct_matches)."""
    from photon_engine.blender.export import scene_from_depsgraph
    from photon_engine.core import validate
    scene = leaf_over_floor(bpy, principled_leaf)
    built, warnings = validate(scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())[0])
    leaf = list(built.materials.names).index("Leaf")
    assert built.materials.alpha_texture[leaf] >= 0 and built.materials.cut_out[leaf]
    alpha = built.textures.pixels(built.materials.alpha_texture[leaf])[..., 0]
    assert sorted(np.unique(alpha).tolist()) == [0.0, 1.0] and alpha.sum() == 9
    assert_direct_matches(bpy, scene, tmp_path, our_samples=32, cycles_samples=64)


def test_a_mix_shader_with_a_clear_transparent_bsdf_is_alpha(bpy):
    """Mix Shader (Transparent BSDF, Diffuse) is alpha = the factor; with the shaders the other way round,
    1 - factor; from a texture on the factor, its luminance (inverted likewise); a tinted Transparent BSDF
    stays a straight-through transmission."""
    from photon_engine.blender.export import scene_from_depsgraph
    from photon_engine.core import validate

    def read(order, factor, tint=1.0, textured=False):
        return read_in(lambda bpy: cut_material(order, factor, tint, textured))

    def cut_material(order, factor, tint, textured):
        material = make_samples.node_material("Cut", "ShaderNodeMixShader")
        tree = material.node_tree
        mix = next(n for n in tree.nodes if n.type == "MIX_SHADER")
        clear = tree.nodes.new("ShaderNodeBsdfTransparent")
        clear.inputs["Color"].default_value = (tint, tint, tint, 1.0)
        diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
        shaders = (clear, diffuse) if order == "clear first" else (diffuse, clear)
        tree.links.new(shaders[0].outputs[0], mix.inputs[1])
        tree.links.new(shaders[1].outputs[0], mix.inputs[2])
        mix.inputs[0].default_value = factor
        if textured:
            image = bpy.data.images.new("Mask", 2, 1, float_buffer=True)
            image.pixels.foreach_set(np.array([0.25, 0.25, 0.25, 1.0, 1.0, 1.0, 1.0, 1.0], np.float32))
            tex = tree.nodes.new("ShaderNodeTexImage")
            tex.image = image
            tree.links.new(tex.outputs["Color"], mix.inputs[0])
        return material

    def read_in(build):
        leaf_over_floor(bpy, build)
        built, warnings = validate(scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())[0])
        m = list(built.materials.names).index("Cut")
        texture = built.materials.alpha_texture[m]
        mask = built.textures.pixels(texture)[0, :, 0] if texture >= 0 else None
        return float(built.materials.alpha[m]), mask, built.materials.transmission[m], warnings

    alpha, mask, transmission, _ = read("clear first", 0.3)
    assert alpha == pytest.approx(0.3) and mask is None and not transmission.any()
    alpha, mask, _, _ = read("clear second", 0.3)
    assert alpha == pytest.approx(0.7) and mask is None
    alpha, mask, _, _ = read("clear first", 0.3, textured=True)
    assert alpha == 1.0 and mask == pytest.approx([0.25, 1.0])
    alpha, mask, _, _ = read("clear second", 0.3, textured=True)
    assert alpha == 1.0 and mask == pytest.approx([0.75, 0.0])
    alpha, mask, transmission, _ = read("clear first", 0.3, tint=0.5)
    assert alpha == 1.0 and transmission.max() > 0.0
