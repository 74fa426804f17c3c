"""Emission textures: a glowing surface whose radiance an image gives, seen and as a light, against the same
surface made of untextured emitters of the texels' radiances."""

import numpy as np
import pytest

from photon_engine.core import Camera, SceneBuilder, Settings, render, validate
from photon_engine.core.rays.camera import look_at, perspective
from photon_engine.core.lights.build import build_lights
from photon_engine.core.rays.geometry import Geometry
from scenes import quad

# a 2 x 1 image of radiance: a warm texel and a dim blue one (float, Closest)
TEXELS = np.array([[[4.0, 2.0, 1.0], [0.25, 0.5, 1.0]]], np.float32)


def glowing_panel_over_floor(textured):
    """A 1 x 1 m panel 1.5 m above a 4 m floor (albedo 0.5), facing down, whose left half glows with one
    texel's radiance and the right half with the other's: one quad of two triangles across both texels,
    the diagonal splitting each texel unevenly, under an emission texture (textured), or two untextured
    quads of the texels' radiances; a camera that sees the floor and the panel's underside."""
    b = SceneBuilder()
    floor = b.material("floor", diffuse=(0.5,) * 3)
    v, f = quad(2.0)
    b.add_mesh("Floor", v, f, material=floor)
    faces = np.array([(0, 2, 1), (0, 3, 2)])        # facing down
    if textured:
        image = b.texture("glow", TEXELS, "CLOSEST", "EXTEND")
        panel = b.material("panel", emission=(1.0, 1.0, 1.0), emission_texture=image)
        corners = np.array([(-0.5, -0.5, 1.5), (0.5, -0.5, 1.5), (0.5, 0.5, 1.5), (-0.5, 0.5, 1.5)])
        uv = np.stack([corners[faces][..., 0] + 0.5, corners[faces][..., 1] + 0.5], axis=-1)
        b.add_mesh("Panel", corners, faces, material=panel, uv=uv)
    else:
        left = np.array([(-0.5, -0.5, 1.5), (0.0, -0.5, 1.5), (0.0, 0.5, 1.5), (-0.5, 0.5, 1.5)])
        for i, (name, corners) in enumerate((("Left", left), ("Right", left + np.array([0.5, 0.0, 0.0])))):
            b.add_mesh(name, corners, faces, material=b.material(name, emission=tuple(map(float, TEXELS[0, i]))))
    camera = Camera(look_at((0.0, -3.5, 1.0), (0.0, 0.0, 0.6)), perspective(np.radians(60.0), 48, 48), 48, 48)
    return b.build(camera=camera, rebase=False)


def test_the_camera_sees_the_texels_radiance():
    settings = Settings(global_photons=10_000, caustic_photons=0, final_gather_rays=0, samples=4)
    textured, separate = (render(glowing_panel_over_floor(t), settings).passes["Emission"] for t in (True, False))
    # (the pixels the seam between the two quads crosses aside)
    same = np.isclose(textured, separate, atol=1e-5).all(axis=-1)
    assert same.mean() > 0.97
    assert textured[..., 0].max() == pytest.approx(4.0, rel=1e-5)


def test_a_textured_emitter_lights_the_floor_and_sends_the_photons_two_emitters_of_its_texels_would():
    """The floor's Direct (light samples) and Photon Map pass (photons): means within 1.5% and 3% per colour
    of the two emitters' (each sample and photon carries its own point's radiance: were it the triangle's
    mean, the floor would be lit evenly and its left warmer by less); the light's power, estimated from
    points on each triangle and a tenth of the image's mean, within 3%."""
    settings = Settings(global_photons=100_000, caustic_photons=0, final_gather_rays=0, samples=16)
    scenes = [glowing_panel_over_floor(t) for t in (True, False)]
    ours, theirs = (render(s, settings).passes for s in scenes)
    for name, tolerance in (("Direct", 0.015), ("Photon Map", 0.03)):
        # the image's left and right halves apart: light from the texel above each is what differs there
        for half in (slice(0, 24), slice(24, 48)):
            a, b = ours[name][:, half, :3].mean(axis=(0, 1)), theirs[name][:, half, :3].mean(axis=(0, 1))
            assert a == pytest.approx(b, rel=tolerance), (name, half)
    # the texels' colours differ: the floor is warmer on the left than a grey emitter would make it
    left, right = ours["Direct"][:, :24, :3].mean(axis=(0, 1)), ours["Direct"][:, 24:, :3].mean(axis=(0, 1))
    assert left[0] / left[2] > 1.2 * right[0] / right[2]
    powers = []
    for s in scenes:
        scene, _ = validate(s)
        lights = build_lights(scene, Geometry(scene.positions, scene.triangles, scene.corner_normals))
        powers.append(sum(light.power() for light in lights))
    assert powers[0] == pytest.approx(powers[1], rel=0.03)
