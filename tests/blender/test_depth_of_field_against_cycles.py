"""Depth of field as Blender's camera gives it: read as Cycles reads it, and the bokeh Cycles renders."""

import math

import numpy as np
import pytest

import blend
import make_samples
import noise
from test_against_cycles import compare

pytestmark = [pytest.mark.blender]


def exported_camera(bpy, scene):
    from photon_engine.blender.export import scene_from_depsgraph
    depsgraph = bpy.context.evaluated_depsgraph_get()
    built, warnings = scene_from_depsgraph(depsgraph)
    return built.camera, warnings


def test_the_lens_is_read_from_the_f_stop_and_the_focus_object_as_cycles_reads_it(bpy, empty_blend):
    scene = empty_blend
    cam = blend.add_camera(bpy, scene, location=(1.0, -6.0, 2.0), rotation=(math.radians(80.0), 0.0, 0.3), lens=85.0)
    target = bpy.data.objects.new("Target", None)
    target.location = (0.5, 1.0, 0.7)
    scene.collection.objects.link(target)
    dof = cam.data.dof
    dof.use_dof = True
    dof.aperture_fstop = 2.8
    dof.aperture_blades = 7
    dof.aperture_rotation = 0.4
    dof.aperture_ratio = 1.3
    dof.focus_distance = 3.0
    camera, _ = exported_camera(bpy, scene)
    # the radius: the focal length (85 mm, as metres) over twice the f-stop
    assert camera.aperture == pytest.approx(0.085 / 5.6)
    assert camera.focus_distance == pytest.approx(3.0)
    assert (camera.blades, camera.blade_rotation, camera.aperture_ratio) == (7, pytest.approx(0.4), pytest.approx(1.3))
    # a focus object: its distance along the view axis, not its distance
    dof.focus_object = target
    bpy.context.view_layer.update()
    camera, _ = exported_camera(bpy, scene)
    view = -np.array(cam.matrix_world.to_3x3().col[2])
    along = float(np.dot(np.array(target.location) - np.array(cam.location), view / np.linalg.norm(view)))
    assert camera.focus_distance == pytest.approx(along, rel=1e-5)
    assert camera.focus_distance < np.linalg.norm(np.array(target.location) - np.array(cam.location)) - 0.01
    # an orthographic camera's aperture is 1 / (2 f-stop) scene units; no depth of field when it is off
    cam.data.type = "ORTHO"
    camera, _ = exported_camera(bpy, scene)
    assert camera.aperture == pytest.approx(1.0 / 5.6)
    dof.use_dof = False
    camera, _ = exported_camera(bpy, scene)
    assert camera.aperture == 0.0


def bokeh_scene(bpy, size=64, blades=5, rotation=0.3, ratio=1.6):
    """A small glowing ball far behind the plane in focus, nothing else: its image is the aperture's shape."""
    scene = make_samples.reset()
    ball = make_samples.sphere_object("Ball", 0.1, (0.0, 2.0, 0.0),
                                      make_samples.node_material("Glow", "ShaderNodeEmission", Color=(1.0, 0.8, 0.5),
                                                                 Strength=20.0), scene, subdivisions=3)
    ball.hide_render = False
    cam = make_samples.add_camera(scene, (0.0, 0.0, 0.0), (math.radians(90.0), 0.0, 0.0), lens=50.0)
    dof = cam.data.dof
    dof.use_dof = True
    dof.focus_distance = 0.2
    dof.aperture_fstop = 0.5
    dof.aperture_blades = blades
    dof.aperture_rotation = rotation
    dof.aperture_ratio = ratio
    make_samples.finish(scene, size)
    scene.photon_map.global_photons = 1000
    scene.photon_map.caustic_photons = 0
    scene.photon_map.final_gather_rays = 0
    return scene


def two_seeds(bpy, scene, tmp_path, engine, samples):
    images = []
    for seed in (1, 2):
        if engine == "CYCLES":
            blend.use_cycles(scene, samples, seed=seed)
        else:
            scene.photon_map.samples = samples
            scene.photon_map.seed = seed
        passes = blend.render_passes(bpy, scene, tmp_path / f"{engine}_{seed}.exr", engine)
        images.append(passes["Combined"][..., :3])
    return images


@pytest.mark.slow
def test_the_bokeh_of_a_ball_out_of_focus_is_the_bladed_oval_cycles_renders(bpy, tmp_path):
    """A five-bladed anamorphic aperture turned by 0.3 rad spreads the ball over some 40 pixels: per 4 x 4
    block, our image and Cycles' differ by their noise alone; the shape turned or squeezed does not."""
    scene = bokeh_scene(bpy)
    ours = two_seeds(bpy, scene, tmp_path, "PHOTON_MAP", 256)
    theirs = two_seeds(bpy, scene, tmp_path, "CYCLES", 512)

    m1, m2, _ = compare(ours, theirs, size=4)
    lit = (m1 > 0.02 * m1.max()) | (m2 > 0.02 * m2.max())
    assert lit.sum() > 40                      # the bokeh covers many blocks
    noise.assert_agree(ours, theirs, 4, region=lit, what="the bokeh")

    # the same comparison tells a wrong shape apart: the blades turned by half a blade, or no anamorphic squeeze
    scene.camera.data.dof.aperture_rotation = 0.3 + math.pi / 5
    turned = two_seeds(bpy, scene, tmp_path, "PHOTON_MAP", 256)
    assert noise.judge(turned, theirs, 4, region=lit).mean_z2 > 10.0


@pytest.mark.slow
def test_the_box_through_a_wide_lens_has_the_direct_light_cycles_gives_it(bpy, tmp_path):
    """The depth_of_field sample (the box focused on the short box at f/0.2): per 8 x 8 block of the
    direct light, the two engines differ by their noise alone, blurred walls and edges included."""
    from test_against_cycles import assert_direct_matches, two_renders
    scene = make_samples.depth_of_field(resolution=128)
    _, theirs, lit = assert_direct_matches(bpy, scene, tmp_path)
    assert lit.sum() > 100
    # against the same box through a pinhole, the blur shows: the comparison can fail
    scene.camera.data.dof.use_dof = False
    pinhole = two_renders(bpy, scene, tmp_path, "PHOTON_MAP", samples=64)
    assert np.mean(compare(pinhole, theirs)[2][lit] ** 2) > 4.0
