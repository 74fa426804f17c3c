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


def fog_box(bpy, resolution=32, density=0.3):
    scene = make_samples.cornell_box(resolution=resolution)
    material = make_samples.node_material("Fog", "ShaderNodeVolumePrincipled", Density=density)
    tree = material.node_tree
    out = tree.get_output_node("CYCLES")
    for link in list(out.inputs["Surface"].links):
        tree.links.remove(link)
    tree.links.new(tree.nodes["Principled Volume"].outputs[0], out.inputs["Volume"])
    mesh = bpy.data.meshes.new("Fog Cube")
    h = 0.98
    corners = [(x, y, 1.0 + z) for z in (-h, h) for y in (-h, h) for x in (-h, h)]
    mesh.from_pydata(corners, [], [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)])
    mesh.materials.append(material)
    scene.collection.objects.link(bpy.data.objects.new("Fog Cube", mesh))
    return scene


def test_a_fog_filled_cornell_box_matches_cycles(bpy, tmp_path):
    scene = fog_box(bpy)
    ours, theirs = [], []
    for seed in (1, 2):
        scene.photon_map.samples = 16
        scene.photon_map.seed = seed
        passes = blend.render_passes(bpy, scene, tmp_path / f"ours_{seed}.exr")
        ours.append(passes["Combined"][..., :3])
        # the media's light is in its own passes, and Combined is still the sum of them all
        assert passes["Volume Direct"].mean() > 0.1 * passes["Combined"][..., :3].mean()
        assert passes["Volume Indirect"].mean() > 0.05 * passes["Combined"][..., :3].mean()
        blend.use_cycles(scene, 256, seed=seed, bounces=16)
        scene.cycles.volume_bounces = 16
        theirs.append(blend.render_passes(bpy, scene, tmp_path / f"cycles_{seed}.exr", "CYCLES")["Combined"][..., :3])
    mean_ours, mean_theirs = np.mean(ours), np.mean(theirs)
    assert mean_ours == pytest.approx(mean_theirs, rel=0.02)
    noise.assert_agree(ours, theirs, 4, what="fog box, Combined", min_blocks=32)
