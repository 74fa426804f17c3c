"""An Image Texture on an Emission shader's Color, as Cycles renders it: the glowing surface seen, and the
light it sends onto a floor."""

import math

import numpy as np
import pytest

import blend
import make_samples
from test_against_cycles import assert_direct_matches

pytestmark = [pytest.mark.blender]


def screen_over_floor(bpy):
    """A 1.6 x 0.9 m screen 1.2 m above a grey floor, leaning 30 degrees towards the camera, glowing with a
    float image of 4 x 2 coloured texels (Closest) at Strength 3; nothing else lights the scene."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    blend.add_plane(bpy, scene, size=6.0, material=make_samples.diffuse_material("Grey", (0.6, 0.6, 0.6)))
    image = bpy.data.images.new("Picture", 4, 2, float_buffer=True)
    colours = np.array([[(1.0, 0.2, 0.1), (0.1, 1.0, 0.2), (0.2, 0.1, 1.0), (1.0, 1.0, 1.0)],
                        [(0.0, 0.0, 0.0), (1.0, 0.8, 0.1), (0.1, 0.8, 1.0), (0.5, 0.5, 0.5)]], np.float32)
    image.pixels.foreach_set(np.concatenate([colours, np.ones((2, 4, 1), np.float32)], axis=-1).ravel())
    image.pack()
    material = make_samples.textured_material("Screen", image, "ShaderNodeEmission", "Color",
                                              interpolation="Closest")
    next(n for n in material.node_tree.nodes if n.type == "EMISSION").inputs["Strength"].default_value = 3.0
    screen = blend.add_plane(bpy, scene, name="Screen", size=1.0, material=material, location=(0.0, 0.0, 1.2))
    screen.scale = (1.6, 0.9, 1.0)
    screen.rotation_euler = (math.radians(-120.0), 0.0, 0.0)     # its front towards the camera and the floor
    make_samples.unit_square_uvs(screen)
    blend.add_camera(bpy, scene, location=(0.0, -3.6, 2.4), rotation=(math.radians(68.0), 0.0, 0.0), lens=32.0)
    make_samples.black_world(scene)
    blend.small_render(scene, 128, 128)
    return scene


def test_an_image_on_emission_color_glows_and_lights_the_floor_as_in_cycles(bpy, tmp_path):
    """The screen seen (Emission against Cycles' Emission pass: per texel's pixels, within 0.5%) and the
    floor's direct light from it (assert_direct_matches: means within 2%, blocks within the noise)."""
    from photon_engine.blender.export import scene_from_depsgraph
    scene = screen_over_floor(bpy)
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert not warnings, warnings
    screen = list(built.materials.names).index("Screen")
    assert built.materials.emission_texture[screen] >= 0
    _, _, lit = assert_direct_matches(bpy, scene, tmp_path, our_samples=32, cycles_samples=128)
    scene.view_layers[0].use_pass_emit = True
    theirs = blend.render_passes(bpy, scene, tmp_path / "cycles_emit.exr", "CYCLES")["Emission"][..., :3]
    ours = blend.render_passes(bpy, scene, tmp_path / "ours_emit.exr")["Emission"][..., :3]
    # pixels well inside a texel's square (Cycles' 3 x 3 around them all one colour) agree closely, and
    # the whole image within 1% (the engines' pixel filters differ at the texels' edges)
    h, w = theirs.shape[:2]
    near = np.stack([theirs[1 + dy:h - 1 + dy, 1 + dx:w - 1 + dx] for dy in range(-1, 2) for dx in range(-1, 2)])
    flat = np.zeros((h, w), bool)
    flat[1:-1, 1:-1] = (np.abs(near - theirs[None, 1:-1, 1:-1]).max(axis=(0, -1)) < 1e-3) & \
        (theirs[1:-1, 1:-1].max(axis=-1) > 0.1)
    assert flat.sum() > 100, flat.sum()
    assert np.abs(ours[flat] - theirs[flat]).max() < 0.005 * theirs[flat].max()
    assert ours.sum() == pytest.approx(theirs.sum(), rel=0.01)
