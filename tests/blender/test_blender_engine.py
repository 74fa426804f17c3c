"""The engine inside Blender: passes reach the compositor and the EXR, export, the command line, errors."""

import math
import os

import numpy as np
import pytest

from conftest import ROOT, run_cli, sample_path
from photon_engine.core.rendering import film
import blend

pytestmark = pytest.mark.blender

SAMPLE = sample_path("cornell_box")  # a file this Blender can read
PASS_NAMES = [name for name, _ in film.PASSES]


def test_every_pass_is_an_output_of_the_render_layers_node(bpy, empty_blend):
    scene = empty_blend
    scene.render.engine = "PHOTON_MAP"
    from photon_engine.blender import compat
    tree = compat.compositor_tree(scene)
    node = tree.nodes.new("CompositorNodeRLayers")
    outputs = {socket.name for socket in node.outputs if socket.enabled}
    # Blender names the Combined output "Image" (with its "Alpha")
    assert {"Image", "Alpha"} <= outputs
    assert set(PASS_NAMES) - {"Combined"} <= outputs


def test_command_line_writes_every_pass_and_a_png(tmp_path):
    out = tmp_path / "box"
    result = run_cli("render", SAMPLE, "-o", str(out), "--set", "render.resolution_percentage=12",
                     "--set", "photon_map.samples=4")
    assert result.returncode == 0, result.stderr + result.stdout
    assert (tmp_path / "box.png").stat().st_size > 1000
    passes = film.passes_from_channels(film.read_exr(tmp_path / "box.exr"), layer="ViewLayer")
    assert set(PASS_NAMES) <= set(passes)
    for name, channels in film.PASSES:
        assert passes[name].shape == (61, 61, len(channels)), name
        assert np.all(np.isfinite(passes[name])), name
    total = np.zeros_like(passes["Direct"])
    for name in film.LIGHT_TERMS:
        total += passes[name]
    np.testing.assert_array_equal(passes["Combined"][..., :3], total)
    assert passes["Direct"].mean() > 0.01


def test_command_line_fails_with_a_one_line_reason(tmp_path):
    missing = run_cli("render", str(tmp_path / "nope.blend"), "-o", str(tmp_path / "x"))
    assert missing.returncode == 2 and f"no such .blend file: {tmp_path / 'nope.blend'}" in missing.stderr
    bad_setting = run_cli("render", SAMPLE, "-o", str(tmp_path / "x"), "--set", "photon_map.nonsense=1")
    assert bad_setting.returncode == 2 and "nonsense" in bad_setting.stderr
    refused = run_cli("render", SAMPLE, "-o", str(tmp_path / "x"), "--set", "photon_map.samples=0",
                      "--set", "render.resolution_percentage=5")
    assert refused.returncode == 2
    assert "samples" in refused.stderr
    # one line, the reason
    for result in (missing, bad_setting, refused):
        assert len(result.stderr.strip().splitlines()) == 1 and result.stderr.startswith("error: ")


def test_a_scene_without_a_camera_ends_with_a_clear_message(bpy, empty_blend, tmp_path):
    blend.add_plane(bpy, empty_blend)
    blend.add_light(bpy, empty_blend, "POINT")
    path = tmp_path / "nocam.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    result = run_cli("render", str(path), "-o", str(tmp_path / "x"), "-q")
    assert result.returncode == 1
    assert "camera" in result.stderr.lower()
    assert result.stderr.strip().splitlines()[-1].startswith("error: ")


def test_a_broken_mesh_renders_without_nan_and_the_warning_names_it(bpy, empty_blend, tmp_path):
    scene = empty_blend
    blend.add_plane(bpy, scene)
    mesh = bpy.data.meshes.new("Broken")
    nan = float("nan")
    mesh.from_pydata([(0, 0, 1), (1, 0, 1), (0, 1, 1), (nan, 0, 1), (1, 1, 1), (0.5, 0.5, 1), (0.5, 0.5, 1)],
                     [], [(0, 1, 2), (3, 4, 2), (4, 5, 6)])
    obj = bpy.data.objects.new("Broken Thing", mesh)
    scene.collection.objects.link(obj)
    blend.add_light(bpy, scene, "POINT", energy=500.0)
    blend.add_camera(bpy, scene)
    blend.small_render(scene, 32, 32, samples=2)
    path = tmp_path / "broken.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    result = run_cli("render", str(path), "-o", str(tmp_path / "broken"))
    assert result.returncode == 0, result.stderr
    assert "Broken Thing" in result.stdout and "NaN" in result.stdout
    passes = film.passes_from_channels(film.read_exr(tmp_path / "broken.exr"))
    for name, image in passes.items():
        assert np.all(np.isfinite(image)), name


def test_a_scene_without_lights_warns_and_still_renders_its_geometry(bpy, empty_blend, tmp_path, capfd):
    scene = empty_blend
    blend.add_plane(bpy, scene, material=blend.diffuse_material(bpy, "Grey", (0.5, 0.5, 0.5)))
    blend.add_camera(bpy, scene)
    blend.small_render(scene, 16, 16, samples=1)
    passes = blend.render_passes(bpy, scene, tmp_path / "dark.exr")
    assert "no lights" in capfd.readouterr().out
    assert np.all(passes["Combined"][..., :3] == 0.0)
    assert np.allclose(passes["Albedo"], 0.5)


# --- export ------------------------------------------------------------------------

def exported(bpy):
    from photon_engine.blender import export
    depsgraph = bpy.context.evaluated_depsgraph_get()
    return export.scene_from_depsgraph(depsgraph)


def test_export_applies_modifiers_instances_and_render_visibility(bpy, empty_blend):
    scene = empty_blend
    grey = blend.diffuse_material(bpy, "Grey", (0.5, 0.5, 0.5))
    red = blend.diffuse_material(bpy, "Red", (0.8, 0.1, 0.1))
    floor = blend.add_plane(bpy, scene, size=2.0, material=grey)
    floor.modifiers.new("Subdivide", "SUBSURF").levels = 2          # 1 quad -> 16 quads -> 32 triangles
    twin = bpy.data.objects.new("Twin", floor.data)                  # same mesh, another place
    twin.location = (5.0, 0.0, 0.0)
    scene.collection.objects.link(twin)
    hidden = blend.add_plane(bpy, scene, name="Hidden", size=1.0)
    hidden.hide_render = True
    slab = blend.add_plane(bpy, scene, name="Two Colours", size=1.0, location=(0.0, 0.0, 3.0))
    slab.data.materials.append(red)
    slab.data.polygons[0].material_index = 1
    blend.add_camera(bpy, scene)
    blend.add_light(bpy, scene, "POINT")
    core_scene, warnings = exported(bpy)
    names = core_scene.object_names
    assert "Hidden" not in names
    counts = {name: int(np.sum(core_scene.object_index == i)) for i, name in enumerate(names)}
    assert counts["Floor"] == 32 and counts["Twin"] == 2  # the twin has no modifier of its own
    assert counts["Two Colours"] == 2
    mats = core_scene.materials
    slab_mat = core_scene.material_index[core_scene.object_index == names.index("Two Colours")]
    assert {mats.names[i] for i in slab_mat} == {"Red"}
    np.testing.assert_allclose(mats.diffuse[slab_mat[0]], (0.8, 0.1, 0.1), rtol=1e-6)
    # world positions: the twin sits 5 m along x from the floor (rebasing shifts both alike)
    pos = core_scene.positions[core_scene.triangles]
    floor_x = pos[core_scene.object_index == names.index("Floor")][..., 0]
    twin_x = pos[core_scene.object_index == names.index("Twin")][..., 0]
    assert twin_x.mean() - floor_x.mean() == pytest.approx(5.0, abs=1e-5)


def test_export_reads_instanced_collections_with_their_own_transforms(bpy, empty_blend):
    scene = empty_blend
    source = bpy.data.collections.new("Source")
    plane = bpy.data.objects.new("Tile", bpy.data.meshes.new("Tile"))
    plane.data.from_pydata([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [], [(0, 1, 2, 3)])
    source.objects.link(plane)
    blend.add_collection_instances(bpy, scene, source, "Instance", [(10.0 * i, 0.0, 0.0) for i in range(3)])
    blend.add_camera(bpy, scene)
    core_scene, _ = exported(bpy)
    # the tile held once, drawn by three instances; copied into the world, three tiles where the empties are
    assert core_scene.triangle_count == 2 and len(core_scene.instances) == 3
    core_scene = core_scene.flattened()
    assert core_scene.triangle_count == 6
    xs = np.sort(core_scene.positions[core_scene.triangles][..., 0].reshape(3, -1).mean(axis=1))
    np.testing.assert_allclose(np.diff(xs), [10.0, 10.0], atol=1e-5)


def test_export_keeps_smooth_flat_and_custom_normals(bpy, empty_blend):
    scene = empty_blend
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8)
    smooth = bpy.context.active_object
    smooth.name = "Smooth"
    bpy.ops.object.shade_smooth()
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8, location=(4, 0, 0))
    flat = bpy.context.active_object
    flat.name = "Flat"
    bpy.ops.object.shade_flat()
    custom = blend.add_plane(bpy, scene, name="Custom", size=1.0, location=(0, 4, 0))
    up_tilted = (0.6, 0.0, 0.8)
    custom.data.normals_split_custom_set([up_tilted] * len(custom.data.loops))
    blend.add_camera(bpy, scene)
    core_scene, _ = exported(bpy)
    names = core_scene.object_names

    def corner_spread(name):
        cn = core_scene.corner_normals[core_scene.object_index == names.index(name)]
        return np.linalg.norm(cn - cn.mean(axis=1, keepdims=True), axis=2).max()
    assert corner_spread("Flat") < 1e-5       # one normal per face
    assert corner_spread("Smooth") > 0.05     # normals vary over a face
    cn = core_scene.corner_normals[core_scene.object_index == names.index("Custom")]
    np.testing.assert_allclose(cn.reshape(-1, 3), np.tile(up_tilted, (cn.size // 3, 1)), atol=1e-4)


@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_camera_rays_pass_through_what_blender_projects_to_each_pixel(bpy, empty_blend, kind):
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector
    from photon_engine.core.rays.camera import RayGenerator

    scene = empty_blend
    cam = blend.add_camera(bpy, scene, location=(1.0, -6.0, 2.0), rotation=(math.radians(80), 0.0, math.radians(8)),
                           ortho_scale=5.0 if kind == "ORTHO" else None, lens=35.0)
    cam.data.shift_x, cam.data.shift_y = 0.12, -0.05
    cam.data.sensor_fit = "VERTICAL"
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 320, 200, 50
    blend.add_plane(bpy, scene)
    core_scene, _ = exported(bpy)
    assert (core_scene.camera.width, core_scene.camera.height) == (160, 100)
    generator = RayGenerator(core_scene.camera)
    rng = np.random.default_rng(0)
    points = rng.uniform((-2, -1, 0), (3, 3, 3), (50, 3))
    for p in points:
        ndc = world_to_camera_view(scene, scene.camera, Vector(p))
        if not (0 < ndc.x < 1 and 0 < ndc.y < 1 and ndc.z > 0):
            continue
        x, y = ndc.x * 160, (1.0 - ndc.y) * 100   # raster y runs down the image
        ray = generator.rays(np.array([x]), np.array([y]))
        o, d = ray.origins[:, 0], ray.directions[:, 0]
        local = p - core_scene.origin - o
        miss = np.linalg.norm(local - np.dot(local, d) * d)
        assert miss < 1e-6 * max(1.0, np.linalg.norm(local)), (p, miss)


def test_lights_export_in_blender_units(bpy, empty_blend):
    scene = empty_blend
    blend.add_camera(bpy, scene)
    blend.add_plane(bpy, scene)
    from photon_engine.blender import compat
    # 200 W, as 100 W at an exposure of 1 where lights have an exposure (Blender 4.2's do not)
    brightness = (dict(energy=100.0, exposure=1.0) if compat.has_property(bpy.types.PointLight, "exposure")
                  else dict(energy=200.0))
    blend.add_light(bpy, scene, "POINT", name="Warm", color=(1.0, 0.5, 0.25), shadow_soft_size=0.2, **brightness)
    blend.add_light(bpy, scene, "SUN", name="Sun", energy=3.0, angle=math.radians(10), rotation=(0.3, 0.0, 0.0))
    blend.add_light(bpy, scene, "AREA", name="Panel", energy=50.0, shape="RECTANGLE", size=2.0, size_y=0.5)
    blend.add_light(bpy, scene, "SPOT", name="Spot", energy=10.0, spot_size=math.radians(40), spot_blend=0.3)
    core_scene, _ = exported(bpy)
    lights = {light.name: light for light in core_scene.lights}
    np.testing.assert_allclose(lights["Warm"].power, [200.0, 100.0, 50.0])
    assert lights["Warm"].radius == pytest.approx(0.2)
    np.testing.assert_allclose(lights["Sun"].irradiance, [3.0, 3.0, 3.0])
    np.testing.assert_allclose(lights["Sun"].direction, [0.0, np.sin(0.3), -np.cos(0.3)], atol=1e-6)
    assert lights["Panel"].area == pytest.approx(1.0)
    np.testing.assert_allclose(lights["Panel"].normal, [0, 0, -1], atol=1e-7)
    assert lights["Spot"].spot_size == pytest.approx(math.radians(40))


def test_the_manifest_passes_blenders_own_validator(bpy):
    import subprocess
    import sys
    tool = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")
    result = subprocess.run([sys.executable, tool, "validate", ROOT], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_repository_root_is_an_extension_package_that_registers(bpy, empty_blend):
    import importlib.util
    import sys
    spec = importlib.util.spec_from_file_location("photon_map_extension", os.path.join(ROOT, "__init__.py"),
                                                  submodule_search_locations=[ROOT])
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    # The package loaded this way is a second copy of the engine: it registers alone, as it would in Blender,
    # and the session's own copy comes back after it (two copies registered would replace each other's classes).
    import photon_engine
    photon_engine.unregister()
    assert not hasattr(empty_blend, "photon_map")
    try:
        module.register()
        module.register()  # twice is harmless
        empty_blend.render.engine = "PHOTON_MAP"
        assert empty_blend.render.engine == "PHOTON_MAP"
        assert hasattr(empty_blend, "photon_map")
        engines = [cls for cls in bpy.types.RenderEngine.__subclasses__()
                   if getattr(cls, "bl_idname", "") == "PHOTON_MAP" and cls.is_registered]
        assert [cls.__module__ for cls in engines] == ["photon_map_extension.photon_engine.blender.engine"]
    finally:
        module.unregister()
        del sys.modules[spec.name]
        photon_engine.register()


def _material_rows(bpy, build):
    from photon_engine.blender.materials import material_row
    mat = bpy.data.materials.new("Probe")
    if mat.node_tree is None:
        mat.use_nodes = True
    tree = mat.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(build(tree).outputs[0], out.inputs["Surface"])
    warnings = []
    return material_row(mat, warnings), warnings


def test_principled_bsdf_becomes_diffuse_under_a_coat_metal_and_glass(bpy, empty_blend):
    def principled(metallic, transmission, level=0.5):
        def build(tree):
            node = tree.nodes.new("ShaderNodeBsdfPrincipled")
            node.inputs["Base Color"].default_value = (0.5, 0.25, 1.0, 1.0)
            node.inputs["Metallic"].default_value = metallic
            node.inputs["Transmission Weight"].default_value = transmission
            node.inputs["Specular IOR Level"].default_value = level
            node.inputs["IOR"].default_value = 1.5
            return node
        return build
    row, _ = _material_rows(bpy, principled(0.0, 0.0))
    np.testing.assert_allclose(row["diffuse"], (0.5, 0.25, 1.0))
    assert row["coat"] == pytest.approx(1.0) and row["coat_ior"] == pytest.approx(1.5, rel=1e-6)
    row, _ = _material_rows(bpy, principled(1.0, 0.0))
    np.testing.assert_allclose(row["specular"], (0.5, 0.25, 1.0))
    assert row["coat"] == 0.0 and max(row["diffuse"]) == 0.0
    row, _ = _material_rows(bpy, principled(0.25, 1.0))
    np.testing.assert_allclose(row["transmission"], (0.375, 0.1875, 0.75))
    np.testing.assert_allclose(row["specular"], (0.125, 0.0625, 0.25))
    row, _ = _material_rows(bpy, principled(0.0, 0.0, level=1.0))
    # twice the IOR's normal-incidence reflectance: F0 = 0.08
    assert ((row["coat_ior"] - 1) / (row["coat_ior"] + 1)) ** 2 == pytest.approx(0.08, rel=1e-6)


def test_glass_glossy_mix_and_unsupported_shaders(bpy, empty_blend):
    def glass(tree):
        node = tree.nodes.new("ShaderNodeBsdfGlass")
        node.inputs["IOR"].default_value = 1.33
        return node
    row, warnings = _material_rows(bpy, glass)
    assert row["transmission"] == pytest.approx((1.0, 1.0, 1.0)) and row["ior"] == pytest.approx(1.33)
    assert not warnings

    def mix(tree):
        node = tree.nodes.new("ShaderNodeMixShader")
        node.inputs[0].default_value = 0.25
        diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
        diffuse.inputs["Color"].default_value = (1, 1, 1, 1)
        glossy = tree.nodes.new("ShaderNodeBsdfGlossy")
        glossy.inputs["Color"].default_value = (1, 1, 1, 1)
        glossy.inputs["Roughness"].default_value = 0.2
        tree.links.new(diffuse.outputs[0], node.inputs[1])
        tree.links.new(glossy.outputs[0], node.inputs[2])
        return node
    row, _ = _material_rows(bpy, mix)
    assert row["diffuse"] == pytest.approx((0.75,) * 3) and row["specular"] == pytest.approx((0.25,) * 3)
    assert row["roughness"] == pytest.approx(0.2)

    def toon(tree):
        node = tree.nodes.new("ShaderNodeBsdfToon")
        node.inputs["Color"].default_value = (0.2, 0.4, 0.6, 1)
        return node
    row, warnings = _material_rows(bpy, toon)
    assert row["diffuse"] == pytest.approx((0.2, 0.4, 0.6))
    assert any("Probe" in w and "Toon" in w for w in warnings)
