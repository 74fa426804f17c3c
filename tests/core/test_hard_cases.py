"""The hard cases: scenes and settings at the edge of what makes sense.

Each case asserts that the render does not fail, that no pass holds a NaN or
an infinity, that a warning names what was repaired, and, where the answer is
known, that the image is right: equal to a render of the same scene in a
simpler form (unit scale, without the invisible object, with the repair made
by hand), or to a closed form. Most scenes are core scenes (no Blender);
the cases about Blender input are in tests/blender/test_blender_input.py.

Asserted in other files, with all of the above:
- NaN and infinite vertices, zero-area triangles, invalid shading normals
  (core: test_bad_input.py, here too the image of what is left; Blender:
  test_blender_engine.py::test_a_broken_mesh_renders_without_nan_and_the_warning_names_it);
- a scene with no lights in Blender
  (test_blender_engine.py::test_a_scene_without_lights_warns_and_still_renders_its_geometry; the core
  case is below);
- a scene without a camera (test_bad_input.py, test_blender_engine.py);
- the camera inside a closed diffuse sphere around a point light, against the
  closed form (test_photons.py::test_white_furnace_photon_map_pass_matches_the_closed_form;
  the Blender version is below);
- a render cancelled in Blender leaves Blender usable
  (test_cli.py::test_a_cancelled_render_leaves_blender_usable), and Ctrl-C on
  the command line (test_cli.py::test_ctrl_c_cancels_promptly_with_its_exit_code).
"""

import time
from dataclasses import replace

import numpy as np
import pytest

from photon_engine.core import (AreaLight, Camera, Cancelled, PointLight, SceneBuilder, Settings, SettingsError,
                                SpotLight, SunLight, empty_scene, render, validate)
from photon_engine.core.rendering import film
from photon_engine.core.rays.camera import look_at, orthographic, perspective
from scenes import assert_alike, block_means, box_mesh, cornell_box, icosphere, plane_scene, quad

FAST = Settings(samples=4, global_photons=20_000, caustic_photons=20_000, final_gather_rays=2)
# Where two scenes differ only in rounding (a mesh wound the other way): without aiming, whose learned
# distribution would shift every photon when one pilot photon lands a rounding apart.
PLAIN = replace(FAST, importance=False)


def assert_finite(out):
    for name, image in out.passes.items():
        assert np.all(np.isfinite(image)), f"{name} has NaN or infinite values"


def light_passes(out):
    return {name: out.passes[name][..., :3] for name in film.LIGHT_TERMS + ("Photon Map",)}


def top_view(width=32, height=32, view=8.0, height_above=10.0, target=(0.0, 0.0, 0.0)):
    eye = np.asarray(target, float) + (0.0, 0.0, height_above)
    return Camera(look_at(eye, target, up=(0.0, 1.0, 0.0)),
                  orthographic(view, width, height, near=0.01, far=100.0), width, height, orthographic=True)


def seed_noise(make_scene, settings, name, blocks=8):
    """RMS difference of the block means of pass `name` between seeds 0 and 1."""
    a = render(make_scene(), replace(settings, seed=0)).passes[name]
    b = render(make_scene(), replace(settings, seed=1)).passes[name]
    return float(np.sqrt(np.mean((block_means(a, blocks) - block_means(b, blocks)) ** 2)))


# --- scale and place -------------------------------------------------------------------------

@pytest.mark.parametrize("scale, offset, rebase, spheres", [
    (1e-3, 0.0, True, False), (1e3, 0.0, True, False),
    (1.0, 1e5, True, False),     # through SceneBuilder, which rebases near the origin (as the exporter does)
    (1.0, 1e5, False, False),    # a core Scene made 1e5 away: validate() rebases it
    # the glass-and-mirror box: caustic photons are aimed at the spheres (whose aim once padded the
    # spheres by an absolute 1e-6, so that the caustics changed with the scale)
    (1e-3, 0.0, True, True), (1e3, 0.0, True, True), (1.0, 1e5, True, True),
])
def test_the_cornell_box_renders_alike_at_any_scale_and_distance_from_the_origin(scale, offset, rebase, spheres):
    settings = replace(FAST, caustic_photons=50_000 if spheres else 0)
    unit = render(cornell_box(spheres=spheres), settings)
    out = render(cornell_box(scale, (offset,) * 3, rebase=rebase, spheres=spheres), settings)
    assert_finite(out)
    assert out.warnings == []
    names = ("Direct", "Indirect", "Photon Map", "Combined") + (("Caustics", "Specular") if spheres else ())
    if rebase:
        # the same random numbers meet the same geometry: equal but for float rounding (which parts a
        # photon's path now and then where it meets an edge: photon paths end by roulette alone, and the
        # few long ones part most, so the passes the photons light are held to 0.5% of the mean, the direct
        # light to 0.1%)
        for name in names:
            a, b = out.passes[name][..., :3], unit.passes[name][..., :3]
            share = 1e-3 if name == "Direct" else 5e-3
            assert np.abs(block_means(a, 8) - block_means(b, 8)).max() <= share * b.mean(), name
    else:
        # made 1e5 away the vertices round to 1/128: photon paths part, the image agrees within noise
        # (the spheres' facets would be bent by that rounding: their image changes, rightly)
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
    a, b = render(front, PLAIN), render(back, PLAIN)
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
    out, reference = render(scene(True), PLAIN), render(scene(False), PLAIN)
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

@pytest.mark.parametrize("height", [0.0, 0.5])
def test_light_inside_a_closed_mesh_stays_inside(height):
    """A lamp and an area light in a closed box standing on a floor, or floating over it: outside, every
    light pass is black.

    (The floor under the floating box read the estimates of the box's own
    floor; around the standing box, the floor outside read the bins of the
    floor inside, across the wall.)"""
    b = SceneBuilder()
    b.add_mesh("Floor", *quad(5.0))
    b.add_mesh("Box", *box_mesh((1.0, 1.0, 1.0), (0.0, 0.0, height), 0.3))
    lights = [PointLight("Inside", np.array([0.0, 0.0, height + 0.5]), np.full(3, 100.0)),
              AreaLight("Inside Panel", np.array([0.0, 0.0, height + 0.9]), np.array([0.2, 0.0, 0.0]),
                        np.array([0.0, 0.2, 0.0]), np.array([0.0, 0.0, -1.0]), np.full(3, 50.0))]
    out = render(b.build(camera=top_view(), lights=lights, rebase=False), replace(FAST, global_photons=50_000))
    assert_finite(out)
    assert out.stats.maps.global_map.stored > 100_000   # the photons were traced, inside
    for name, image in light_passes(out).items():
        assert np.all(image == 0.0), name


def test_photons_of_a_light_inside_a_box_are_stored_only_inside():
    """A photon hitting the box's inside on an edge could round to the outside of the neighbouring face
    and start its next ray there (seed 0 once stored one on the outside of the lid)."""
    from photon_engine.core.rays.geometry import Geometry
    from photon_engine.core.lights.build import build_lights
    from photon_engine.core.photons.tracing import GLOBAL, trace_map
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


@pytest.mark.parametrize("where_seen", [False, True])
def test_a_closed_room_on_sunlit_ground_is_black_inside(where_seen):
    """A 4 m room standing on a sunlit ground: the ground's photons (an estimate's radius about 0.5 m)
    once lit a band a metre wide along the inside of its walls. (With the importance, photons on the
    ground are kept only now and then, at sixteen times their power: none may light the room either.)"""
    b = SceneBuilder()
    b.add_mesh("Ground", *quad(20.0), material=b.material("Ground", diffuse=(0.5,) * 3))
    b.add_mesh("Room", *box_mesh((4.0, 4.0, 3.0)), material=b.material("Wall", diffuse=(0.7,) * 3))
    camera = Camera(look_at((0.0, -1.5, 1.5), (0.5, 2.0, 0.2)), perspective(np.radians(80), 32, 24), 32, 24)
    out = render(b.build(camera=camera, lights=[SunLight("Sun", np.array([0.3, 0.5, -0.8]), np.full(3, 5.0))]),
                 replace(FAST, global_photons=200_000, importance=where_seen))
    assert_finite(out)
    assert out.stats.maps.global_map.stored > (5_000 if where_seen else 100_000)
    for name, image in light_passes(out).items():
        assert np.all(image == 0.0), name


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
           SunLight("Dark Sun", np.array([0.0, 0.0, -1.0]), np.zeros(3)),
           # objects scaled to nothing: no direction (a sun, a spot, an area light), a flat spot
           # (these once made NaN lights, or failed the render with a singular matrix)
           SunLight("Flat Sun", np.zeros(3), np.full(3, 3.0)),
           SpotLight("Pointless Spot", np.array([0.0, 0.0, 2.0]), np.full(3, 10.0), np.zeros(3), 1.0, 0.1),
           AreaLight("Facing Nowhere", np.array([0.0, 0.0, 2.0]), np.array([0.5, 0.0, 0.0]), np.array([0.0, 0.5, 0.0]),
                     np.zeros(3), np.full(3, 10.0)),
           SpotLight("Flat Spot", np.array([0.0, 0.0, 2.0]), np.full(3, 10.0), np.array([0.0, 0.0, -1.0]), 1.0, 0.1,
                     local_from_world=np.diag([1.0, 0.0, 1.0]))]
    out = render(plane_scene([good] + odd, width=32, height=32), FAST)
    alone = render(plane_scene([good], width=32, height=32), FAST)
    assert_finite(out)
    for light, words in zip(odd, ("zero size", "zero angle", "zero power", "zero power", "zero vector", "zero vector",
                                  "zero vector", "flat")):
        assert any(f"'{light.name}'" in w and words in w for w in out.warnings), (light.name, out.warnings)
    assert out.stats.lights == 1
    for name, image in light_passes(out).items():
        np.testing.assert_array_equal(image, light_passes(alone)[name], err_msg=name)
    # a point light of zero radius is a point, not a zero-size emitter
    point = render(plane_scene([replace(good, radius=0.0, soft_falloff=False)], width=32, height=32), FAST)
    np.testing.assert_array_equal(point.passes["Direct"], alone.passes["Direct"])


def test_a_scene_with_no_lights_renders_its_geometry_passes_and_black_light():
    out = render(cornell_box(), replace(FAST, global_photons=1000))
    dark = render(replace(cornell_box(), lights=()), FAST)
    assert_finite(dark)
    assert any("no lights" in w for w in dark.warnings)
    for name, image in light_passes(dark).items():
        assert np.all(image == 0.0), name
    for name in ("Depth", "Normal", "Albedo"):
        np.testing.assert_array_equal(dark.passes[name], out.passes[name], err_msg=name)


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
    # (any search radius goes: there is nothing to gather on)
    lit = render(empty_scene(camera=top_view(), world=world), replace(FAST, max_radius=5.0))
    assert_finite(lit)
    np.testing.assert_allclose(lit.passes["Emission"], np.broadcast_to(world, lit.passes["Emission"].shape), rtol=1e-6)
    np.testing.assert_allclose(lit.passes["Combined"][..., :3], lit.passes["Emission"], rtol=1e-6)


@pytest.mark.parametrize("where_seen", [False, True])
@pytest.mark.parametrize("height", [0.0, 0.3])
def test_a_camera_inside_a_closed_box_lit_from_outside_sees_black(height, where_seen):
    """A closed box standing on the lit floor, or floating over it. (The floor inside the standing box
    read the bins of the lit floor outside, across the wall: light leaked in at its foot.) With the
    importance, the photons outside are kept now and then, at sixteen times their power."""
    b = SceneBuilder()
    b.add_mesh("Floor", *quad(5.0))
    b.add_mesh("Box", *box_mesh((2.0, 2.0, 2.0), (0.0, 0.0, height), 0.2))
    camera = Camera(look_at((0.0, -0.5, 1.0 + height), (0.0, 0.8, 0.6 + height)), perspective(np.radians(80), 32, 32),
                    32, 32)
    out = render(b.build(camera=camera, lights=[PointLight("Lamp", np.array([2.0, -2.0, 3.0]), np.full(3, 300.0))],
                         world=(0.0, 0.0, 0.0), rebase=False), replace(FAST, importance=where_seen))
    assert_finite(out)
    assert out.stats.maps.global_map.stored > (100 if where_seen else 1000)    # the outside is lit
    for name, image in light_passes(out).items():
        assert np.all(image == 0.0), name
    assert np.all(out.passes["Albedo"] > 0.0)   # it sees the box's inside


# --- materials ---------------------------------------------------------------------------------

def test_reflectances_summing_past_one_are_scaled_down_and_render_as_scaled_by_hand():
    def scene(diffuse, specular):
        b = SceneBuilder()
        m = b.material("Too Bright", diffuse=diffuse, specular=specular, roughness=0.3)
        b.add_mesh("Floor", *quad(5.0), material=m)
        b.add_mesh("Wall", np.array([(-5, 2, 0), (5, 2, 0), (5, 2, 4), (-5, 2, 4)], float), [(0, 1, 2), (0, 2, 3)],
                   material=b.material("Wall", diffuse=(0.5, 0.5, 0.5)))
        camera = Camera(look_at((0.0, -4.0, 3.0), (0.0, 1.0, 0.5)), perspective(np.radians(50), 32, 32), 32, 32)
        return b.build(camera=camera, lights=[PointLight("Lamp", np.array([0.5, 0.0, 2.0]), np.full(3, 100.0))],
                       rebase=False)
    d, s = np.array([0.9, 0.6, 0.3]), np.array([0.5, 0.5, 0.5])
    out = render(scene(d, s), FAST)
    assert_finite(out)
    assert any("'Too Bright'" in w and "exceeds 1" in w for w in out.warnings)
    total = np.maximum(d + s, 1.0)
    by_hand = render(scene(d / total, s / total), FAST)
    assert not any("Too Bright" in w for w in by_hand.warnings)
    for name, image in light_passes(out).items():
        np.testing.assert_allclose(image, light_passes(by_hand)[name], rtol=1e-4, atol=1e-6, err_msg=name)


def glass_ball_scene(ior=None, width=48, height=36):
    """A floor under a lamp, and a glass ball of index `ior` between them (None: no ball)."""
    b = SceneBuilder()
    b.add_mesh("Floor", *quad(3.0), material=b.material("Floor", diffuse=(0.8, 0.8, 0.8)))
    if ior is not None:
        glass = b.material("Glass", diffuse=(0, 0, 0), transmission=(1, 1, 1), ior=ior, roughness=0.0)
        b.add_mesh("Ball", *icosphere(0.5, center=(0.0, 0.0, 1.0), subdivisions=4), material=glass)
    camera = Camera(look_at((0, -4, 3), (0, 0, 0.5)), perspective(np.radians(50), width, height), width, height)
    return b.build(camera=camera, lights=[PointLight("Lamp", np.array([0.0, 0.0, 3.5]), np.full(3, 100.0))],
                   rebase=False)


def test_glass_of_index_one_is_invisible():
    """Light through it reaches the floor as caustic photons instead of direct light; seen through it,
    the floor is where it was."""
    settings = replace(FAST, samples=16, caustic_photons=100_000, caustic_gather=100)
    out = render(glass_ball_scene(1.0), settings)
    assert_finite(out)
    # the noise is the caustic map's (the floor without the ball, lit directly, has next to none)
    noise = seed_noise(lambda: glass_ball_scene(1.0), settings, "Combined", blocks=6)
    reference = render(glass_ball_scene(None), settings).passes["Combined"]
    # the caustic map blurs the ball's shadow edge over its estimate radius: twice the noise there
    assert_alike(out.passes["Combined"], reference, 2.0 * noise, blocks=6, what="Combined")


def test_diamond_glass_renders_and_passes_on_no_more_light_than_falls_on_it():
    from photon_engine.core.rays.geometry import Geometry
    from photon_engine.core.lights.build import build_lights
    from photon_engine.core.photons.tracing import CAUSTIC, specular_targets, trace_map
    out = render(glass_ball_scene(2.4), replace(FAST, caustic_photons=50_000))
    assert_finite(out)
    assert out.passes["Caustics"].max() > 0.0 and out.passes["Specular"].max() > 0.0
    scene, _ = validate(glass_ball_scene(2.4))
    geometry = Geometry(scene.positions, scene.triangles, scene.corner_normals)
    caustic_map, _ = trace_map(CAUSTIC, scene, geometry, build_lights(scene, geometry), FAST, 100_000,
                               targets=specular_targets(scene, geometry))
    # the lamp's intensity times the solid angle of the ball (radius 0.5, 2.5 away); at index 2.4 a
    # sixth of it is reflected at the first surface alone (at normal incidence; more at the rim), and
    # of what it reflects some reaches the floor too (measured: 0.67)
    falls = 100.0 / (4 * np.pi) * 2 * np.pi * (1 - np.sqrt(1 - (0.5 / 2.5) ** 2))
    passed = caustic_map.power[0].astype(np.float64).sum()
    assert 0.5 * falls < passed < 0.9 * falls


def glass_in_a_uniform_world(ior, inside=False):
    """A glass cube (or, inside=True, a glass ball around the camera) under a uniform grey world."""
    b = SceneBuilder()
    glass = b.material("Glass", diffuse=(0, 0, 0), transmission=(1, 1, 1), ior=ior, roughness=0.0)
    if inside:
        b.add_mesh("Ball", *icosphere(1.0, subdivisions=4), material=glass)
        camera = Camera(look_at((0.0, 0.0, 0.0), (0.0, 1.0, 0.2)), perspective(np.radians(90), 32, 32), 32, 32)
    else:
        b.add_mesh("Cube", *box_mesh((1.0, 1.0, 1.0), (0.0, 0.0, -0.5), 0.4), material=glass)
        camera = Camera(look_at((0.7, -3.0, 1.2), (0.0, 0.0, 0.0)), perspective(np.radians(40), 32, 32), 32, 32)
    return b.build(camera=camera, world=(0.5, 0.5, 0.5), rebase=False)


@pytest.mark.parametrize("ior", [1.5, 2.4])
def test_glass_in_a_uniform_world_vanishes_total_internal_reflection_included(ior):
    """Lossless glass in a uniform world sends the world's radiance on, whichever way a path goes:
    the cube's faces reflect totally at grazing angles inside (beyond 24.6 degrees at index 2.4)."""
    out = render(glass_in_a_uniform_world(ior), replace(FAST, samples=16))
    assert_finite(out)
    combined = out.passes["Combined"][..., :3]
    assert combined.max() <= 0.5 * (1 + 1e-5)          # nothing gains energy
    # paths that stay inside past max_depth lose theirs: rays at the critical angle, rare
    assert np.mean(np.abs(combined - 0.5) < 1e-4) > 0.99
    assert combined.mean() == pytest.approx(0.5, rel=2e-3)
    assert out.passes["Specular"].max() > 0.4           # the cube is there, seen through


@pytest.mark.parametrize("ior", [1.5, 2.4])
def test_a_glass_ball_seen_from_its_centre_shows_the_world(ior):
    out = render(glass_in_a_uniform_world(ior, inside=True), FAST)
    assert_finite(out)
    np.testing.assert_allclose(out.passes["Combined"][..., :3], 0.5, rtol=1e-4)


def test_photons_through_total_internal_reflection_keep_their_power():
    """A lamp and a glass cube (index 2.4) in a closed diffuse sphere: every photon reaches the sphere
    with its power, however often the cube reflects it inside."""
    from photon_engine.core.rays.geometry import Geometry
    from photon_engine.core.lights.build import build_lights
    from photon_engine.core.photons.tracing import GLOBAL, trace_map
    b = SceneBuilder()
    b.add_mesh("Sphere", *icosphere(3.0, subdivisions=3), material=b.material("Wall", diffuse=(0.5,) * 3))
    glass = b.material("Glass", diffuse=(0, 0, 0), transmission=(1, 1, 1), ior=2.4, roughness=0.0)
    b.add_mesh("Cube", *box_mesh((1.0, 1.0, 1.0), (0.3, 0.2, -0.4), 0.5), material=glass)
    power = 100.0
    scene = b.build(lights=[PointLight("Lamp", np.array([-1.2, 0.4, 0.9]), np.full(3, power))], rebase=False)
    geometry = Geometry(scene.positions, scene.triangles, scene.corner_normals)
    photon_map, stats = trace_map(GLOBAL, scene, geometry, build_lights(scene, geometry), Settings(max_depth=32),
                                  50_000)
    first = photon_map.indirect == 0       # stored before any diffuse bounce: at the sphere, first time
    assert np.count_nonzero(first) == 50_000
    assert photon_map.power[0, first].astype(np.float64).sum() == pytest.approx(power, rel=1e-5)


# --- many photons, many rays, cancelling -----------------------------------------------------------

def traced_peak(scene, settings):
    """(RenderResult, peak bytes numpy and Python allocated during the render) (tracemalloc sees numpy)."""
    import tracemalloc
    tracemalloc.start()
    try:
        out = render(scene, settings)
        return out, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.slow
def test_ten_million_photons_take_memory_for_the_stored_ones_only():
    """1e7 photons from a lamp 1 m over a 1 m^2 patch (most fly off, so that this takes seconds): the
    peak is the map and what is built over it (its kd-tree, the precomputed irradiance and the
    temporaries of building them: a few times the map's 35 bytes a photon) plus the batches in flight,
    not a function of the photons emitted."""
    b = SceneBuilder()
    b.add_mesh("Patch", *quad(0.5), material=b.material("Patch", diffuse=(0.5,) * 3))
    camera = Camera(look_at((0, 0, 5), (0, 0, 0), up=(0, 1, 0)), orthographic(1.2, 8, 8), 8, 8, orthographic=True)
    scene = b.build(camera=camera, lights=[PointLight("Lamp", np.array([0, 0, 1.0]), np.full(3, 100.0))])
    # (without the importance: the lamp would aim its photons at the patch, and keep them all)
    settings = Settings(samples=1, global_photons=10_000_000, caustic_photons=0, final_gather_rays=0, global_gather=20,
                        importance=False)
    render(scene, replace(settings, global_photons=100_000))     # first-call allocations out of the way
    out, peak = traced_peak(scene, settings)
    assert_finite(out)
    assert out.stats.maps.global_map.emitted == 10_000_000
    stored, map_bytes = out.stats.maps.global_map.stored, out.stats.maps.global_map.bytes
    assert 400_000 < stored < 1_000_000 and map_bytes <= 35 * stored
    # measured: 110 MiB peak for 641,000 photons stored (21 MiB of map), 197 MiB before the batches were
    # compacted and the irradiance cache built in chunks; the batches in flight take 20 MB
    batches = 64 * 2 ** 20
    assert peak < 5 * map_bytes + batches, (peak, map_bytes)
    # (a leak of 10 bytes per photon emitted would add 100 MB)


def test_many_gather_rays_are_traced_in_bounded_memory():
    scene = cornell_box(width=32, height=32)
    settings = replace(FAST, samples=16, caustic_photons=0)
    few, few_peak = traced_peak(scene, replace(settings, final_gather_rays=4))
    many, many_peak = traced_peak(scene, replace(settings, final_gather_rays=64))
    assert_finite(many)
    # all 16,384 samples with 64 rays each at once took 240 MB (it grows with the rays); in chunks, 28 MB
    assert many_peak < 2 * few_peak, (few_peak, many_peak)
    assert many.passes["Indirect"].mean() == pytest.approx(few.passes["Indirect"].mean(), rel=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("phase", ["Tracing", "Rendering"])
def test_a_render_cancelled_halfway_stops_promptly_and_the_next_one_is_whole(phase):
    scene = cornell_box(width=128, height=128)
    # 7 photon batches, 16 camera batches
    settings = replace(FAST, samples=16, global_photons=400_000, caustic_photons=0, final_gather_rays=1)
    reference = render(scene, settings)
    asked = []

    def progress(fraction, message):
        if message.startswith(phase) and (phase == "Rendering" and fraction > 0.65 or
                                          phase == "Tracing" and fraction > 0.15):
            asked.append(time.perf_counter())   # halfway through the phase, the user presses Esc
            return False
        return True
    with pytest.raises(Cancelled):
        render(scene, settings, progress)
    stopped = time.perf_counter()
    assert len(asked) == 1 and stopped - asked[0] < 1.0, stopped - asked[0]
    again = render(scene, settings)
    assert_finite(again)
    for name, image in again.passes.items():
        np.testing.assert_array_equal(image, reference.passes[name], err_msg=name)


# --- nonsense settings --------------------------------------------------------------------------

@pytest.mark.parametrize("field, value, words", [
    ("global_photons", -1, "global_photons must be 0 or more"), ("caustic_photons", -100, "caustic_photons"),
    ("samples", 0, "samples must be at least 1"), ("final_gather_rays", -4, "final_gather_rays"),
    ("global_gather", 0, "global_gather"), ("global_gather", 10 ** 8, "global_gather = 100000000"),
    ("caustic_gather", 20_000, "caustic_gather"), ("max_radius", float("inf"), "max_radius"),
    ("samples", 2.5, "samples must be a whole number"), ("global_photons", 1e3 + 0.5, "global_photons"),
    ("max_radius", 1e6, r"max_radius = 1e\+06 is larger than the whole scene"),
])
def test_nonsense_settings_are_refused_by_name_before_any_work(field, value, words):
    calls = []
    with pytest.raises(SettingsError, match=words):
        render(cornell_box(), replace(FAST, **{field: value}), lambda fraction, message: calls.append(message))
    assert calls == []   # nothing traced, nothing rendered


@pytest.mark.parametrize("what, change", [
    ("lens", lambda camera: replace(camera, projection=np.zeros((4, 4)))),
    ("transform", lambda camera: replace(camera, to_world=np.diag([1.0, 0.0, 1.0, 1.0]))),
])
def test_a_camera_that_makes_no_image_is_refused_before_any_work(what, change):
    """(A lens of zero size once failed the render with numpy's singular-matrix error.)"""
    from photon_engine.core import SceneError
    scene = plane_scene([PointLight("Lamp", np.array([1.0, 0.0, 3.0]), np.full(3, 50.0))], width=16, height=16)
    calls = []
    with pytest.raises(SceneError, match=f"camera's {what}"):
        render(replace(scene, camera=change(scene.camera)), FAST, lambda fraction, message: calls.append(message))
    assert calls == []


def test_triangles_naming_no_material_take_the_first_with_a_warning():
    scene = plane_scene([PointLight("Lamp", np.array([1.0, 0.0, 3.0]), np.full(3, 50.0))], width=16, height=16)
    odd = replace(scene, material_index=np.array([0, 7], np.int32))
    out = render(odd, FAST)
    assert_finite(out)
    assert any("'Floor'" in w and "1 triangles name no material" in w for w in out.warnings), out.warnings
    for name, image in light_passes(out).items():
        np.testing.assert_array_equal(image, light_passes(render(scene, FAST))[name], err_msg=name)


def test_a_hit_on_a_sliver_triangle_stays_where_it_is():
    """A 10 x 1e-4 sliver cannot keep a point away from all its edges: its hits are left in place."""
    from photon_engine.core.rays.geometry import Geometry
    positions = np.array([(0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (10.0, 1e-4, 0.0)], np.float32)
    geometry = Geometry(positions, np.array([(0, 1, 2)], np.int32))
    hits = geometry.intersect(np.array([[9.99], [0.5e-5], [1.0]], np.float32), np.array([[0.0], [0.0], [-1.0]],
                                                                                        np.float32))
    assert hits.prim[0] == 0
    point = geometry.hit_points(hits.prim, hits.u, hits.v)
    assert abs(point[0, 0] - 9.99) < 1e-3 and abs(point[1, 0] - 0.5e-5) < 1e-4


def test_seeds_beyond_float_precision_are_whole_numbers():
    from photon_engine.core import Settings
    assert Settings(seed=2 ** 53 + 1).validate().seed == 2 ** 53 + 1
