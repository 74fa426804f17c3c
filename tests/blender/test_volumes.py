"""A Blender scene's volumes reach the core's media records: each volume shader node's coefficients as Cycles
computes them (svm/closure.h, the formulas written out here), mixed and added; the faces of a material with
only a Volume output as a medium's boundary, not as triangles; a material with a Surface and a Volume
filled with its medium; the world's Volume everywhere; and what is not modelled named in a warning."""

import math

import numpy as np
import pytest

import blend
import node_grid

pytestmark = pytest.mark.blender


def export(bpy):
    from photon_engine.blender import export as module
    return module.scene_from_depsgraph(bpy.context.evaluated_depsgraph_get(), bake=False)


def warned(warnings, *words):
    return [w for w in warnings if all(word in w for word in words)]


def new_material(bpy, name):
    material = bpy.data.materials.new(name)
    if material.node_tree is None:          # (Blender before 5.0 makes materials without nodes)
        material.use_nodes = True
    material.node_tree.nodes.clear()
    material.node_tree.nodes.new("ShaderNodeOutputMaterial")
    return material


def node(tree, node_type, **inputs):
    """A new node of `node_type` in `tree`, its inputs set (a colour given as RGB)."""
    made = tree.nodes.new(node_type)
    for key, value in inputs.items():
        socket = made.inputs[key]
        socket.default_value = (*value, 1.0) if socket.type == "RGBA" else value
    return made


def output(tree, name):
    return tree.get_output_node("CYCLES").inputs[name]


def volume_material(bpy, name, node_type, surface=None, **inputs):
    """A material of one node of `node_type` on its Volume output (and a Diffuse BSDF of colour `surface`
    on its Surface, when given); the material and the node."""
    material = new_material(bpy, name)
    tree = material.node_tree
    volume = node(tree, node_type, **inputs)
    tree.links.new(volume.outputs[0], output(tree, "Volume"))
    if surface is not None:
        tree.links.new(node(tree, "ShaderNodeBsdfDiffuse", Color=surface).outputs[0], output(tree, "Surface"))
    return material, volume


def scene_with_cube(bpy, material, name="Fog Cube", location=(0.0, 0.0, 0.0)):
    """The current scene (with a camera added when it has none) and a cube of `material` in it (side 1,
    its bottom at location's z)."""
    import make_samples
    scene = bpy.context.scene
    if scene.camera is None:
        blend.add_camera(bpy, scene)
    return scene, make_samples.box_object(name, (1.0, 1.0, 1.0), location, 0.0, material, scene)


def medium_of(core_scene, name):
    media = core_scene.media
    assert media is not None and name in media.names, (name, None if media is None else media.names)
    return media.names.index(name)


def coefficients(bpy, material):
    """(scattering, absorption, emission, anisotropy, warnings) of the medium of `material` on a cube."""
    scene_with_cube(bpy, material)
    core_scene, warnings = export(bpy)
    m = medium_of(core_scene, material.name)
    media = core_scene.media
    return media.scattering[m], media.absorption[m], media.emission[m], float(media.anisotropy[m]), warnings


def test_principled_volume(bpy, empty_blend):
    color, density, absorption_color = np.array([0.2, 0.5, 1.3]), 2.5, np.array([0.3, 0.64, 1.2])
    material, _ = volume_material(bpy, "Fog", "ShaderNodeVolumePrincipled", Color=tuple(color), Density=density,
                                  **{"Absorption Color": tuple(absorption_color), "Anisotropy": 0.4,
                                     "Emission Strength": 1.5, "Emission Color": (1.0, 0.5, 0.25)})
    s, a, e, g, warnings = coefficients(bpy, material)
    assert np.allclose(s, color * density, rtol=1e-6)
    expected = np.maximum(1.0 - color, 0.0) * np.maximum(1.0 - np.sqrt(absorption_color), 0.0) * density
    assert np.allclose(a, expected, rtol=1e-6, atol=1e-7)
    assert np.allclose(e, 1.5 * np.array([1.0, 0.5, 0.25]), rtol=1e-6)      # (not times the density)
    assert g == pytest.approx(0.4, rel=1e-6)
    assert not warned(warnings, "'Fog'")


def test_principled_volume_blackbody_emission_takes_the_colour_of_cycles_blackbody_node(bpy, tmp_path):
    """Emission Strength x Emission Color plus Blackbody Tint x the Stefan-Boltzmann intensity x the black
    body's colour, that colour as Cycles renders a Blackbody node of the same temperature."""
    kelvin, intensity, tint = 3000.0, 0.7, np.array([1.0, 0.8, 0.6])

    def blackbody(nodes, links, vector):
        made = nodes.new("ShaderNodeBlackbody")
        made.inputs[0].default_value = kelvin
        return made.outputs[0]
    scene = node_grid.grid(bpy, blackbody, size=2)
    color = node_grid.cycles(bpy, scene, tmp_path).reshape(-1, 3).mean(axis=0)
    material, _ = volume_material(bpy, "Flame", "ShaderNodeVolumePrincipled", Density=0.0,
                                  **{"Emission Strength": 0.5, "Emission Color": (0.2, 0.4, 0.6),
                                     "Blackbody Intensity": intensity, "Blackbody Tint": tuple(tint),
                                     "Temperature": kelvin})
    _, _, e, _, _ = coefficients(bpy, material)
    power = 5.670373e-8 * 1e-6 / math.pi * ((1.0 - intensity) + intensity * kelvin ** 4)
    expected = 0.5 * np.array([0.2, 0.4, 0.6]) + tint * power * color
    assert np.allclose(e, expected, rtol=1e-3)


@pytest.mark.parametrize("density", [1.7, -2.0])
def test_volume_scatter_and_volume_absorption(bpy, empty_blend, density):
    color = np.array([0.9, 0.4, 1.2])
    d = max(density, 0.0)
    material, _ = volume_material(bpy, "Smoke", "ShaderNodeVolumeScatter", Color=tuple(color), Density=density,
                                  Anisotropy=-0.3)
    s, a, e, g, _ = coefficients(bpy, material)
    assert np.allclose(s, color * d) and np.all(a == 0.0) and np.all(e == 0.0)
    assert g == pytest.approx(-0.3 if d > 0 else 0.0, rel=1e-6)
    material, _ = volume_material(bpy, "Ink", "ShaderNodeVolumeAbsorption", Color=tuple(color), Density=density)
    s, a, e, g, _ = coefficients(bpy, material)
    # (1 - Color, unclamped, as Cycles: a negative absorption is the core's to repair)
    assert np.all(s == 0.0) and np.allclose(a, (1.0 - color) * d, rtol=1e-6) and np.all(e == 0.0)


def test_emission_in_a_volume(bpy, empty_blend):
    material, _ = volume_material(bpy, "Glow", "ShaderNodeEmission", Color=(0.5, 0.25, 1.0), Strength=3.0)
    s, a, e, _, _ = coefficients(bpy, material)
    assert np.all(s == 0.0) and np.all(a == 0.0) and np.allclose(e, [1.5, 0.75, 3.0])


def test_volume_coefficients(bpy, empty_blend):
    if not hasattr(bpy.types, "ShaderNodeVolumeCoefficients"):
        pytest.skip("this Blender has no Volume Coefficients node")
    material, _ = volume_material(bpy, "Water", "ShaderNodeVolumeCoefficients",
                                  **{"Scatter Coefficients": (0.1, 0.2, 0.3),
                                     "Absorption Coefficients": (0.4, 0.05, 0.01),
                                     "Emission Coefficients": (0.0, 0.5, 0.0), "Anisotropy": 0.8})
    s, a, e, g, _ = coefficients(bpy, material)
    assert np.allclose(s, [0.1, 0.2, 0.3]) and np.allclose(a, [0.4, 0.05, 0.01]) and np.allclose(e, [0.0, 0.5, 0.0])
    assert g == pytest.approx(0.8, rel=1e-6)


def test_a_phase_other_than_henyey_greenstein_is_named_and_rendered_as_one(bpy, empty_blend):
    material, scatter = volume_material(bpy, "Haze", "ShaderNodeVolumeScatter", Anisotropy=0.5)
    if not hasattr(scatter, "phase"):
        pytest.skip("this Blender's Volume Scatter has no phase functions but Henyey-Greenstein")
    scatter.phase = "RAYLEIGH"
    _, _, _, g, warnings = coefficients(bpy, material)
    assert warned(warnings, "Material 'Haze'", "Rayleigh", "Henyey-Greenstein") and g == 0.0
    scatter.phase = "DRAINE"
    _, _, _, g, warnings = coefficients(bpy, material)
    assert warned(warnings, "Material 'Haze'", "Draine") and g == pytest.approx(0.5)


def test_mix_and_add_shaders_weigh_and_sum_the_closures(bpy, empty_blend):
    """Mix (factor 0.3, and 1.4 clamped to 1) of a Volume Scatter and an Add of a Volume Absorption and
    another Volume Scatter: coefficients summed by their weights, g the scattering-weighted mean."""
    material = new_material(bpy, "Mixed")
    tree = material.node_tree
    first = node(tree, "ShaderNodeVolumeScatter", Color=(1.0, 1.0, 1.0), Density=2.0, Anisotropy=0.6)
    absorb = node(tree, "ShaderNodeVolumeAbsorption", Color=(0.5, 0.5, 0.0), Density=1.0)
    second = node(tree, "ShaderNodeVolumeScatter", Color=(0.5, 0.5, 0.5), Density=4.0, Anisotropy=-0.2)
    add = tree.nodes.new("ShaderNodeAddShader")
    tree.links.new(absorb.outputs[0], add.inputs[0])
    tree.links.new(second.outputs[0], add.inputs[1])
    mix = tree.nodes.new("ShaderNodeMixShader")
    tree.links.new(first.outputs[0], mix.inputs[1])
    tree.links.new(add.outputs[0], mix.inputs[2])
    tree.links.new(mix.outputs[0], output(tree, "Volume"))
    for f in (0.3, 1.4):
        mix.inputs[0].default_value = f
        w = min(f, 1.0)
        s, a, _, g, _ = coefficients(bpy, material)
        s1, s2 = (1.0 - w) * 2.0 * np.ones(3), w * 0.5 * 4.0 * np.ones(3)
        assert np.allclose(s, s1 + s2) and np.allclose(a, w * np.array([0.5, 0.5, 1.0]))
        assert g == pytest.approx((s1.mean() * 0.6 + s2.mean() * -0.2) / (s1.mean() + s2.mean()), rel=1e-6)


def test_a_mix_factor_from_nodes_is_named_and_its_own_value_used(bpy, empty_blend):
    material = new_material(bpy, "Patchy")
    tree = material.node_tree
    mix = tree.nodes.new("ShaderNodeMixShader")
    mix.inputs[0].default_value = 0.25
    tree.links.new(tree.nodes.new("ShaderNodeTexNoise").outputs[0], mix.inputs[0])
    tree.links.new(node(tree, "ShaderNodeVolumeScatter", Color=(1.0, 1.0, 1.0)).outputs[0], mix.inputs[2])
    tree.links.new(mix.outputs[0], output(tree, "Volume"))
    s, _, _, _, warnings = coefficients(bpy, material)
    assert np.allclose(s, 0.25)
    assert warned(warnings, "Material 'Patchy'", "Mix Shader", "node graph", "0.25")


def test_a_density_from_nodes_varies_and_a_colour_from_nodes_is_named_and_taken_as_constant(bpy, empty_blend):
    """A Noise texture's Density becomes the medium's density program (its coefficients those at density 1);
    the Color from an Attribute node is named, its socket's value taken."""
    material, volume = volume_material(bpy, "Cloud", "ShaderNodeVolumePrincipled", Density=3.0)
    tree = material.node_tree
    tree.links.new(tree.nodes.new("ShaderNodeTexNoise").outputs[0], volume.inputs["Density"])
    tree.links.new(tree.nodes.new("ShaderNodeAttribute").outputs["Color"], volume.inputs["Color"])
    scene_with_cube(bpy, material)
    core_scene, warnings = export(bpy)
    m = medium_of(core_scene, material.name)
    media = core_scene.media
    assert np.allclose(media.scattering[m], 0.5)
    program = media.density[m]
    assert isinstance(program, int) and core_scene.textures.info[program, 5] == 3      # (PROGRAM)
    assert not warned(warnings, "the Density")
    assert warned(warnings, "Material 'Cloud'", "the Color of its Principled Volume", "constant", "only its Density")
    # the cube's density is sampled from it: the Noise's values, within [0, 1], varying
    from photon_engine.core.media.baking import densities_of
    from photon_engine.core.scene.records import validate
    grid = densities_of(validate(core_scene)[0])[m]
    assert grid.values.min() >= 0.0 and grid.values.max() <= 1.0 and grid.values.std() > 0.02


def test_a_density_from_nodes_in_the_worlds_volume_is_named_and_taken_as_constant(bpy, empty_blend):
    world = bpy.data.worlds.new("Hazy")
    bpy.context.scene.world = world
    if world.node_tree is None:
        world.use_nodes = True
    tree = world.node_tree
    volume = node(tree, "ShaderNodeVolumeScatter", Density=0.2)
    tree.links.new(tree.nodes.new("ShaderNodeTexNoise").outputs[0], volume.inputs["Density"])
    tree.links.new(volume.outputs[0], tree.get_output_node("CYCLES").inputs["Volume"])
    if bpy.context.scene.camera is None:
        blend.add_camera(bpy, bpy.context.scene)
    core_scene, warnings = export(bpy)
    m = core_scene.media.world
    assert core_scene.media.density[m] is None
    assert np.allclose(core_scene.media.scattering[m], 0.8 * 0.2)
    assert warned(warnings, "World 'Hazy'", "the Density of its Volume Scatter", "only inside a mesh", "0.2")


def test_a_shader_that_is_no_volume_shader_on_the_volume_output_is_named(bpy, empty_blend):
    material, _ = volume_material(bpy, "Odd", "ShaderNodeBsdfDiffuse")
    _, _, _, _, warnings = coefficients(bpy, material)
    assert warned(warnings, "Material 'Odd'", "Diffuse BSDF", "adds nothing")


def test_a_volume_only_cube_is_a_boundary_in_world_space_not_triangles(bpy, empty_blend):
    material, _ = volume_material(bpy, "Fog", "ShaderNodeVolumeScatter")
    scene, _ = scene_with_cube(bpy, material)
    blend.add_plane(bpy, scene, material=blend.diffuse_material(bpy, "Grey", (0.5, 0.5, 0.5)))
    scene_with_cube(bpy, blend.diffuse_material(bpy, "Solid", (0.5, 0.5, 0.5)), "Solid Cube", (3.0, 0.0, 0.0))
    cube = bpy.data.objects["Fog Cube"]
    cube.location = (0.5, -1.0, 2.0)
    cube.scale = (2.0, 1.0, 1.0)
    core_scene, warnings = export(bpy)
    media = core_scene.media
    assert len(core_scene.triangles) == 2 + 12                  # the plane's and the solid cube's
    assert "Fog" not in core_scene.materials.names
    assert len(media.boundary_triangles) == 12 and np.all(media.boundary_medium == medium_of(core_scene, "Fog"))
    assert {core_scene.object_names[o] for o in media.boundary_object} == {"Fog Cube"}
    corners = media.boundary_positions.astype(np.float64) + core_scene.origin
    assert np.allclose(corners.min(axis=0), [-0.5, -1.5, 2.0], atol=1e-5)
    assert np.allclose(corners.max(axis=0), [1.5, -0.5, 3.0], atol=1e-5)
    assert not warned(warnings, "volume")
    _assert_faces_point_out(media)


def _assert_faces_point_out(media):
    """Every boundary triangle's front (its winding's normal) faces away from its box's centre."""
    corners = media.boundary_positions.astype(np.float64)[media.boundary_triangles]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    middle = corners.mean(axis=1)
    for box in np.unique(media.boundary_object):
        at = media.boundary_object == box
        centre = 0.5 * (corners[at].reshape(-1, 3).min(axis=0) + corners[at].reshape(-1, 3).max(axis=0))
        assert np.all((normal[at] * (middle[at] - centre)).sum(axis=1) > 0.0)


def test_a_mirrored_volume_cube_still_enters_by_its_fronts(bpy, empty_blend):
    material, _ = volume_material(bpy, "Fog", "ShaderNodeVolumeScatter")
    _, cube = scene_with_cube(bpy, material)
    cube.scale = (-1.0, 1.0, 1.0)
    core_scene, _ = export(bpy)
    assert len(core_scene.media.boundary_triangles) == 12
    _assert_faces_point_out(core_scene.media)


def test_a_surface_with_a_volume_holds_the_medium_inside(bpy, empty_blend):
    material, _ = volume_material(bpy, "Milky", "ShaderNodeVolumeScatter", surface=(0.9, 0.9, 0.9),
                                  Color=(0.8, 0.8, 0.8), Density=0.5)
    scene_with_cube(bpy, material)
    core_scene, warnings = export(bpy)
    media = core_scene.media
    index = core_scene.materials.names.index("Milky")
    assert len(core_scene.triangles) == 12 and np.all(core_scene.material_index == index)
    assert media.material_medium[index] == medium_of(core_scene, "Milky")
    assert np.allclose(media.scattering[media.material_medium[index]], 0.4)
    assert len(media.boundary_triangles) == 0 and not warned(warnings, "volume")


def test_a_mirrored_surface_with_a_volume_still_faces_out(bpy, empty_blend):
    """A surface that holds a medium is entered by its fronts: mirrored, its winding is reversed with it."""
    material, _ = volume_material(bpy, "Milky", "ShaderNodeVolumeScatter", surface=(0.9, 0.9, 0.9))
    _, cube = scene_with_cube(bpy, material)
    cube.scale = (-1.0, 1.0, 1.0)
    core_scene, _ = export(bpy)
    corners = core_scene.positions.astype(np.float64)[core_scene.triangles]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    outward = corners.mean(axis=1) - corners.reshape(-1, 3).mean(axis=0)
    assert np.all((normal * outward).sum(axis=1) > 0.0)


def test_the_worlds_volume_fills_the_scene(bpy, empty_blend):
    scene = empty_blend
    blend.add_camera(bpy, scene)
    world = bpy.data.worlds.new("Hazy")
    if world.node_tree is None:
        world.use_nodes = True
    scene.world = world
    tree = world.node_tree
    volume = node(tree, "ShaderNodeVolumeAbsorption", Color=(0.5, 0.75, 1.0), Density=0.1)
    tree.links.new(volume.outputs[0], tree.get_output_node("CYCLES").inputs["Volume"])
    blend.add_plane(bpy, scene)
    core_scene, warnings = export(bpy)
    media = core_scene.media
    assert media.world == medium_of(core_scene, "Hazy (world)")
    assert np.allclose(media.absorption[media.world], [0.05, 0.025, 0.0])
    assert not warned(warnings, "volume")


def test_a_mesh_with_a_volume_slot_and_a_surface_slot(bpy, empty_blend):
    """The surface slot's faces are drawn, the volume slot's bound the medium; an open volume is named."""
    scene = empty_blend
    mesh = bpy.data.meshes.new("Floor")
    mesh.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0), (0, 0, 1), (1, 0, 1), (0, 1, 1)], [],
                     [(0, 1, 2, 3), (4, 5, 6)])
    mesh.materials.append(blend.diffuse_material(bpy, "Grey", (0.5, 0.5, 0.5)))
    mesh.materials.append(volume_material(bpy, "Smoke", "ShaderNodeVolumeScatter")[0])
    scene.collection.objects.link(bpy.data.objects.new("Floor", mesh))
    mesh.polygons[1].material_index = 1
    blend.add_camera(bpy, scene)
    core_scene, warnings = export(bpy)
    assert len(core_scene.triangles) == 2
    assert len(core_scene.media.boundary_triangles) == 1
    assert warned(warnings, "Object 'Floor'", "'Smoke'", "do not close", "front")


def test_instances_of_a_volume_cube_each_bound_the_medium_where_they_are(bpy, empty_blend):
    material, _ = volume_material(bpy, "Fog", "ShaderNodeVolumeScatter")
    scene, cube = scene_with_cube(bpy, material)
    group = bpy.data.collections.new("Fogs")
    group.objects.link(cube)
    scene.collection.objects.unlink(cube)
    blend.add_collection_instances(bpy, scene, group, "Fog", [(4.0 * i, 0.0, 0.0) for i in range(3)])
    core_scene, _ = export(bpy)
    media = core_scene.media
    assert len(core_scene.triangles) == 0 and len(media.boundary_triangles) == 36
    corners = media.boundary_positions.astype(np.float64)[media.boundary_triangles] + core_scene.origin
    lows = sorted(round(float(corners[media.boundary_object == o][..., 0].min()), 4)
                  for o in np.unique(media.boundary_object))
    assert lows == [-0.5, 3.5, 7.5]
    _assert_faces_point_out(media)


def test_a_scene_with_volumes_renders(bpy, tmp_path):
    """The media pass the core's validation into a render, whose passes stay finite."""
    import make_samples
    scene = make_samples.cornell_box(resolution=16)
    blend.small_render(scene, 16, 16, samples=1)
    scene.photon_map.global_photons = 2_000
    scene.photon_map.caustic_photons = 500
    material, _ = volume_material(bpy, "Fog", "ShaderNodeVolumePrincipled")
    make_samples.box_object("Fog Cube", (0.8, 0.8, 0.8), (0.0, -0.4, 0.6), 0.3, material, scene)
    passes = blend.render_passes(bpy, scene, tmp_path / "fog.exr")
    assert np.all(np.isfinite(passes["Combined"]))


def _vdb(path, name, values, voxel=0.1):
    from photon_engine.blender.export.volume_objects import openvdb_module
    openvdb = openvdb_module()
    if openvdb is None:
        pytest.skip("this Blender has no openvdb module")
    grid = openvdb.FloatGrid()
    grid.copyFromArray(np.ascontiguousarray(values, np.float32), ijk=(2, 3, 4))
    grid.name = name
    grid.transform = openvdb.createLinearTransform(voxelSize=voxel)
    openvdb.write(str(path), grids=[grid])


def _volume_object(bpy, path, name="Smoke"):
    scene = bpy.context.scene
    if scene.camera is None:
        blend.add_camera(bpy, scene)
    volume = bpy.data.volumes.new(name)
    volume.filepath = str(path)
    obj = bpy.data.objects.new(name, volume)
    scene.collection.objects.link(obj)
    return obj


def test_a_volume_object_is_its_grid_in_a_box_where_the_object_is(bpy, empty_blend, tmp_path):
    """The active voxels with a ring of zeros, their box where the object puts the grid's index space
    (voxel centres at index x voxel size); without a material, Cycles' default volume (0.5 and 0.5)."""
    values = np.zeros((3, 4, 5))
    values[1, 2, 3] = 2.0
    values[0, 0, 0] = 1.0
    _vdb(tmp_path / "puff.vdb", "density", values)
    obj = _volume_object(bpy, tmp_path / "puff.vdb")
    obj.location = (1.0, -2.0, 0.5)
    core_scene, warnings = export(bpy)
    assert not warned(warnings, "Smoke")
    media = core_scene.media
    grid = media.density[0]
    # active voxels (2..3, 3..5, 4..7): 2 x 3 x 4 with the ring, 4 x 5 x 6
    assert grid.values.shape == (4, 5, 6)
    assert grid.values[1, 1, 1] == 1.0 and grid.values[2, 3, 4] == 2.0 and grid.values.sum() == 3.0
    corner = grid.to_world @ np.array([0.0, 0.0, 0.0, 1.0])
    far = grid.to_world @ np.array([1.0, 1.0, 1.0, 1.0])
    world = lambda p: np.asarray(p) - core_scene.origin
    np.testing.assert_allclose(corner[:3], world((1.0 + 0.1, -2.0 + 0.2, 0.5 + 0.3)), atol=1e-6)
    np.testing.assert_allclose(far[:3], world((1.0 + 0.4, -2.0 + 0.6, 0.5 + 0.8)), atol=1e-6)
    np.testing.assert_allclose(media.scattering[0], 0.5)
    np.testing.assert_allclose(media.absorption[0], 0.5)
    assert len(media.boundary_triangles) == 12
    # a modifier (here Volume Displace) would change the grid: named, the file's grid rendered as it is
    obj.modifiers.new("Displace", "VOLUME_DISPLACE")
    _, warnings = export(bpy)
    assert warned(warnings, "Volume object 'Smoke'", "'Displace'", "not applied")


def test_a_volume_object_without_a_density_grid_or_its_file_is_named(bpy, empty_blend, tmp_path):
    _vdb(tmp_path / "heat.vdb", "heat", np.ones((2, 2, 2)))
    _volume_object(bpy, tmp_path / "heat.vdb", "Heat")
    _volume_object(bpy, tmp_path / "gone.vdb", "Gone")
    core_scene, warnings = export(bpy)
    assert warned(warnings, "Volume object 'Heat'", "no float grid 'density'", "'heat'", "left out")
    assert warned(warnings, "Volume object 'Gone'", "no file at", "gone.vdb", "left out")
    assert core_scene.media is None


def test_a_smoke_domain_is_named_and_its_volume_left_out(bpy, empty_blend):
    """Blender simulates a smoke domain's grids into it (not into a file a Volume object reads): rendered as
    its material's uniform volume it would fill the whole domain, so it is left out, named."""
    material, _ = volume_material(bpy, "Smoke", "ShaderNodeVolumePrincipled")
    _, cube = scene_with_cube(bpy, material, "Domain")
    modifier = cube.modifiers.new("Fluid", "FLUID")
    modifier.fluid_type = "DOMAIN"
    modifier.domain_settings.domain_type = "GAS"
    core_scene, warnings = export(bpy)
    assert warned(warnings, "Object 'Domain'", "smoke simulation's domain", "leaves its volume out")
    assert len(core_scene.media.boundary_triangles) == 0 and len(core_scene.triangles) == 0
