"""Bad input is repaired or refused with a message that names what is wrong; no NaN reaches a pass."""

import re

import numpy as np
import pytest

from photon_engine.core import (Camera, PointLight, SceneBuilder, SceneError, Settings, SettingsError, render,
                                validate)
from photon_engine.core.rendering import film
from photon_engine.core.rays.camera import look_at, perspective
from photon_engine.core.scene import MaterialRow, Materials
from scenes import plane_scene, quad


def broken_scene():
    """A floor, plus an object 'Broken' with NaN and infinite vertices and zero-area triangles."""
    b = SceneBuilder()
    v, f = quad(5.0)
    b.add_mesh("Floor", v, f)
    nan = np.nan
    vertices = np.array([(0, 0, 1), (1, 0, 1), (0, 1, 1),        # a good triangle
                         (nan, 0, 1), (1, 1, 1), (0, 2, 1),      # a NaN corner
                         (np.inf, 0, 1), (2, 2, 1), (1, 2, 1),   # an infinite corner
                         (0, 0, 2), (1, 1, 2), (2, 2, 2),        # collinear: zero area
                         (3, 3, 3), (3, 3, 3), (4, 4, 3)])       # two coincident corners
    b.add_mesh("Broken", vertices, np.arange(15).reshape(5, 3))
    cam = Camera(look_at((0, -6, 4), (0, 0, 0)), perspective(np.radians(60), 48, 32), 48, 32)
    light = PointLight("Lamp", np.array([0.0, 0.0, 4.0]), np.full(3, 100.0))
    return b.build(camera=cam, lights=[light])


def test_nan_vertices_and_zero_area_triangles_are_dropped_with_a_warning_naming_the_object():
    out = render(broken_scene(), Settings(samples=4))
    named = [w for w in out.warnings if "'Broken'" in w]
    assert len(named) == 1, out.warnings
    assert "2 with NaN, infinite or missing vertices" in named[0] and "2 of zero area" in named[0]
    assert not any("'Floor'" in w for w in out.warnings)
    for name, image in out.passes.items():
        assert np.all(np.isfinite(image)), name
    # the floor is still lit: the render went on
    assert out.passes["Direct"].mean() > 0.01


def test_validate_keeps_the_good_triangles():
    scene, _ = validate(broken_scene())
    assert scene.triangle_count == 2 + 1  # the floor's two and Broken's one good triangle


def test_bad_shading_normals_are_replaced_by_face_normals():
    b = SceneBuilder()
    v, f = quad(5.0)
    normals = np.full((2, 3, 3), np.nan)
    b.add_mesh("Odd Normals", v, f, corner_normals=normals)
    scene = b.build(camera=plane_scene([]).camera, lights=[PointLight("L", np.array([0, 0, 3.0]), np.ones(3))])
    out = render(scene, Settings(samples=1))
    assert any("'Odd Normals'" in w and "normals" in w for w in out.warnings)
    assert np.all(np.isfinite(out.passes["Normal"]))
    assert out.passes["Direct"].mean() > 0.0


def test_a_scene_without_a_camera_is_refused_with_a_clear_message():
    scene = plane_scene([PointLight("L", np.array([0, 0, 3.0]), np.ones(3))])
    from dataclasses import replace
    with pytest.raises(SceneError, match="no camera"):
        render(replace(scene, camera=None), Settings())


def test_a_scene_without_lights_renders_black_light_passes_and_says_why():
    out = render(plane_scene([]), Settings(samples=1))
    assert any("no lights" in w for w in out.warnings)
    for name in film.LIGHT_TERMS:
        assert np.all(out.passes[name] == 0.0)
    assert np.all(out.passes["Albedo"] > 0.0)  # the geometry passes are still there


def test_lights_with_zero_or_nan_power_are_skipped_by_name():
    lights = [PointLight("Dark", np.array([0, 0, 3.0]), np.zeros(3)),
              PointLight("Broken Lamp", np.array([np.nan, 0, 3.0]), np.ones(3)),
              PointLight("Good", np.array([0, 0, 3.0]), np.full(3, 10.0))]
    out = render(plane_scene(lights), Settings(samples=1))
    assert any("'Dark'" in w and "zero power" in w for w in out.warnings)
    assert any("'Broken Lamp'" in w for w in out.warnings)
    assert out.stats.lights == 1


@pytest.mark.parametrize("field, value, words", [
    ("samples", 0, "samples"), ("global_photons", -5, "global_photons"), ("max_radius", -1.0, "max_radius"),
    ("max_depth", 0, "max_depth"), ("samples", float("nan"), "samples"), ("filter_width", 1e9, "filter_width"),
])
def test_nonsense_settings_are_refused_before_any_work(field, value, words):
    settings = Settings(**{field: value})
    with pytest.raises(SettingsError, match=words):
        render(broken_scene(), settings)


def test_materials_whose_reflectances_sum_past_one_are_scaled_with_a_warning():
    b = SceneBuilder()
    m = b.material("Too Bright", diffuse=(0.9, 0.9, 0.9), specular=(0.5, 0.0, 0.0))
    v, f = quad(5.0)
    b.add_mesh("Floor", v, f, material=m)
    scene, warnings = validate(b.build(camera=plane_scene([]).camera, lights=[]))
    assert any("'Too Bright'" in w and "exceeds 1" in w for w in warnings)
    total = scene.materials.diffuse + scene.materials.specular + scene.materials.transmission
    assert np.all(total <= 1.0 + 1e-6)


def test_a_misspelled_material_field_is_refused_not_ignored():
    with pytest.raises(TypeError, match="difuse"):
        MaterialRow(name="Typo", difuse=(0.5, 0.5, 0.5))
    with pytest.raises(TypeError, match="'Typo'.*'roughnes'"):
        SceneBuilder().material("Typo", diffuse=(0.5, 0.5, 0.5), roughnes=0.2)
    with pytest.raises(TypeError, match="MaterialRow records"):
        Materials.build([dict(name="Plain", diffuse=(0.5, 0.5, 0.5))])


def test_a_material_row_states_each_default_once_and_the_table_holds_them():
    table = Materials.build([MaterialRow(name="Plain"), MaterialRow(name="Red", diffuse=(1.0, 0.0, 0.0))])
    assert table.names == ("Plain", "Red")
    np.testing.assert_array_equal(table.diffuse, np.float32([[0.8, 0.8, 0.8], [1.0, 0.0, 0.0]]))
    assert table.roughness.tolist() == [0.5, 0.5] and table.texture.tolist() == [-1, -1]
    # a table made without its optional columns holds the rows' defaults
    bare = Materials(names=("A",), diffuse=table.diffuse[:1], specular=table.specular[:1],
                     transmission=table.transmission[:1], emission=table.emission[:1], ior=table.ior[:1],
                     roughness=table.roughness[:1], coat=table.coat[:1], coat_ior=table.coat_ior[:1])
    for name in ("texture", "normal_strength", "uv_map", "alpha", "mix_with", "multiscatter"):
        np.testing.assert_array_equal(getattr(bare, name), getattr(table, name)[:1])


@pytest.mark.parametrize("phase", ["Tracing", "Rendering"])
def test_a_cancelled_render_stops_at_the_next_batch(phase):
    from photon_engine.core import Cancelled
    from photon_engine.core.kernels.threads import WORKERS
    calls = []

    def progress(fraction, message):
        calls.append(message)
        return not message.startswith(phase)  # the user pressed Esc during this phase
    scene = plane_scene([PointLight("L", np.array([0, 0, 3.0]), np.ones(3))], width=256, height=256)
    with pytest.raises(Cancelled):
        render(scene, Settings(samples=64, global_photons=2_000_000), progress)
    in_phase = [m for m in calls if m.startswith(phase)]
    # 31 photon batches, 256 camera batches: the cancel is seen after one of
    # them, and only the few already queued on the threads may still report
    assert 1 <= len(in_phase) <= 1 + 2 * WORKERS, calls


@pytest.mark.parametrize("field, value, shown", [
    ("global_photons", -5, "-5"), ("caustic_photons", -1, "-1"), ("samples", 0, "0"),
    ("max_radius", float("nan"), "nan"), ("max_radius", -0.5, "-0.5"), ("filter_width", float("inf"), "inf"),
    ("time_limit", -2.0, "-2.0"), ("global_gather", 0, "0"), ("caustic_gather", 20_000, "20000"),
    ("max_depth", 0, "0"), ("passes", -3, "-3"), ("final_gather_rays", -4, "-4"), ("seed", 1.5, "1.5"),
    ("samples", "8", "'8'"), ("samples", None, "None"), ("global_photons", 2 ** 70, str(2 ** 70)),
])
def test_a_refused_setting_is_named_with_the_value_it_was_given(field, value, shown):
    with pytest.raises(SettingsError) as refused:
        render(broken_scene(), Settings(**{field: value}))
    message = str(refused.value)
    # the setting's name, then the value as given (not a clamped or converted one)
    assert re.search(rf"\b{field}\b.*(?<![\w.]){re.escape(shown)}(?![\w.])", message), message


def stained_scene():
    """A floor painted with an image of NaN and infinite texels beside good ones, lit by a lamp and by a panel
    whose emission image holds NaN, infinite and negative radiance; a ball whose roughness image is NaN."""
    from photon_engine.core.scene import TEXTURE_DIFFUSE
    from scenes import icosphere
    nan, inf = np.nan, np.inf
    b = SceneBuilder()
    stains = np.array([[[0.5, 0.5, 0.5], [nan, 0.2, 0.2]], [[inf, 0.1, 0.1], [0.3, -inf, 0.3]]], np.float32)
    floor = b.material("Painted Floor", diffuse=(1.0,) * 3, texture=b.texture("Stains", stains, "CLOSEST"),
                       texture_use=TEXTURE_DIFFUSE)
    v, f = quad(3.0)
    b.add_mesh("Floor", v, f, material=floor, uv=(v[f][..., :2] + 3.0) / 6.0)
    glow = np.array([[[2.0, 2.0, 2.0], [inf, 1.0, 1.0], [nan, 1.0, 1.0], [-4.0, 1.0, 1.0]]], np.float32)
    panel = b.material("Glowing Panel", emission=(1.0,) * 3, emission_texture=b.texture("Glow", glow, "CLOSEST"))
    v, f = quad(0.5, z=2.0)
    b.add_mesh("Panel", v, f[:, ::-1], material=panel, uv=(v[f[:, ::-1]][..., :2] + 0.5))
    rough = np.full((2, 2, 3), np.nan, np.float32)
    ball = b.material("Rough Ball", diffuse=(0.2,) * 3, specular=(0.6,) * 3, roughness=0.3,
                      roughness_texture=b.texture("Roughness", rough, "LINEAR"))
    v, f = icosphere(0.5, (0.8, 0.0, 0.5), subdivisions=2)
    b.add_mesh("Ball", v, f, material=ball, uv=np.full((len(f), 3, 2), 0.5))
    cam = Camera(look_at((0, -5, 3), (0, 0, 0.5)), perspective(np.radians(50), 32, 32), 32, 32)
    return b.build(camera=cam, lights=[PointLight("Lamp", np.array([0.0, -1.0, 3.0]), np.full(3, 60.0))])


def test_nan_and_infinite_texels_are_black_with_a_warning_naming_the_image_and_its_material():
    out = render(stained_scene(), Settings(global_photons=20_000, caustic_photons=5_000, samples=2,
                                           final_gather_rays=2))
    for image, material, texels in (("Stains", "Painted Floor", 3), ("Glow", "Glowing Panel", 2),
                                    ("Roughness", "Rough Ball", 4)):
        named = [w for w in out.warnings if f"Image '{image}'" in w and "not finite" in w]
        assert len(named) == 1, out.warnings
        assert f"material '{material}'" in named[0] and f"{texels} texels" in named[0], named[0]
    assert any("Image 'Glow'" in w and "negative radiance" in w for w in out.warnings), out.warnings
    for name, image in out.passes.items():
        assert np.all(np.isfinite(image)), name
    # the render went on: the floor is lit and the panel glows
    assert out.passes["Direct"].mean() > 0.01 and out.passes["Emission"].max() > 0.5
