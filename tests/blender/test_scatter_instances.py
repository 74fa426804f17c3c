"""A scatter in Blender: every instance of one mesh drawn by Embree's instances, the mesh held once."""

import time

import numpy as np
import pytest

import blend
import make_samples

pytestmark = pytest.mark.blender


def scatter(bpy, count_side, tint=False, procedural=False):
    """A floor and a sun, and a cube instanced on each vertex of a count_side x count_side grid (Blender's
    Instancing > Vertices), every instance turned and scaled as the grid's normals and its own scale
    make it; the cube's material tinted by Object Info's Random when `tint`, coloured by a Noise Texture
    at its Object coordinates (each instance's own) when `procedural`."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    blend.add_plane(bpy, scene, size=12.0, material=blend.diffuse_material(bpy, "Grey", (0.5, 0.5, 0.5)))
    blend.add_camera(bpy, scene, location=(0.0, -9.0, 7.0), rotation=(np.radians(50.0), 0.0, 0.0), lens=30.0)
    blend.add_light(bpy, scene, "SUN", location=(0.0, 0.0, 5.0), rotation=(0.4, 0.2, 0.0), energy=3.0)
    material = blend.diffuse_material(bpy, "Cube", (0.8, 0.3, 0.2))
    if tint:
        tree = material.node_tree
        bsdf = next(n for n in tree.nodes if n.type == "BSDF_DIFFUSE")
        info = tree.nodes.new("ShaderNodeObjectInfo")
        tree.links.new(info.outputs["Random"], bsdf.inputs["Color"])
    if procedural:
        tree = material.node_tree
        bsdf = next(n for n in tree.nodes if n.type == "BSDF_DIFFUSE")
        coordinates = tree.nodes.new("ShaderNodeTexCoord")
        texture = tree.nodes.new("ShaderNodeTexNoise")
        texture.inputs["Scale"].default_value = 2.0
        tree.links.new(coordinates.outputs["Object"], texture.inputs["Vector"])
        tree.links.new(texture.outputs["Color"], bsdf.inputs["Color"])
    cube = make_samples.box_object("Cube", (1.0, 1.0, 1.0), (0.0, 0.0, 0.0), 0.0, material, scene)
    step = 10.0 / count_side
    cube.scale = (0.4 * step,) * 3
    points = bpy.data.meshes.new("Points")
    points.from_pydata([(-5.0 + (i + 0.5) * step, -5.0 + (j + 0.5) * step, 0.0)
                        for i in range(count_side) for j in range(count_side)], [], [])
    grid = bpy.data.objects.new("Scatter", points)
    scene.collection.objects.link(grid)
    cube.parent = grid
    grid.instance_type = "VERTS"
    grid.rotation_euler = (0.0, 0.0, 0.3)
    blend.small_render(scene, 64, 48, samples=2)
    return scene


def test_ten_thousand_instances_hold_their_mesh_once(bpy, tmp_path):
    """10,000 instances of a cube: the scene's table holds the floor, the cube and its mesh's 12 triangles, and
    10,000 instances of them, each with its own Random; the render sees them (the floor's shadowed
    parts, the cubes' lit tops) and nothing in it is NaN."""
    from photon_engine.blender.export import scene_from_depsgraph
    scene = scatter(bpy, 100, tint=True)
    started = time.perf_counter()
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    print(f"exported 10,000 instances in {time.perf_counter() - started:.2f} s")
    assert not warnings, warnings
    # the floor, the cube itself (the window's depsgraph draws it, a render's leaves it out) and the mesh of
    # its instances
    assert built.triangle_count == 2 + 12 + 12
    assert len(built.instances) == 10_000 and built.instances.prototypes.tolist() == [[14, 12]]
    rows = built.objects[built.instance_rows[1:]]
    from photon_engine.core.scene.objects import OBJECT_RANDOM
    assert len(np.unique(rows[:, OBJECT_RANDOM])) > 9_900, "each instance has its own Random"
    passes = blend.render_passes(bpy, scene, tmp_path / "scatter.exr")
    combined = passes["Combined"]
    assert np.all(np.isfinite(combined))
    direct = passes["Direct"].mean(axis=2)
    # a sunlit floor between the cubes and the cubes' tops: bright; their shadows: dark
    assert direct.max() > 0.3 and (direct < 0.5 * direct.max()).mean() > 0.05


def test_an_instanced_scatter_renders_as_its_copies(bpy, tmp_path):
    """The same scatter (400 cubes, coloured by a Noise at each one's Object coordinates) drawn by instances
    and made real (Blender's Make Instances Real: the copies as objects of their own): the same image, to
    the noise of the light the photons carry."""
    scene = scatter(bpy, 20, procedural=True)
    instanced = blend.render_passes(bpy, scene, tmp_path / "instanced.exr")
    bpy.ops.object.select_all(action="DESELECT")
    grid = bpy.data.objects["Scatter"]
    grid.select_set(True)
    bpy.context.view_layer.objects.active = grid
    bpy.ops.object.duplicates_make_real()
    grid.instance_type = "NONE"
    # (a render leaves out the instanced cube itself, at the grid's centre, which its copies now reveal)
    bpy.data.objects.remove(bpy.data.objects["Cube"], do_unlink=True)
    from photon_engine.blender.export import scene_from_depsgraph
    built, _ = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert built.instances is None and built.triangle_count == 2 + 400 * 12
    copies = blend.render_passes(bpy, scene, tmp_path / "copies.exr")
    for name in ("Direct", "Normal", "Albedo"):
        np.testing.assert_allclose(instanced[name], copies[name], atol=2e-3, err_msg=name)
    for name in ("Indirect", "Combined"):
        assert abs(instanced[name].mean() - copies[name].mean()) <= 0.03 * copies[name].mean() + 1e-6, name


def test_instances_read_their_instancers_properties(bpy):
    """An Attribute node of the Instancer kind reads the instancing object's property, for every instance
    of the mesh (held once); one the instancer lacks gives 0, named in a warning (Blender gives add-ons no
    attribute that geometry nodes store on instances)."""
    from photon_engine.blender.export import scene_from_depsgraph
    scene = scatter(bpy, 4)
    material = bpy.data.materials["Cube"]
    tree = material.node_tree
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_DIFFUSE")
    attribute = tree.nodes.new("ShaderNodeAttribute")
    attribute.attribute_type = "INSTANCER"
    attribute.attribute_name = "tint"
    tree.links.new(attribute.outputs["Color"], bsdf.inputs["Color"])
    grid = bpy.data.objects["Scatter"]
    grid["tint"] = (0.2, 0.5, 0.9)
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert not [w for w in warnings if "tint" in w], warnings
    assert len(built.instances) == 16
    first, count = built.instances.prototypes[0]
    column = built.attribute_names.index("instancer:tint")
    np.testing.assert_allclose(built.attributes[column, first:first + count, :, :3], np.broadcast_to(
        [0.2, 0.5, 0.9], (count, 3, 3)), rtol=1e-6)
    attribute.attribute_name = "wear"
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert any("Instancer attribute 'wear'" in w and "'Scatter'" in w for w in warnings), warnings


def test_geometry_nodes_instances_of_a_geometry_hold_it_once(bpy, tmp_path):
    """Instance on Points of an Ico Sphere made in the node tree (no object of its own: the depsgraph names
    its instances as the modifier's object) on 400 points: one sphere held, 400 instances drawn, each with
    its own Random; and Realize Instances (the same spheres as one mesh) renders the same image."""
    from photon_engine.blender.export import scene_from_depsgraph
    scene = scatter(bpy, 2)
    bpy.data.objects.remove(bpy.data.objects["Scatter"], do_unlink=True)
    points = bpy.data.meshes.new("Seeds")
    points.from_pydata([(-4.75 + 0.5 * i, -4.75 + 0.5 * j, 0.0) for i in range(20) for j in range(20)], [], [])
    field = bpy.data.objects.new("Field", points)
    scene.collection.objects.link(field)
    tree = bpy.data.node_groups.new("Scatter spheres", "GeometryNodeTree")
    if hasattr(tree, "interface"):
        tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    else:
        tree.inputs.new("NodeSocketGeometry", "Geometry")
        tree.outputs.new("NodeSocketGeometry", "Geometry")
    group_in, group_out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    on_points = tree.nodes.new("GeometryNodeInstanceOnPoints")
    sphere = tree.nodes.new("GeometryNodeMeshIcoSphere")
    sphere.inputs["Radius"].default_value = 0.2
    material = tree.nodes.new("GeometryNodeSetMaterial")
    material.inputs["Material"].default_value = bpy.data.materials["Cube"]
    tree.links.new(sphere.outputs["Mesh"], material.inputs["Geometry"])
    tree.links.new(group_in.outputs[0], on_points.inputs["Points"])
    tree.links.new(material.outputs["Geometry"], on_points.inputs["Instance"])
    tree.links.new(on_points.outputs["Instances"], group_out.inputs[0])
    field.modifiers.new("Scatter", "NODES").node_group = tree
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert not warnings, warnings
    # (the floor and the cube the other tests instance, then the icosahedron's 20 triangles)
    assert len(built.instances) == 400 and built.instances.prototypes.tolist() == [[14, 20]]
    rows = built.objects[built.instance_rows[1:]]
    from photon_engine.core.scene.objects import OBJECT_RANDOM
    assert len(np.unique(rows[:, OBJECT_RANDOM])) > 390
    instanced = blend.render_passes(bpy, scene, tmp_path / "instanced.exr")
    realize = tree.nodes.new("GeometryNodeRealizeInstances")
    tree.links.new(on_points.outputs["Instances"], realize.inputs[0])
    tree.links.new(realize.outputs[0], group_out.inputs[0])
    built, _ = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert built.instances is None and built.triangle_count == 14 + 400 * 20
    realized = blend.render_passes(bpy, scene, tmp_path / "realized.exr")
    for name in ("Direct", "Normal", "Albedo"):
        np.testing.assert_allclose(instanced[name], realized[name], atol=2e-3, err_msg=name)
