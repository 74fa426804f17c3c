"""The world's Environment Texture as Blender gives it: read from the world's nodes, and the glass ball under
an HDRI as Cycles renders it."""

import math

import numpy as np
import pytest

import blend
import make_samples
from test_against_cycles import assert_combined_matches, assert_direct_matches, combined_blocks

pytestmark = [pytest.mark.blender]


def test_the_world_image_is_read_with_its_strength_interpolation_and_mapping(bpy):
    from photon_engine.blender.export import scene_from_depsgraph
    from photon_engine.core import validate
    scene = make_samples.glass_in_hdri(resolution=16, strength=1.5)
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    scene, more = validate(built)
    assert not warnings + more, warnings + more
    env = scene.environment
    assert env is not None and np.allclose(env.strength, 1.5)
    assert tuple(scene.textures.info[env.image][1:]) == (256, 128, 1, 0, 0)     # linear floats, Linear, Repeat
    assert scene.textures.pixels(env.image).max() == pytest.approx(120.0)      # radiance is not clamped
    # the Mapping node turns directions by -60 degrees about Z: the image's +X is the world's (cos, sin) of 60
    turned = env.frame.T @ np.array([1.0, 0.0, 0.0])
    assert turned == pytest.approx([math.cos(math.radians(60.0)), math.sin(math.radians(60.0)), 0.0], abs=1e-6)
    assert scene.world.tolist() == [0.0, 0.0, 0.0]


def test_a_world_image_that_is_missing_shows_magenta_and_is_named(bpy, tmp_path):
    from photon_engine.blender.export import scene_from_depsgraph
    make_samples.glass_in_hdri(resolution=16)
    lost = bpy.data.images.new("Lost Sky", 4, 2, float_buffer=True)
    lost.source = "FILE"
    lost.filepath = str(tmp_path / "not_there.exr")
    env = next(n for n in bpy.data.worlds["HDRI"].node_tree.nodes if n.type == "TEX_ENVIRONMENT")
    env.image = lost
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert any("World 'HDRI'" in w and "'Lost Sky'" in w and "magenta" in w for w in warnings), warnings
    assert np.allclose(built.textures.pixels(built.environment.image), (1.0, 0.0, 1.0))


def test_other_world_nodes_are_named_and_the_background_colour_is_kept(bpy):
    from photon_engine.blender.export import scene_from_depsgraph
    make_samples.glass_in_hdri(resolution=16)
    tree = bpy.data.worlds["HDRI"].node_tree
    background = next(n for n in tree.nodes if n.type == "BACKGROUND")
    background.inputs["Color"].default_value = (0.2, 0.3, 0.4, 1.0)
    noise = tree.nodes.new("ShaderNodeTexNoise")
    tree.links.new(noise.outputs["Color"], background.inputs["Color"])
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert any("World 'HDRI'" in w and "Noise Texture" in w for w in warnings), warnings
    assert built.environment is None and np.allclose(built.world, (0.2, 0.3, 0.4))


def test_direct_light_from_the_world_image_matches_cycles(bpy, tmp_path):
    """The floor, the box and the ball's shadow under the HDRI's sun and sky: the image's orientation, its
    sampling and its strength, pixel block by block against Cycles' Diffuse Direct x Color."""
    assert_direct_matches(bpy, make_samples.glass_in_hdri(resolution=64), tmp_path)


def test_glass_in_hdri_combined_matches_cycles(bpy, tmp_path):
    """Everything the HDRI gives: the sky seen by the camera, in the ball and through it, the sun's caustic
    under the ball (from photons drawn from the image), the light between the floor and the box."""
    scene = make_samples.glass_in_hdri(resolution=96)
    # the sun seen in the ball and through it is a few pixels' integral of a bright disk: 128 samples settle it
    assert_combined_matches(combined_blocks(bpy, scene, tmp_path, cycles_samples=256, our_samples=128))
