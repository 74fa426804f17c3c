"""A grid of a shader node's inputs, as Cycles and Photon Map render it: a node's output shown through an
Emission shader on a plane that fills an orthographic camera's view, one pixel per grid cell.

The coordinate each pixel's samples see is snapped to its cell's centre (Math nodes on the Texture
Coordinate's Object output), so that every sample in a pixel computes the same value, wherever in the pixel
the renderer puts it: one sample, a pixel filter of 0.01 px, no light but the emission, and the pixels of
either engine are the node's values, deterministic to float precision. `grid(bpy, build, ...)` builds the
scene (build makes the nodes under test from the snapped coordinate socket and returns the socket to
show), `cycles(...)` / `ours(...)` render it and return the (size, size, 3) values, and `cells(...)` the
coordinates of the cells as Cycles saw them (the coordinate itself rendered), for references in numpy.
"""

import numpy as np

import blend


def grid(bpy, build, size=16, low=(0.0, 0.0), span=1.0, z=0.0):
    """A factory-empty scene whose plane's pixel (i, j) shows build's socket at the cell centre
    (low + (i + 0.5, j + 0.5) span / size, z) of its object coordinates. build(nodes, links, vector)
    makes the nodes under test, given the node tree's nodes and links and the output socket that carries
    the cell's coordinate (a vector), and returns the socket (any kind) the Emission shows."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    material = bpy.data.materials.new("Grid")
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    tree = material.node_tree
    nodes, links = tree.nodes, tree.links
    for node in list(nodes):
        nodes.remove(node)
    vector = snapped_coordinates(nodes, links, span / size, z)
    shown = build(nodes, links, vector)
    emission = nodes.new("ShaderNodeEmission")
    emission.inputs["Strength"].default_value = 1.0
    links.new(shown, emission.inputs["Color"])
    output = nodes.new("ShaderNodeOutputMaterial")
    links.new(emission.outputs["Emission"], output.inputs["Surface"])
    x0, y0 = low
    mesh = bpy.data.meshes.new("Grid")
    mesh.from_pydata([(x0, y0, 0.0), (x0 + span, y0, 0.0), (x0 + span, y0 + span, 0.0), (x0, y0 + span, 0.0)], [],
                     [(0, 1, 2, 3)])
    mesh.materials.append(material)
    plane = bpy.data.objects.new("Grid", mesh)
    scene.collection.objects.link(plane)
    camera = blend.add_camera(bpy, scene, location=(x0 + span / 2.0, y0 + span / 2.0, 5.0), ortho_scale=span)
    camera.data.type = "ORTHO"
    camera.data.ortho_scale = span
    world = bpy.data.worlds.new("Black")
    world.color = (0.0, 0.0, 0.0)
    scene.world = world
    render = scene.render
    render.resolution_x = render.resolution_y = size
    render.resolution_percentage = 100
    render.filter_size = 0.01
    scene.cycles.filter_width = 0.01
    scene.view_settings.view_transform = "Standard"
    return scene


def snapped_coordinates(nodes, links, step, z):
    """Texture Coordinate's Object output snapped to the centre of its step x step cell in x and y, with z
    given: the socket that carries it."""
    coordinates = nodes.new("ShaderNodeTexCoord")
    separate = nodes.new("ShaderNodeSeparateXYZ")
    links.new(coordinates.outputs["Object"], separate.inputs["Vector"])
    combine = nodes.new("ShaderNodeCombineXYZ")
    for axis in ("X", "Y"):
        snap = nodes.new("ShaderNodeMath")
        snap.operation = "SNAP"
        links.new(separate.outputs[axis], snap.inputs[0])
        snap.inputs[1].default_value = step
        centre = nodes.new("ShaderNodeMath")
        centre.operation = "ADD"
        links.new(snap.outputs[0], centre.inputs[0])
        centre.inputs[1].default_value = step / 2.0
        links.new(centre.outputs[0], combine.inputs[axis])
    combine.inputs["Z"].default_value = z
    return combine.outputs["Vector"]


def cycles(bpy, scene, tmp_path, name="cycles"):
    """The grid's values (size, size, 3) as Cycles renders them (one sample, Emission pass)."""
    blend.use_cycles(scene, 1)
    scene.view_layers[0].use_pass_emit = True
    return blend.render_passes(bpy, scene, tmp_path / f"{name}.exr", "CYCLES")["Emission"][..., :3]


def ours(bpy, scene, tmp_path, name="ours"):
    """The grid's values (size, size, 3) as Photon Map renders them (its Combined: nothing else is lit)."""
    blend.small_render(scene, scene.render.resolution_x, scene.render.resolution_y, samples=1)
    scene.render.filter_size = 0.01
    return blend.render_passes(bpy, scene, tmp_path / f"{name}.exr")["Combined"][..., :3]


def cells(bpy, scene, tmp_path):
    """The cells' coordinates (size, size, 3) as Cycles' snapped coordinate socket gives them."""
    material = bpy.data.materials["Grid"]
    tree = material.node_tree
    emission = next(n for n in tree.nodes if n.type == "EMISSION")
    shown = emission.inputs["Color"].links[0].from_socket
    combine = next(n for n in tree.nodes if n.type == "COMBXYZ" or n.bl_idname == "ShaderNodeCombineXYZ")
    tree.links.new(combine.outputs["Vector"], emission.inputs["Color"])
    try:
        return cycles(bpy, scene, tmp_path, "cells")
    finally:
        tree.links.new(shown, emission.inputs["Color"])


def relative_error(ours_values, theirs, floor=1e-3):
    """Per pixel |ours - theirs| / max(|theirs|, floor), the largest over the channels."""
    return (np.abs(ours_values - theirs) / np.maximum(np.abs(theirs), floor)).max(axis=-1)
