"""Inputs driven by nodes the shader programs do not compute (a Wireframe node), baked by Cycles at export
onto each object's UV map, against Cycles rendering the nodes themselves."""

import math

import pytest

import blend
import make_samples
from test_against_cycles import assert_direct_matches

pytestmark = [pytest.mark.blender]


def noisy_floor(bpy):
    """A 2 m floor whose Diffuse Color is a Wireframe node (lines 0.3 m wide along the triangles' edges)
    through a Color Ramp from dark red to pale yellow, and a second, smaller plane of the same material
    beside it (one bake per object: the lines follow each object's own triangles); a sun from 40 degrees."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    material = make_samples.node_material("Noisy", "ShaderNodeBsdfDiffuse")
    tree = material.node_tree
    noise = tree.nodes.new("ShaderNodeWireframe")
    noise.use_pixel_size = False
    noise.inputs["Size"].default_value = 0.3
    ramp = tree.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (0.3, 0.02, 0.01, 1.0)
    ramp.color_ramp.elements[1].color = (0.9, 0.85, 0.5, 1.0)
    tree.links.new(noise.outputs["Fac"], ramp.inputs["Fac"])
    tree.links.new(ramp.outputs["Color"], next(n for n in tree.nodes if n.type == "BSDF_DIFFUSE").inputs["Color"])
    floor = blend.add_plane(bpy, scene, size=2.0, material=material)
    make_samples.unit_square_uvs(floor)
    small = blend.add_plane(bpy, scene, name="Tile", size=0.8, material=material, location=(1.5, 0.6, 0.0))
    make_samples.unit_square_uvs(small)
    blend.add_camera(bpy, scene, location=(0.4, -2.6, 2.8), rotation=(math.radians(42.0), 0.0, 0.0), lens=35.0)
    blend.add_light(bpy, scene, "SUN", location=(0.0, 0.0, 5.0), rotation=(math.radians(40.0), 0.0, 0.3),
                    energy=3.0, angle=0.0)
    make_samples.black_world(scene)
    blend.small_render(scene, 96, 96)
    scene.photon_map.bake_resolution = 256
    return scene


def test_a_procedural_base_color_is_baked_per_object_and_lights_as_in_cycles(bpy, tmp_path):
    """Per block the direct light as Cycles gives it (assert_direct_matches); a warning names each bake; the
    material's nodes are as they were; without baking (Bake Resolution 0) the floor has the socket's grey."""
    from photon_engine.blender.export import scene_from_depsgraph
    scene = noisy_floor(bpy)
    tree = bpy.data.materials["Noisy"].node_tree

    def state():
        links = sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name, l.to_socket.identifier)
                       for l in tree.links)
        return (sorted(n.name for n in tree.nodes), links, tree.nodes.active and tree.nodes.active.name,
                sorted(s.name for s in bpy.data.scenes), sorted(i.name for i in bpy.data.images),
                [o.name for o in bpy.context.selected_objects], scene.render.engine)

    before = state()
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    baked = [w for w in warnings if "baked it into a 256 x 256" in w]
    assert len(baked) == 2 and any("'Floor'" in w for w in baked) and any("'Tile'" in w for w in baked), warnings
    # the nodes, links, active node, scenes, images, selection and engine as they were
    assert state() == before
    assert len(built.textures) == 2
    ours, theirs, lit = assert_direct_matches(bpy, scene, tmp_path, our_samples=32, cycles_samples=64)
    assert lit.sum() >= 40
    scene.photon_map.bake_resolution = 0
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert len(built.textures) == 0 and any("using the socket's own value" in w for w in warnings)


def test_where_bakes_cannot_run_the_inputs_are_named_with_the_reason(bpy, monkeypatch):
    """In Blender's window (no bake from the render's thread): each input named, with why, and the socket's
    own value."""
    from photon_engine.blender import material_bake
    from photon_engine.blender.export import scene_from_depsgraph
    noisy_floor(bpy)
    monkeypatch.setattr(material_bake, "refusal", lambda: material_bake.BakeError("no bakes here"))
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert len(built.textures) == 0
    assert [w for w in warnings if "could not bake it (no bakes here)" in w], warnings
