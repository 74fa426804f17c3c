"""Scenes whose materials are node graphs (shader programs) against Cycles: a Cornell box with a procedural
Principled floor, one whose glass sphere mixes Refraction and Glossy by Fresnel, and a scatter of instances
tinted by Object Info's Random, each per block and in the mean within both engines' noise."""

import math

import bpy as _bpy  # noqa: F401  (the fixture's module; the tests take it as `bpy`)
import pytest

import blend
import make_samples
import noise
from test_against_cycles import BLOCK, assert_direct_matches, sphere_passes

pytestmark = [pytest.mark.blender, pytest.mark.slow]


def procedural_floor(bpy, material):
    """The floor's Principled BSDF takes its Base Color from a Noise Texture through a Color Ramp (a warm
    and a cool colour) at Object coordinates, and its Roughness from the same noise through a Map Range;
    its Specular IOR Level is 0, so that the direct light is its base's alone (the layer over the base is
    judged on its own, with its measured difference, in test_principled_against_cycles.py)."""
    tree = material.node_tree
    nodes, links = tree.nodes, tree.links
    for node in list(nodes):
        nodes.remove(node)
    bsdf = nodes.new("ShaderNodeBsdfPrincipled")
    bsdf.inputs["Specular IOR Level"].default_value = 0.0
    output = nodes.new("ShaderNodeOutputMaterial")
    links.new(bsdf.outputs[0], output.inputs["Surface"])
    coordinates = nodes.new("ShaderNodeTexCoord")
    noise_node = nodes.new("ShaderNodeTexNoise")
    noise_node.inputs["Scale"].default_value = 3.0
    noise_node.inputs["Detail"].default_value = 3.0
    links.new(coordinates.outputs["Object"], noise_node.inputs["Vector"])
    ramp = nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].position = 0.35
    ramp.color_ramp.elements[0].color = (0.85, 0.55, 0.2, 1.0)
    ramp.color_ramp.elements[1].position = 0.65
    ramp.color_ramp.elements[1].color = (0.1, 0.25, 0.7, 1.0)
    links.new(noise_node.outputs["Fac"], ramp.inputs["Fac"])
    links.new(ramp.outputs["Color"], bsdf.inputs["Base Color"])
    rough = nodes.new("ShaderNodeMapRange")
    links.new(noise_node.outputs["Fac"], rough.inputs[0])
    rough.inputs[3].default_value = 0.4
    rough.inputs[4].default_value = 0.9
    links.new(rough.outputs[0], bsdf.inputs["Roughness"])


def test_a_procedural_principled_floor_lights_as_in_cycles(bpy, tmp_path):
    """The Cornell box whose floor is a Noise through a Color Ramp: Direct per block and in the mean within
    both engines' noise, with nothing baked and nothing warned."""
    from photon_engine.blender.export import scene_from_depsgraph
    scene = make_samples.cornell_box(resolution=96)
    floor = bpy.data.objects["Floor"]
    material = bpy.data.materials.new("Procedural Floor")
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    procedural_floor(bpy, material)
    floor.data.materials.clear()
    floor.data.materials.append(material)
    _, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert not [w for w in warnings if "Procedural Floor" in w], warnings
    _, _, lit = assert_direct_matches(bpy, scene, tmp_path, our_samples=32, cycles_samples=64)
    assert lit.sum() > 50


def test_a_glass_sphere_mixed_by_fresnel_matches_cycles(bpy, tmp_path):
    """The glass and mirror box whose glass is a Mix Shader of a Glass and a Glossy BSDF by a Fresnel node
    (the view decides the mix, hit by hit): every term per block and in the mean within both engines'
    noise. (A Refraction BSDF is read as a Glass BSDF, Fresnel's reflection and all, so a mix of it with a
    Glossy would reflect more than Cycles' does.)"""
    scene = make_samples.cornell_spheres(resolution=64)
    material = bpy.data.materials["Glass"]
    tree = material.node_tree
    nodes, links = tree.nodes, tree.links
    output = next(n for n in nodes if n.type == "OUTPUT_MATERIAL")
    refraction = nodes.new("ShaderNodeBsdfGlass")
    refraction.inputs["IOR"].default_value = 1.5
    refraction.inputs["Roughness"].default_value = 0.0
    glossy = nodes.new("ShaderNodeBsdfGlossy")
    glossy.inputs["Roughness"].default_value = 0.0
    fresnel = nodes.new("ShaderNodeFresnel")
    fresnel.inputs["IOR"].default_value = 1.5
    mix = nodes.new("ShaderNodeMixShader")
    links.new(fresnel.outputs[0], mix.inputs[0])
    links.new(refraction.outputs[0], mix.inputs[1])
    links.new(glossy.outputs[0], mix.inputs[2])
    links.new(mix.outputs[0], output.inputs["Surface"])
    terms = sphere_passes(bpy, scene, tmp_path)
    for term in ("Direct", "Specular", "Combined"):
        noise.assert_agree(terms["PHOTON_MAP"][term], terms["CYCLES"][term], BLOCK, what=term, min_blocks=16)


def test_instances_tinted_by_object_info_random_match_cycles(bpy, tmp_path):
    """Twenty-five cubes instanced on a grid's vertices (one mesh held once, drawn by 25 instances), their
    Principled Base Color from Object Info's Random (through Combine XYZ), under the Cornell box's light:
    Direct per block and in the mean within both engines' noise."""
    scene = make_samples.cornell_box(resolution=96)
    for name in ("Tall Box", "Short Box"):
        bpy.data.objects.remove(bpy.data.objects[name], do_unlink=True)
    material = bpy.data.materials.new("Tinted")
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    tree = material.node_tree
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Specular IOR Level"].default_value = 0.0     # the base alone (as the floor's, above)
    info = tree.nodes.new("ShaderNodeObjectInfo")
    invert = tree.nodes.new("ShaderNodeMath")
    invert.operation = "SUBTRACT"
    invert.inputs[0].default_value = 1.0
    tree.links.new(info.outputs["Random"], invert.inputs[1])
    combine = tree.nodes.new("ShaderNodeCombineXYZ")
    tree.links.new(info.outputs["Random"], combine.inputs[0])
    tree.links.new(invert.outputs[0], combine.inputs[1])
    combine.inputs[2].default_value = 0.3
    tree.links.new(combine.outputs[0], bsdf.inputs["Base Color"])
    cube = make_samples.box_object("Cube", (0.22, 0.22, 0.22), (0.0, 0.0, -10.0), 0.0, material, scene)
    points = bpy.data.meshes.new("Points")
    points.from_pydata([(x * 0.34, y * 0.34, 0.11) for x in range(-2, 3) for y in range(-2, 3)], [], [])
    grid = bpy.data.objects.new("Scatter", points)
    scene.collection.objects.link(grid)
    cube.parent = grid
    cube.location = (0.0, 0.0, 0.0)
    grid.instance_type = "VERTS"
    depsgraph = bpy.context.evaluated_depsgraph_get()
    randoms = {round(i.random_id) for i in depsgraph.object_instances if i.is_instance}
    assert len(randoms) == 25, "the instances have their own random ids"
    from photon_engine.blender.export import scene_from_depsgraph
    built, _ = scene_from_depsgraph(depsgraph)
    # drawn by Embree's instances: the cube's 12 triangles held once
    assert built.instances is not None and len(built.instances) == 25
    assert built.instances.prototypes.tolist() == [[built.instances.world_triangles, 12]]
    assert built.triangle_count == built.instances.world_triangles + 12
    _, _, lit = assert_direct_matches(bpy, scene, tmp_path, our_samples=32, cycles_samples=64)
    assert lit.sum() > 50
