"""Builds the sample .blend files beside this script. Run: ./dev python sample_blends/make_samples.py

cornell_box.blend  the Cornell box: diffuse white, red and green walls, two white
                   boxes, a square area light under the ceiling, black world.

The scene functions are also used by the tests, which build the same scenes
in memory.
"""

import math
import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))

# Reflectances of the original Cornell box walls, rounded.
WHITE = (0.73, 0.73, 0.73)
RED = (0.63, 0.065, 0.05)
GREEN = (0.14, 0.45, 0.091)


def reset():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


def diffuse_material(name, color):
    """A material whose surface is one Diffuse BSDF of the colour."""
    mat = bpy.data.materials.new(name)
    if mat.node_tree is None:  # Blender before 5.0 creates materials without nodes
        mat.use_nodes = True
    tree = mat.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    bsdf = tree.nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (*color, 1.0)
    tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    mat.diffuse_color = (*color, 1.0)
    return mat


def mesh_object(name, vertices, faces, material, scene):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(vertices, [], faces)
    mesh.update()
    mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    return obj


def box_object(name, size, location, rotation_z, material, scene):
    sx, sy, sz = (0.5 * s for s in size)
    v = [(x, y, z) for z in (0.0, 2 * sz) for y in (-sy, sy) for x in (-sx, sx)]
    faces = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    obj = mesh_object(name, v, faces, material, scene)
    obj.location = location
    obj.rotation_euler = (0.0, 0.0, rotation_z)
    return obj


def black_world(scene):
    world = bpy.data.worlds.new("Black")
    if world.node_tree is None:
        world.use_nodes = True
    bg = world.node_tree.nodes.get("Background")
    if bg is not None:
        bg.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        bg.inputs["Strength"].default_value = 0.0
    world.color = (0.0, 0.0, 0.0)
    scene.world = world
    return world


def cornell_box(resolution=512, light_power=40.0):
    """The Cornell box sample: a 2 m box open towards the camera, z up, floor at z = 0."""
    scene = reset()
    scene.name = "Cornell Box"
    white, red, green = (diffuse_material(n, c) for n, c in (("White", WHITE), ("Red", RED), ("Green", GREEN)))
    walls = {
        "Floor": ([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], white),
        "Ceiling": ([(-1, -1, 2), (-1, 1, 2), (1, 1, 2), (1, -1, 2)], white),
        "Back Wall": ([(-1, 1, 0), (1, 1, 0), (1, 1, 2), (-1, 1, 2)], white),
        "Left Wall": ([(-1, -1, 0), (-1, 1, 0), (-1, 1, 2), (-1, -1, 2)], red),
        "Right Wall": ([(1, -1, 0), (1, -1, 2), (1, 1, 2), (1, 1, 0)], green),
    }
    for name, (vertices, material) in walls.items():
        mesh_object(name, vertices, [(0, 1, 2, 3)], material, scene)
    box_object("Tall Box", (0.6, 0.6, 1.2), (-0.35, 0.3, 0.0), math.radians(18.0), white, scene)
    box_object("Short Box", (0.6, 0.6, 0.6), (0.4, -0.35, 0.0), math.radians(-17.0), white, scene)

    light_data = bpy.data.lights.new("Area Light", "AREA")
    light_data.shape = "SQUARE"
    light_data.size = 0.5
    light_data.energy = light_power
    light = bpy.data.objects.new("Area Light", light_data)
    light.location = (0.0, 0.0, 1.98)  # just under the ceiling, facing down (-Z)
    scene.collection.objects.link(light)

    cam_data = bpy.data.cameras.new("Camera")
    cam_data.lens = 50.0
    cam_data.sensor_width = 36.0
    cam = bpy.data.objects.new("Camera", cam_data)
    cam.location = (0.0, -4.0, 1.0)
    cam.rotation_euler = (math.radians(90.0), 0.0, 0.0)
    scene.collection.objects.link(cam)
    scene.camera = cam

    black_world(scene)
    scene.render.resolution_x = resolution
    scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    return scene


def save(path):
    bpy.ops.wm.save_as_mainfile(filepath=path, compress=True)


def main():
    cornell_box()
    save(os.path.join(HERE, "cornell_box.blend"))
    print("wrote", os.path.join(HERE, "cornell_box.blend"), file=sys.stderr)


if __name__ == "__main__":
    main()
