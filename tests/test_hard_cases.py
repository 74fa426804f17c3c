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


def test_an_emissive_panel_lights_the_floor_as_the_area_light_of_its_shape():
    """An emitter that is geometry: its photons must not stop on itself, nor its shadow rays."""
    panel = lambda: lamp_panel_scene()
    b = SceneBuilder()
    b.add_mesh("Floor", *quad(5.0), material=b.material("Floor", diffuse=(0.5,) * 3))
    # radiance 5 over 1 m^2, one-sided: 5 pi W (the panel's upper side lights nothing here)
    area = AreaLight("Area", np.array([0.0, 0.0, 2.0]), np.array([0.5, 0.0, 0.0]), np.array([0.0, 0.5, 0.0]),
                     np.array([0.0, 0.0, -1.0]), np.full(3, 5.0 * np.pi))
    reference = render(b.build(camera=top_view(height_above=1.5), lights=[area], rebase=False), FAST)
    out = render(panel(), FAST)
    assert_finite(out)
    for name in ("Direct", "Photon Map"):
        noise = seed_noise(panel, FAST, name)
        assert_alike(out.passes[name], reference.passes[name], noise, what=name)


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


# --- lights ----------------------------------------------------------------------------------

def test_light_inside_a_closed_mesh_stays_inside():
    """A lamp and an area light in a closed box floating over a floor: outside, every light pass is black.

    (Photons once leaked at the box's edges, and the floor under the box read
    the estimates of the box's own floor.)"""
    b = SceneBuilder()
    b.add_mesh("Floor", *quad(5.0))
    b.add_mesh("Box", *box_mesh((1.0, 1.0, 1.0), (0.0, 0.0, 0.5), 0.3))
    lights = [PointLight("Inside", np.array([0.0, 0.0, 1.0]), np.full(3, 100.0)),
              AreaLight("Inside Panel", np.array([0.0, 0.0, 1.4]), np.array([0.2, 0.0, 0.0]), np.array([0.0, 0.2, 0.0]),
                        np.array([0.0, 0.0, -1.0]), np.full(3, 50.0))]
    out = render(b.build(camera=top_view(), lights=lights, rebase=False), replace(FAST, global_photons=50_000))
    assert_finite(out)
    assert out.stats["global_stored"] > 100_000   # the photons were traced, inside
    for name, image in light_passes(out).items():
        assert np.all(image == 0.0), name


def test_photons_of_a_light_inside_a_box_are_stored_only_inside():
    """A photon hitting the box's inside on an edge could round to the outside of the neighbouring face
    and start its next ray there (seed 0 once stored one on the outside of the lid)."""
    from photon_engine.core.geometry import Geometry
    from photon_engine.core.lights import build_lights
    from photon_engine.core.photons import GLOBAL, trace_map
    b = SceneBuilder()
    b.add_mesh("Floor", *quad(5.0))
    b.add_mesh("Box", *box_mesh((1.0, 1.0, 1.0)))
    scene = b.build(lights=[PointLight("Inside", np.array([0.0, 0.0, 0.5]), np.full(3, 100.0))], rebase=False)
    geometry = Geometry(scene.positions, scene.triangles, scene.corner_normals)
    lights = build_lights(scene, geometry)
    for seed in range(4):
        photon_map, stats = trace_map(GLOBAL, scene, geometry, lights, Settings(seed=seed), 20_000)
        assert stats.stored > 90_000
        # a photon's normal faces where it came from: inside, towards the box's centre
        towards = (np.array([[0.0], [0.0], [0.5]]) - photon_map.position) * photon_map.normal.astype(np.float32)
        assert np.count_nonzero(towards.sum(axis=0) <= 0.0) == 0, seed


def ceiling_light_scene(below=0.0):
    """The Cornell box with its light flush with the ceiling, or `below` under it."""
    scene = cornell_box()
    light = scene.lights[0]
    # the box is rebased by its centre (0, 0, 1): the ceiling is at z = 1
    return replace(scene, lights=(replace(light, center=np.array([0.0, 0.0, 1.0 - below])),))


def test_a_light_flush_with_the_ceiling_lights_as_one_just_below_it():
    settings = replace(FAST, samples=8, global_photons=50_000, caustic_photons=0)
    flush = render(ceiling_light_scene(0.0), settings)
    assert_finite(flush)
    below = render(ceiling_light_scene(1e-4), settings)
    for name in ("Direct", "Indirect", "Photon Map"):
        noise = seed_noise(lambda: ceiling_light_scene(1e-4), settings, name)
        assert_alike(flush.passes[name], below.passes[name], noise, what=name)


def test_a_point_light_on_the_floor_leaves_it_black():
    """Light from a point in the floor's plane meets the floor edge-on: no irradiance anywhere on it (as
    in Cycles); the photons sent into the floor from the light itself pass (they once piled up at the lamp,
    an estimate of 1e22)."""
    out = render(plane_scene([PointLight("On Floor", np.array([0.5, 0.0, 0.0]), np.full(3, 100.0))]), FAST)
    assert_finite(out)
    for name, image in light_passes(out).items():
        assert np.all(image == 0.0), name
    # a sphere light resting on the floor lights it
    out = render(plane_scene([PointLight("Ball", np.array([0.5, 0.0, 0.3]), np.full(3, 100.0), radius=0.3,
                                         soft_falloff=False)]), FAST)
    assert_finite(out)
    assert out.passes["Direct"].mean() > 0.01
    assert out.passes["Photon Map"].mean() == pytest.approx(out.passes["Direct"].mean(), rel=0.1)


def test_lights_of_zero_size_or_power_are_skipped_by_name():
    good = PointLight("Good", np.array([0.0, 0.0, 3.0]), np.full(3, 50.0))
    odd = [AreaLight("Flat Area", np.array([0.0, 0.0, 2.0]), np.zeros(3), np.array([0.0, 0.5, 0.0]),
                     np.array([0.0, 0.0, -1.0]), np.full(3, 10.0)),
           SpotLight("Shut Spot", np.array([0.0, 0.0, 2.0]), np.full(3, 10.0), np.array([0.0, 0.0, -1.0]), 0.0, 0.1),
           PointLight("Dark", np.array([1.0, 0.0, 2.0]), np.zeros(3)),
           SunLight("Dark Sun", np.array([0.0, 0.0, -1.0]), np.zeros(3))]
    out = render(plane_scene([good] + odd, width=32, height=32), FAST)
    alone = render(plane_scene([good], width=32, height=32), FAST)
    assert_finite(out)
    for light, words in zip(odd, ("zero size", "zero angle", "zero power", "zero power")):
        assert any(f"'{light.name}'" in w and words in w for w in out.warnings), (light.name, out.warnings)
    assert out.stats["lights"] == 1
    for name, image in light_passes(out).items():
        np.testing.assert_array_equal(image, light_passes(alone)[name], err_msg=name)
    # a point light of zero radius is a point, not a zero-size emitter
    point = render(plane_scene([replace(good, radius=0.0, soft_falloff=False)], width=32, height=32), FAST)
    np.testing.assert_array_equal(point.passes["Direct"], alone.passes["Direct"])


def test_a_sun_over_no_geometry_renders_black():
    scene = empty_scene(camera=top_view(), lights=(SunLight("Sun", np.array([0.3, 0.0, -1.0]), np.full(3, 3.0)),))
    out = render(scene, FAST)
    assert_finite(out)
    for name, image in light_passes(out).items():
        assert np.all(image == 0.0), name
    assert np.all(out.passes["Depth"] == film.DEPTH_OF_BACKGROUND)


def test_an_empty_scene_renders_its_world_or_black():
    dark = render(empty_scene(camera=top_view()), FAST)
    assert_finite(dark)
    assert any("no lights" in w for w in dark.warnings)
    for name, image in dark.passes.items():
        if name != "Depth" and not (name == "Combined"):
            assert np.all(image == 0.0), name
    world = np.array([0.2, 0.3, 0.4])
    lit = render(empty_scene(camera=top_view(), world=world), FAST)
    assert_finite(lit)
    np.testing.assert_allclose(lit.passes["Emission"], np.broadcast_to(world, lit.passes["Emission"].shape), rtol=1e-6)
    np.testing.assert_allclose(lit.passes["Combined"][..., :3], lit.passes["Emission"], rtol=1e-6)


def test_a_camera_inside_a_closed_box_lit_from_outside_sees_black():
    """(A box standing on the lit floor would see the floor's light leak in at its foot, within an
    estimate's radius of the wall: density estimation does not know walls. This box floats.)"""
    b = SceneBuilder()
    b.add_mesh("Floor", *quad(5.0))
    b.add_mesh("Box", *box_mesh((2.0, 2.0, 2.0), (0.0, 0.0, 0.3), 0.2))
    camera = Camera(look_at((0.0, -0.5, 1.3), (0.0, 0.8, 0.9)), perspective(np.radians(80), 32, 32), 32, 32)
    out = render(b.build(camera=camera, lights=[PointLight("Lamp", np.array([2.0, -2.0, 3.0]), np.full(3, 300.0))],
                         world=(0.0, 0.0, 0.0), rebase=False), FAST)
    assert_finite(out)
    assert out.stats["global_stored"] > 1000    # the outside is lit
    for name, image in light_passes(out).items():
        assert np.all(image == 0.0), name
    assert np.all(out.passes["Albedo"] > 0.0)   # it sees the box's inside
