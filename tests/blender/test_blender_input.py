"""Hard cases of Blender input: a furnace inside a Blender sphere, the box far from the origin, odd objects and
lights, nonsense settings on the command line (the core's hard cases are tests/core/test_hard_cases.py)."""

import numpy as np
import pytest

from photon_engine.core import validate
from scenes import assert_alike, block_means


@pytest.mark.blender
@pytest.mark.slow
def test_a_camera_inside_a_blender_sphere_sees_the_closed_form_of_its_furnace(bpy, empty_blend, tmp_path):
    """The camera and a point light at the centre of a closed diffuse sphere (its normals outwards, so the
    camera sees its back faces): every bounce adds rho of the last, L = rho P / (4 pi^2 R^2 (1 - rho))."""
    import blend
    scene = empty_blend
    rho, power, radius = 0.5, 100.0, 1.0
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=5, radius=radius, location=(0.0, 0.0, 0.0))
    sphere = bpy.context.active_object
    sphere.data.materials.append(blend.diffuse_material(bpy, "Wall", (rho, rho, rho)))
    blend.add_light(bpy, scene, "POINT", location=(0.0, 0.0, 0.0), energy=power, shadow_soft_size=0.0)
    blend.add_camera(bpy, scene, location=(0.0, 0.0, 0.0), rotation=(1.2, 0.0, 0.3), lens=20.0)
    blend.small_render(scene, 24, 24, samples=8)
    scene.photon_map.global_photons = 200_000
    scene.photon_map.max_depth = 64
    passes = blend.render_passes(bpy, scene, tmp_path / "inside.exr")
    for name, image in passes.items():
        assert np.all(np.isfinite(image)), name
    expected = rho * power / (4 * np.pi ** 2 * radius ** 2 * (1 - rho))
    assert passes["Combined"][..., 0].mean() == pytest.approx(expected, rel=0.03)
    assert passes["Direct"][..., 0].mean() == pytest.approx(expected * (1 - rho), rel=0.03)


@pytest.mark.blender
@pytest.mark.slow
def test_the_cornell_box_in_blender_moved_1e5_away_renders_as_at_home(bpy, tmp_path):
    import blend
    import make_samples

    def passes_of(offset, seed=0):
        scene = make_samples.cornell_box(resolution=32)
        for obj in scene.objects:
            obj.location = (obj.location[0] + offset, obj.location[1] + offset, obj.location[2] + offset)
        scene.photon_map.samples = 4
        scene.photon_map.global_photons = 20_000
        scene.photon_map.final_gather_rays = 2
        scene.photon_map.seed = seed
        return blend.render_passes(bpy, scene, tmp_path / f"box_{offset}_{seed}.exr")
    home, other_seed, far = passes_of(0.0), passes_of(0.0, seed=1), passes_of(1e5)
    for name, image in far.items():
        assert np.all(np.isfinite(image)), name
    for name in ("Direct", "Indirect", "Combined"):
        noise = float(np.sqrt(np.mean((block_means(home[name], 8) - block_means(other_seed[name], 8)) ** 2)))
        assert_alike(far[name][..., :3], home[name][..., :3], noise, what=name)


@pytest.mark.blender
def test_the_command_line_refuses_nonsense_settings_by_name(tmp_path):
    from conftest import run_cli, sample_path
    sample = sample_path("cornell_box")  # a file this Blender can read
    small = ("--set", "render.resolution_percentage=5")
    negative = run_cli("render", sample, "-o", str(tmp_path / "a"), "--set", "photon_map.global_photons=-5", *small)
    assert negative.returncode != 0 and "global_photons" in negative.stderr
    wide = run_cli("render", sample, "-o", str(tmp_path / "b"), "--set", "photon_map.max_radius=1e6", *small)
    assert wide.returncode != 0 and "max_radius" in wide.stderr and "larger than the whole scene" in wide.stderr
    assert "Tracing" not in wide.stdout + wide.stderr
    assert not list(tmp_path.iterdir())


@pytest.mark.blender
def test_odd_blender_input_is_skipped_by_name_and_the_rest_renders(bpy, empty_blend, tmp_path, recwarn):
    """Infinite vertices, an object scaled flat, an area light of size 0, a light of negative power."""
    import blend
    scene = empty_blend
    blend.add_plane(bpy, scene, material=blend.diffuse_material(bpy, "Grey", (0.5, 0.5, 0.5)))
    mesh = bpy.data.meshes.new("Infinite")
    inf = float("inf")
    mesh.from_pydata([(0, 0, 1), (1, 0, 1), (inf, 1, 1), (0, 1, 1)], [], [(0, 1, 2), (0, 2, 3), (0, 1, 3)])
    scene.collection.objects.link(bpy.data.objects.new("Infinite Thing", mesh))
    blend.add_plane(bpy, scene, name="Squashed", size=2.0, location=(2.0, 0.0, 1.0)).scale = (0.0, 1.0, 1.0)
    blend.add_light(bpy, scene, "AREA", name="No Size", size=0.0, energy=100.0)
    blend.add_light(bpy, scene, "POINT", name="Negative", energy=-100.0)
    blend.add_light(bpy, scene, "POINT", name="Good", energy=500.0)
    blend.add_camera(bpy, scene)
    blend.small_render(scene, 32, 32, samples=2)
    from photon_engine.blender import export
    core_scene, warnings = export.scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    _, repaired = validate(core_scene)
    for name, words in (("Infinite Thing", "infinite"), ("Squashed", "zero area"), ("No Size", "zero size"),
                        ("Negative", "negative power")):
        assert any(f"'{name}'" in w and words in w for w in warnings + repaired), (name, warnings + repaired)
    passes = blend.render_passes(bpy, scene, tmp_path / "odd.exr")
    for name, image in passes.items():
        assert np.all(np.isfinite(image)), name
    assert passes["Direct"].mean() > 0.05
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]   # no numpy noise on the console
