"""The world's Environment Texture as Blender gives it: read from the world's nodes, and the glass ball under
an HDRI as Cycles renders it."""

import math

import numpy as np
import pytest

import blend
import make_samples
from test_against_cycles import assert_combined_matches, assert_direct_matches, combined_renders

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


def test_a_world_of_other_nodes_is_rendered_by_cycles_into_an_image_and_named(bpy):
    """A Background coloured by a Noise Texture: Cycles renders the world into an equirectangular image of
    World Resolution's width, which holds the Background's light (its brightest pixel is no brighter than
    the noise's 1 x the strength), and a warning names the node."""
    from photon_engine.blender.export import scene_from_depsgraph
    scene = make_samples.glass_in_hdri(resolution=16)
    scene.photon_map.world_resolution = 128
    tree = bpy.data.worlds["HDRI"].node_tree
    background = next(n for n in tree.nodes if n.type == "BACKGROUND")
    background.inputs["Strength"].default_value = 2.0
    noise = tree.nodes.new("ShaderNodeTexNoise")
    tree.links.new(noise.outputs["Color"], background.inputs["Color"])
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert any("World 'HDRI'" in w and "Noise Texture" in w and "128 x 64" in w for w in warnings), warnings
    pixels = built.textures.pixels(built.environment.image)
    assert pixels.shape == (64, 128, 3) and 0.1 < pixels.mean() and pixels.max() <= 2.0 + 1e-3
    assert pixels.std() > 0.05                          # the noise, not a constant


def test_a_sky_texture_lights_the_scene_as_in_cycles_its_sun_disc_a_sun_of_its_own(bpy, tmp_path):
    """Blender's default Sky Texture, sun 35 degrees up: the sky rendered into an image without its disc,
    the disc measured into a sun light (35 degrees up, of the disc's size); the direct light per 8 x 8
    block within 1% of the mean of Cycles' (the disc left in a 512-pixel image instead is 6% off)."""
    from photon_engine.blender.export import scene_from_depsgraph
    from test_against_cycles import two_renders, compare
    scene = make_samples.glass_under_sky(resolution=64)
    scene.photon_map.world_resolution = 512
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert len(built.lights) == 1 and any("Sky Texture" in w for w in warnings), warnings
    sun = built.lights[0]
    assert -sun.direction[2] == pytest.approx(math.sin(math.radians(35.0)), abs=2e-3)
    assert sun.angle == pytest.approx(bpy.data.worlds["Sky"].node_tree.nodes["Sky Texture"].sun_size)
    ours = two_renders(bpy, scene, tmp_path, "PHOTON_MAP", samples=64)
    theirs = two_renders(bpy, scene, tmp_path, "CYCLES", samples=128)
    m1, m2, _ = compare(ours, theirs)
    lit = (m1 > 1e-3) | (m2 > 1e-3)
    assert np.mean(ours) == pytest.approx(np.mean(theirs), rel=0.01)
    off = np.abs(m1 - m2)[lit] / m2[lit].mean()
    assert off.max() < 0.01, off.max()


def test_direct_light_from_the_world_image_matches_cycles(bpy, tmp_path):
    """The floor, the box and the ball's shadow under the HDRI's sun and sky: the image's orientation, its
    sampling and its strength, pixel block by block against Cycles' Diffuse Direct x Color."""
    assert_direct_matches(bpy, make_samples.glass_in_hdri(resolution=64), tmp_path)


def test_glass_in_hdri_combined_matches_cycles(bpy, tmp_path):
    """Everything the HDRI gives: the sky seen by the camera, in the ball and through it, the sun's caustic
    under the ball (from photons drawn from the image), the light between the floor and the box."""
    scene = make_samples.glass_in_hdri(resolution=96)
    # the sun seen in the ball and through it is a few pixels' integral of a bright disk: 128 samples settle it
    assert_combined_matches(combined_renders(bpy, scene, tmp_path, cycles_samples=256, our_samples=128))
