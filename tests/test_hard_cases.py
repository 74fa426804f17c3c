"""The hard cases: scenes and settings at the edge of what makes sense.

Each case asserts that the render does not fail, that no pass holds a NaN or
an infinity, that a warning names what was repaired, and, where the answer is
known, that the image is right: equal to a render of the same scene in a
simpler form (unit scale, without the invisible object, with the repair made
by hand), or to a closed form. Most scenes are core scenes (no Blender);
the cases about Blender input use bpy.

Asserted in other files, with all of the above:
- NaN and infinite vertices, zero-area triangles, invalid shading normals
  (core: test_bad_input.py, here too the image of what is left; Blender:
  test_blender_engine.py::test_a_broken_mesh_renders_without_nan_and_the_warning_names_it);
- a scene with no lights (test_bad_input.py, and in Blender
  test_blender_engine.py::test_a_scene_without_lights_warns_and_still_renders_its_geometry);
- a scene without a camera (test_bad_input.py, test_blender_engine.py);
- the camera inside a closed diffuse sphere around a point light, against the
  closed form (test_photons.py::test_white_furnace_photon_map_pass_matches_the_closed_form;
  the Blender version is below).
"""

import os
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pytest

from blend import block_means
from photon_engine.core import (AreaLight, Camera, Cancelled, PointLight, SceneBuilder, Settings, SettingsError,
                                SpotLight, SunLight, empty_scene, render, validate)
from photon_engine.core import film
from photon_engine.core.camera import look_at, orthographic, perspective
from scenes import box_mesh, cornell_box, icosphere, plane_scene, quad

FAST = Settings(samples=4, global_photons=20_000, caustic_photons=20_000, final_gather_rays=2)


def assert_finite(out):
    for name, image in out.passes.items():
        assert np.all(np.isfinite(image)), f"{name} has NaN or infinite values"


def light_passes(out):
    return {name: out.passes[name][..., :3] for name in film.LIGHT_TERMS + ("Photon Map",)}


def top_view(width=32, height=32, view=8.0, height_above=10.0, target=(0.0, 0.0, 0.0)):
    eye = np.asarray(target, float) + (0.0, 0.0, height_above)
    return Camera(look_at(eye, target, up=(0.0, 1.0, 0.0)),
                  orthographic(view, width, height, near=0.01, far=100.0), width, height, orthographic=True)


def assert_alike(image, reference, noise, blocks=8, factor=5.0, what=""):
    """Block means of image and reference agree within `factor` x `noise` (the RMS block difference
    of two renders of the reference with different seeds), and their means within that over the
    square root of the number of blocks."""
    a, b = block_means(image, blocks), block_means(reference, blocks)
    worst = np.abs(a - b).max()
    assert worst <= factor * noise + 1e-7, f"{what}: largest block difference {worst:.4g}, noise {noise:.4g}"
    assert abs(image.mean() - reference.mean()) <= factor * noise / np.sqrt(a[..., 0].size) + 1e-7, what


def seed_noise(make_scene, settings, name, blocks=8):
    """RMS difference of the block means of pass `name` between seeds 0 and 1."""
    a = render(make_scene(), replace(settings, seed=0)).passes[name]
    b = render(make_scene(), replace(settings, seed=1)).passes[name]
    return float(np.sqrt(np.mean((block_means(a, blocks) - block_means(b, blocks)) ** 2)))


# --- scale and place -------------------------------------------------------------------------

@pytest.mark.parametrize("scale, offset, rebase", [
    (1e-3, 0.0, True), (1e3, 0.0, True),
    (1.0, 1e5, True),     # through SceneBuilder, which rebases near the origin (as the exporter does)
    (1.0, 1e5, False),    # a core Scene made 1e5 away: validate() rebases it
])
def test_the_cornell_box_renders_alike_at_any_scale_and_distance_from_the_origin(scale, offset, rebase):
    settings = replace(FAST, caustic_photons=0)
    unit = render(cornell_box(), settings)
    out = render(cornell_box(scale, (offset,) * 3, rebase=rebase), settings)
    assert_finite(out)
    assert out.warnings == []
    names = ("Direct", "Indirect", "Photon Map", "Combined")
    if offset == 0.0:
        # the same random numbers meet the same geometry: equal but for float rounding
        for name in names:
            a, b = out.passes[name][..., :3], unit.passes[name][..., :3]
            assert np.abs(block_means(a, 8) - block_means(b, 8)).max() <= 1e-3 * b.mean(), name
    else:
        # 1e5 away the vertices round to 1/128: photon paths part, the image agrees within noise
        for name in names:
            noise = seed_noise(cornell_box, settings, name)
            assert_alike(out.passes[name][..., :3], unit.passes[name][..., :3], noise, what=name)


# --- broken and odd geometry ---------------------------------------------------------------

def test_broken_triangles_leave_the_image_of_the_good_ones():
    """NaN, infinite and zero-area triangles are dropped: the image is that of the scene without them."""
    nan, inf = np.nan, np.inf
    good = np.array([(0, 0, 1), (1, 0, 1), (0, 1, 1)], float)
    bad = np.array([(nan, 0, 1), (1, 1, 1), (0, 2, 1), (inf, 0, 1), (2, 2, 1), (1, 2, 1),
                    (0, 0, 2), (1, 1, 2), (2, 2, 2), (3, 3, 3), (3, 3, 3), (4, 4, 3)], float)

    def scene(with_bad):
        b = SceneBuilder()
        b.add_mesh("Floor", *quad(5.0))
        vertices = np.concatenate([good, bad]) if with_bad else good
        b.add_mesh("Broken", vertices, np.arange(len(vertices)).reshape(-1, 3))
        return b.build(camera=top_view(), lights=[PointLight("Lamp", np.array([0.5, 0.5, 4.0]), np.full(3, 100.0))],
                       rebase=False)
    out, clean = render(scene(True), FAST), render(scene(False), FAST)
    assert_finite(out)
    assert any("'Broken'" in w and "NaN" in w and "zero area" in w for w in out.warnings)
    for name, image in light_passes(out).items():
        np.testing.assert_allclose(image, light_passes(clean)[name], rtol=1e-5, atol=1e-7, err_msg=name)


def lamp_panel_scene(copies=1, camera=None):
    """A floor under an emissive panel 2 m up (facing down), `copies` coincident copies of it."""
    b = SceneBuilder()
    floor = b.material("Floor", diffuse=(0.5,) * 3)
    glow = b.material("Glow", diffuse=(0.0,) * 3, emission=(5.0,) * 3)
    b.add_mesh("Floor", *quad(5.0), material=floor)
    v, f = quad(0.5, z=2.0)
    for _ in range(copies):
        b.add_mesh("Panel", v, f[:, ::-1], material=glow)
    return b.build(camera=camera or top_view(height_above=1.5), rebase=False)


def test_duplicate_coincident_faces_are_skipped_with_a_warning():
    out, single = render(lamp_panel_scene(copies=2), FAST), render(lamp_panel_scene(copies=1), FAST)
    assert_finite(out)
    assert any("'Panel'" in w and "2 triangles that coincide" in w for w in out.warnings), out.warnings
    # a doubled emitter would light the floor twice as brightly
    for name, image in light_passes(out).items():
        np.testing.assert_allclose(image, light_passes(single)[name], rtol=1e-5, atol=1e-7, err_msg=name)


def test_a_plane_seen_from_behind_looks_like_its_front():
    """Surfaces are two-sided: a floor wound the other way (its back towards camera and lamp) renders the same."""
    lamp = [PointLight("Lamp", np.array([1.0, 0.5, 3.0]), np.full(3, 100.0))]
    front = plane_scene(lamp, width=32, height=32)
    back = replace(front, triangles=front.triangles[:, ::-1].copy(), corner_normals=-front.corner_normals)
    a, b = render(front, FAST), render(back, FAST)
    assert_finite(b)
    for name, image in light_passes(b).items():
        # the same photons, rounded differently in the other vertex order
        np.testing.assert_allclose(block_means(image, 8), block_means(light_passes(a)[name], 8),
                                   rtol=2e-3, atol=1e-6, err_msg=name)


@pytest.mark.parametrize("flip", ["winding", "shading normals"])
def test_a_closed_box_with_flipped_normals_renders_as_with_outward_ones(flip):
    def scene(flipped):
        b = SceneBuilder()
        b.add_mesh("Floor", *quad(5.0), material=b.material("Floor", diffuse=(0.5,) * 3))
        v, f = box_mesh((1.0, 1.0, 1.0), (0.0, 0.0, 0.0), 0.3)
        normals = None
        if flipped and flip == "winding":
            f = f[:, ::-1]
        if flipped and flip == "shading normals":
            c = v[f]
            n = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
            normals = np.repeat(-(n / np.linalg.norm(n, axis=1, keepdims=True))[:, None], 3, axis=1)
        b.add_mesh("Box", v, f, corner_normals=normals, material=b.material("Box", diffuse=(0.7, 0.3, 0.3)))
        camera = Camera(look_at((2.5, -3.0, 2.5), (0.0, 0.0, 0.4)), perspective(np.radians(50), 32, 32), 32, 32)
        return b.build(camera=camera, lights=[PointLight("Lamp", np.array([1.0, -1.0, 3.0]), np.full(3, 100.0))],
                       rebase=False)
    out, reference = render(scene(True), FAST), render(scene(False), FAST)
    assert_finite(out)
    for name, image in light_passes(out).items():
        np.testing.assert_allclose(block_means(image, 8), block_means(light_passes(reference)[name], 8),
                                   rtol=2e-3, atol=1e-5, err_msg=name)


def test_non_manifold_meshes_render():
    """Three quads on one edge (a fan), a lone glass sheet (an interface with no other side), an open box."""
    b = SceneBuilder()
    b.add_mesh("Floor", *quad(5.0), material=b.material("Floor", diffuse=(0.6,) * 3))
    fan = np.array([(0, 0, 0.5), (0, 0, 1.5), (1, 0, 1.5), (1, 0, 0.5), (-0.7, 0.7, 1.5), (-0.7, 0.7, 0.5),
                    (-0.7, -0.7, 1.5), (-0.7, -0.7, 0.5)], float)
    b.add_mesh("Fan", fan, [(0, 3, 2), (0, 2, 1), (0, 1, 4), (0, 4, 5), (0, 1, 6), (0, 6, 7)])
    glass = b.material("Glass", diffuse=(0.0,) * 3, transmission=(1.0,) * 3, ior=1.5, roughness=0.0)
    b.add_mesh("Sheet", *quad(0.8, z=2.2), material=glass)
    v, f = box_mesh((0.8, 0.8, 0.8), (1.8, 1.5, 0.0))
    b.add_mesh("Open Box", v, f[2:], material=glass)   # its bottom left out
    camera = Camera(look_at((3.0, -4.0, 3.0), (0.0, 0.0, 0.7)), perspective(np.radians(50), 32, 32), 32, 32)
    out = render(b.build(camera=camera, lights=[PointLight("Lamp", np.array([0.3, -0.5, 3.5]), np.full(3, 200.0))]),
                 FAST)
    assert_finite(out)
    assert out.passes["Direct"].mean() > 0.01 and out.passes["Caustics"].max() > 0.0
