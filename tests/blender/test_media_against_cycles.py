"""Media against Cycles rendering the same scene in the same process: the Cornell box filled with a cube of
fog (Principled Volume, density 0.3), whose light is scattered once and many times.

Cycles renders a volume's light scattered more than once only up to its Volume Bounces, 0 by default;
Photon Map renders every order of scattering, so Cycles is given as many volume bounces as bounces."""

import numpy as np
import pytest

import blend
import make_samples
import noise

pytestmark = [pytest.mark.blender, pytest.mark.slow]


def volume_only(name, density):
    """A material whose Volume output is a Principled Volume of `density`, with no Surface."""
    material = make_samples.node_material(name, "ShaderNodeVolumePrincipled", Density=density)
    tree = material.node_tree
    out = tree.get_output_node("CYCLES")
    for link in list(out.inputs["Surface"].links):
        tree.links.remove(link)
    tree.links.new(tree.nodes["Principled Volume"].outputs[0], out.inputs["Volume"])
    return material


def fog_box(bpy, resolution=32, density=0.3):
    scene = make_samples.cornell_box(resolution=resolution)
    material = volume_only("Fog", density)
    mesh = bpy.data.meshes.new("Fog Cube")
    h = 0.98
    corners = [(x, y, 1.0 + z) for z in (-h, h) for y in (-h, h) for x in (-h, h)]
    mesh.from_pydata(corners, [], [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)])
    mesh.materials.append(material)
    scene.collection.objects.link(bpy.data.objects.new("Fog Cube", mesh))
    return scene


def agrees_with_cycles(bpy, scene, tmp_path, what):
    """Photon Map (16 samples) and Cycles (256, as many volume bounces as bounces), two seeds each: the
    means within 2%, every 4 x 4 block within both engines' noise; our passes of each seed."""
    ours, theirs = [], []
    for seed in (1, 2):
        scene.photon_map.samples = 16
        scene.photon_map.seed = seed
        ours.append(blend.render_passes(bpy, scene, tmp_path / f"ours_{seed}.exr"))
        blend.use_cycles(scene, 256, seed=seed, bounces=16)
        scene.cycles.volume_bounces = 16
        theirs.append(blend.render_passes(bpy, scene, tmp_path / f"cycles_{seed}.exr", "CYCLES")["Combined"][..., :3])
    combined = [passes["Combined"][..., :3] for passes in ours]
    assert np.mean(combined) == pytest.approx(np.mean(theirs), rel=0.02)
    noise.assert_agree(combined, theirs, 4, what=f"{what}, Combined", min_blocks=32)
    return ours


def test_a_fog_filled_cornell_box_matches_cycles(bpy, tmp_path):
    for passes in agrees_with_cycles(bpy, fog_box(bpy), tmp_path, "fog box"):
        # the media's light is in its own passes, and Combined is still the sum of them all
        assert passes["Volume Direct"].mean() > 0.1 * passes["Combined"][..., :3].mean()
        assert passes["Volume Indirect"].mean() > 0.05 * passes["Combined"][..., :3].mean()


def cloud_box(bpy, resolution=32):
    """The fog box with its Density from a Noise texture (Generated coordinates): a cloud, thick in places
    and empty in others."""
    scene = fog_box(bpy, resolution)
    tree = bpy.data.materials["Fog"].node_tree
    volume = tree.nodes["Principled Volume"]
    noise_node = tree.nodes.new("ShaderNodeTexNoise")
    noise_node.inputs["Scale"].default_value = 2.5
    noise_node.inputs["Detail"].default_value = 1.0
    shift = tree.nodes.new("ShaderNodeMath")
    shift.operation = "MULTIPLY_ADD"
    shift.inputs[1].default_value = 2.0
    shift.inputs[2].default_value = -0.7
    tree.links.new(noise_node.outputs["Fac"], shift.inputs[0])
    tree.links.new(shift.outputs[0], volume.inputs["Density"])
    return scene


def test_a_cloud_whose_density_comes_from_a_noise_texture_matches_cycles(bpy, tmp_path):
    agrees_with_cycles(bpy, cloud_box(bpy), tmp_path, "cloud box")


def smoke_ball(bpy, path, resolution=32):
    """The Cornell box with a Volume object loading an OpenVDB file written here: a ball of smoke densest at
    its centre (24 voxels across, 0.06 apart), the object turned, its material a Principled Volume."""
    from photon_engine.blender.export.volume_objects import openvdb_module
    openvdb = openvdb_module()
    if openvdb is None:
        pytest.skip("this Blender has no openvdb module")
    scene = make_samples.cornell_box(resolution=resolution)
    n = 24
    x = (np.arange(n) - (n - 1) / 2.0) / (n / 2.0)
    r = np.sqrt(x[:, None, None] ** 2 + x[None, :, None] ** 2 + x[None, None, :] ** 2)
    density = np.ascontiguousarray(np.clip(1.0 - r, 0.0, 1.0) * 3.0, np.float32)
    grid = openvdb.FloatGrid()
    grid.copyFromArray(density, ijk=(0, 0, 0))
    grid.name = "density"
    grid.transform = openvdb.createLinearTransform(voxelSize=0.06)
    openvdb.write(str(path), grids=[grid])
    volume = bpy.data.volumes.new("Smoke")
    volume.filepath = str(path)
    volume.materials.append(volume_only("Smoke", 1.0))
    obj = bpy.data.objects.new("Smoke", volume)
    obj.location = (-0.5, -0.75, 0.25)
    obj.rotation_euler = (0.3, 0.0, 0.4)
    scene.collection.objects.link(obj)
    return scene


def test_a_volume_objects_openvdb_grid_matches_cycles(bpy, tmp_path):
    scene = smoke_ball(bpy, tmp_path / "smoke.vdb")
    from photon_engine.blender import export
    core_scene, warnings = export.scene_from_depsgraph(bpy.context.evaluated_depsgraph_get(), bake=False)
    assert not [w for w in warnings if "Smoke" in w]
    assert core_scene.media is not None and core_scene.media.density[0].values.shape == (26, 26, 26)
    agrees_with_cycles(bpy, scene, tmp_path, "smoke ball")
