"""Builds the sample .blend files beside this script. Run: ./dev python sample_blends/make_samples.py [NAME ...]

cornell_box.blend      the Cornell box: diffuse white, red and green walls, two
                       white boxes, a square area light under the ceiling, black world.
cornell_spheres.blend  the same box with a mirror sphere and a glass sphere: the
                       glass focuses the light into a caustic on the floor.
metal_ring.blend       a mirror-metal ring on a floor under a low sun: the cardioid
                       caustic of a coffee cup.
depth_of_field.blend   the Cornell box through a wide-open six-bladed lens focused
                       on the short box: what is behind it blurs.
textured_box.blend     the box with a checker floor (an 8-bit sRGB image) and a striped
                       back wall (a float image, scaled by a Mapping node, from a second
                       UV map), both packed in the file.
glass_in_hdri.blend    a glass ball and a red box on a white floor lit by an HDRI alone (a
                       float image packed in the file, turned by a Mapping node): its sun
                       focuses into a caustic under the ball, its sky fills the shadows.
glass_under_sky.blend  the same objects under Blender's Sky Texture: the sky rendered into an
                       image by Cycles at export, its sun disc a sun light of its own.
compositing.blend      the glass and mirror spheres box, small, whose compositor
                       recombines the passes: caustics boosted, indirect light tinted.
window_room.blend      a closed room on a wide ground, lit through one window by a low
                       sun and a blue sky: the light comes from far outside what is seen.

The scene functions are also used by the tests, which build the same scenes
in memory. mirror_caustic() (a point lamp's caustic in a flat mirror, for
docs/mirror_caustic.png) is built in memory only and not saved.
"""

import math
import os
import sys

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
for _path in (ROOT, HERE):
    if _path not in sys.path:
        sys.path.insert(0, _path)
from photon_engine.blender import compat  # noqa: E402  (the engine's Blender version differences)
from scene_data import CORNELL_BOXES, CORNELL_WALLS, COLORS  # noqa: E402  (what the core's tests share)
from scene_data import (ROOM_BLOCKS, ROOM_CAMERA, ROOM_COLORS, ROOM_GROUND, ROOM_SKY,  # noqa: E402
                        ROOM_SUN)


def reset():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


def node_material(name, node_type, **inputs):
    """A material whose surface is one shader node of `node_type`, with the given input values."""
    mat = bpy.data.materials.new(name)
    if mat.node_tree is None:  # Blender before 5.0 creates materials without nodes
        mat.use_nodes = True
    tree = mat.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    bsdf = tree.nodes.new(node_type)
    for key, value in inputs.items():
        bsdf.inputs[key].default_value = (*value, 1.0) if key == "Color" else value
    tree.links.new(bsdf.outputs[0], out.inputs["Surface"])
    if "Color" in inputs:
        mat.diffuse_color = (*inputs["Color"], 1.0)
    return mat


def diffuse_material(name, color):
    return node_material(name, "ShaderNodeBsdfDiffuse", Color=color)


def glossy_material(name, color, roughness=0.0):
    """A metal or mirror."""
    return node_material(name, "ShaderNodeBsdfGlossy", Color=color, Roughness=roughness)


def glass_material(name, ior=1.5, color=(1.0, 1.0, 1.0), roughness=0.0):
    return node_material(name, "ShaderNodeBsdfGlass", Color=color, IOR=ior, Roughness=roughness)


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


def add_camera(scene, location, rotation, lens=50.0, ortho_scale=None):
    """A camera (orthographic when ortho_scale is given), made the scene's camera."""
    data = bpy.data.cameras.new("Camera")
    data.lens = lens
    data.sensor_width = 36.0
    if ortho_scale is not None:
        data.type = "ORTHO"
        data.ortho_scale = ortho_scale
    cam = bpy.data.objects.new("Camera", data)
    cam.location = location
    cam.rotation_euler = rotation
    scene.collection.objects.link(cam)
    scene.camera = cam
    return cam


def finish(scene, resolution):
    """A black world, a square resolution, and Photon Map as the scene's engine."""
    black_world(scene)
    use_photon_map(scene)
    scene.render.resolution_x = resolution
    scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    return scene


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
    materials = {name: diffuse_material(name, color) for name, color in COLORS.items()}
    for name, (vertices, color) in CORNELL_WALLS.items():
        mesh_object(name, vertices, [(0, 1, 2, 3)], materials[color], scene)
    for name, (size, location, degrees) in CORNELL_BOXES.items():
        box_object(name, size, location, math.radians(degrees), materials["White"], scene)

    light_data = bpy.data.lights.new("Area Light", "AREA")
    light_data.shape = "SQUARE"
    light_data.size = 0.5
    light_data.energy = light_power
    light = bpy.data.objects.new("Area Light", light_data)
    light.location = (0.0, 0.0, 1.98)  # just under the ceiling, facing down (-Z)
    scene.collection.objects.link(light)

    add_camera(scene, (0.0, -4.0, 1.0), (math.radians(90.0), 0.0, 0.0), lens=50.0)
    return finish(scene, resolution)


def sphere_object(name, radius, location, material, scene, subdivisions=4):
    """A smooth-shaded icosphere."""
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=subdivisions, radius=radius, location=location)
    obj = bpy.context.active_object
    obj.name = name
    obj.data.name = name
    obj.data.materials.append(material)
    for polygon in obj.data.polygons:
        polygon.use_smooth = True
    if obj.name not in scene.collection.objects and obj.users_collection[0] != scene.collection:
        scene.collection.objects.link(obj)
    return obj


def cornell_spheres(resolution=512, light_power=40.0):
    """The Cornell box with a mirror sphere (left, back) and a glass sphere (right, front) instead of boxes."""
    scene = cornell_box(resolution, light_power)
    scene.name = "Cornell Spheres"
    for name in ("Tall Box", "Short Box"):
        bpy.data.objects.remove(bpy.data.objects[name], do_unlink=True)
    sphere_object("Mirror Sphere", 0.35, (-0.45, 0.35, 0.35), glossy_material("Mirror", (0.9, 0.9, 0.9)), scene)
    sphere_object("Glass Sphere", 0.35, (0.45, -0.3, 0.35), glass_material("Glass", 1.5), scene)
    return scene


def metal_ring(resolution=512, sun_strength=4.0, sun_elevation=20.0):
    """A thin-walled mirror ring (a cylinder with a Solidify modifier) on a white floor, a low sun."""
    scene = reset()
    scene.name = "Metal Ring"
    floor = diffuse_material("Floor", (0.8, 0.8, 0.8))
    mesh_object("Floor", [(-4, -4, 0), (4, -4, 0), (4, 4, 0), (-4, 4, 0)], [(0, 1, 2, 3)], floor, scene)
    bpy.ops.mesh.primitive_cylinder_add(vertices=128, radius=1.0, depth=0.5, end_fill_type="NOTHING",
                                        location=(0.0, 0.0, 0.25))
    ring = bpy.context.active_object
    ring.name = "Ring"
    ring.data.materials.append(glossy_material("Polished Metal", (0.9, 0.85, 0.7)))
    for polygon in ring.data.polygons:
        polygon.use_smooth = True
    solidify = ring.modifiers.new("Wall", "SOLIDIFY")
    solidify.thickness = 0.03
    solidify.offset = 1.0   # outwards: the inner face stays at radius 1

    sun_data = bpy.data.lights.new("Sun", "SUN")
    sun_data.energy = sun_strength
    sun_data.angle = math.radians(0.5)
    sun = bpy.data.objects.new("Sun", sun_data)
    # sun_elevation degrees above the horizon, shining from the left (towards +x)
    sun.rotation_euler = (math.radians(90.0 - sun_elevation), 0.0, math.radians(-90.0))
    scene.collection.objects.link(sun)

    add_camera(scene, (0.0, -3.2, 3.6), (math.radians(42.0), 0.0, 0.0), lens=40.0)
    return finish(scene, resolution)


# The compositing sample's recombination of the passes: Emission + Direct +
# Specular + CAUSTICS_GAIN x Caustics + Indirect x INDIRECT_TINT.
CAUSTICS_GAIN = 2.0
INDIRECT_TINT = (1.0, 0.85, 0.7)


def compositor_output(scene):
    """An empty compositor node tree for `scene`, and the input socket that takes the composite.

    From Blender 5.0 the compositor is a node group of its own (the
    compositing_node_group, in 5.3 the active compositor effect's) whose
    Group Output is the result; before 5.0 it is the scene's own tree ending
    in a Composite node.
    """
    tree = compat.compositor_tree(scene)
    tree.nodes.clear()
    if tree.is_embedded_data:   # scene.node_tree, before 5.0
        output = tree.nodes.new("CompositorNodeComposite")
    else:
        tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
        output = tree.nodes.new("NodeGroupOutput")
    scene.render.use_compositing = True
    return tree, output.inputs["Image"]


def mix_colors(tree, blend_type, a, b, label, location):
    """A compositor node giving a `blend_type` b ('ADD', 'MULTIPLY') at full factor; returns its output.

    a and b are output sockets to link, or RGB values. Blender 5.0 mixes
    colours with the generic Mix node; before 5.0 the compositor has its own.
    """
    if hasattr(bpy.types, "CompositorNodeMixRGB"):
        node = tree.nodes.new("CompositorNodeMixRGB")
        factor, in_a, in_b = node.inputs[0], node.inputs[1], node.inputs[2]
        out = node.outputs[0]
    else:
        node = tree.nodes.new("ShaderNodeMix")
        node.data_type = "RGBA"
        sockets = {s.identifier: s for s in (*node.inputs, *node.outputs)}
        factor, in_a, in_b = sockets["Factor_Float"], sockets["A_Color"], sockets["B_Color"]
        out = sockets["Result_Color"]
    node.blend_type = blend_type
    node.label = label
    node.location = location
    factor.default_value = 1.0
    for socket, value in ((in_a, a), (in_b, b)):
        if isinstance(value, bpy.types.NodeSocket):
            tree.links.new(value, socket)
        else:
            socket.default_value = (*value, 1.0)
    return out


def recombine_passes(scene, caustics_gain, indirect_tint):
    """Compositor: Emission + Direct + Specular + caustics_gain x Caustics + Indirect x indirect_tint."""
    tree, composite = compositor_output(scene)
    layers = tree.nodes.new("CompositorNodeRLayers")
    layers.scene = scene
    layers.location = (-700.0, 0.0)
    passes = layers.outputs
    caustics = mix_colors(tree, "MULTIPLY", passes["Caustics"], (caustics_gain,) * 3, "Caustics Gain",
                          (-400.0, -250.0))
    indirect = mix_colors(tree, "MULTIPLY", passes["Indirect"], indirect_tint, "Indirect Tint", (-400.0, -450.0))
    total = mix_colors(tree, "ADD", passes["Emission"], passes["Direct"], "+ Direct", (-400.0, 200.0))
    total = mix_colors(tree, "ADD", total, passes["Specular"], "+ Specular", (-200.0, 150.0))
    total = mix_colors(tree, "ADD", total, caustics, "+ Caustics", (0.0, 100.0))
    total = mix_colors(tree, "ADD", total, indirect, "+ Indirect", (200.0, 50.0))
    tree.links.new(total, composite)
    composite.node.location = (450.0, 50.0)
    return tree


def use_photon_map(scene):
    """Make Photon Map the scene's engine (registering it first), so that Render Layers nodes show its passes."""
    import photon_engine
    photon_engine.register()
    scene.render.engine = "PHOTON_MAP"


def depth_of_field(resolution=512, light_power=40.0, fstop=0.2, blades=6):
    """The Cornell box through a wide-open six-bladed lens focused on the short box: the tall box behind
    it, the back wall and the light blur by the aperture (a 50 mm lens at f/0.2 opens 125 mm wide)."""
    scene = cornell_box(resolution, light_power)
    scene.name = "Depth of Field"
    dof = scene.camera.data.dof
    dof.use_dof = True
    dof.focus_object = bpy.data.objects["Short Box"]
    dof.aperture_fstop = fstop
    dof.aperture_blades = blades
    dof.aperture_rotation = math.radians(15.0)
    return scene


def checker_image(name="Checker", n=8, colors=((0.9, 0.75, 0.2), (0.15, 0.3, 0.8))):
    """An n x n checker as an 8-bit sRGB image (its values encoded, as a PNG's are)."""
    image = bpy.data.images.new(name, n, n)
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    pick = ((i + j) % 2)[..., None]
    rgb = np.where(pick == 0, np.array(colors[0]), np.array(colors[1]))
    rgba = np.concatenate([rgb, np.ones((n, n, 1))], axis=2).astype(np.float32)
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    image.pack()        # saved inside the .blend
    return image


def stripes_image(name="Stripes", w=6, h=2):
    """Vertical stripes of three colours as a float (linear) image."""
    image = bpy.data.images.new(name, w, h, float_buffer=True)
    colors = np.array([(0.8, 0.1, 0.1), (0.1, 0.7, 0.2), (0.9, 0.9, 0.9)])
    rgb = colors[np.arange(w) % 3][None, :, :].repeat(h, axis=0)
    image.pixels.foreach_set(np.concatenate([rgb, np.ones((h, w, 1))], axis=2).astype(np.float32).ravel())
    image.update()
    image.pack()
    return image


def textured_material(name, image, shader="ShaderNodeBsdfDiffuse", socket="Color", interpolation="Linear",
                      uv_map=None, scale=None):
    """A material of one shader whose input `socket` (None: none yet) an Image Texture of `image` drives,
    through a Mapping node of `scale` and a UV Map node of `uv_map` when given."""
    material = node_material(name, shader)
    tree = material.node_tree
    bsdf = next(n for n in tree.nodes if n.bl_idname == shader)
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image = image
    tex.interpolation = interpolation
    if socket is not None:
        tree.links.new(tex.outputs["Color"], bsdf.inputs[socket])
    vector = tex.inputs["Vector"]
    if scale is not None:
        mapping = tree.nodes.new("ShaderNodeMapping")
        mapping.inputs["Scale"].default_value = scale
        tree.links.new(mapping.outputs["Vector"], vector)
        vector = mapping.inputs["Vector"]
    if uv_map is not None:
        node = tree.nodes.new("ShaderNodeUVMap")
        node.uv_map = uv_map
        tree.links.new(node.outputs["UV"], vector)
    return material


def unit_square_uvs(obj, name="UVMap"):
    """A UV map `name` that puts each quad of the mesh on the unit square (its corners in order)."""
    mesh = obj.data
    layer = mesh.uv_layers.new(name=name)
    corners = {0: (0.0, 0.0), 1: (1.0, 0.0), 2: (1.0, 1.0), 3: (0.0, 1.0)}
    uv = np.array([corners[i % 4] for i in range(len(mesh.loops))], np.float32)
    layer.data.foreach_set("uv", uv.ravel())
    return layer


def textured_box(resolution=512, floor_shader=("ShaderNodeBsdfDiffuse", "Color")):
    """The Cornell box with a checker floor (sRGB bytes, linear interpolation) and a back wall of stripes
    (float, closest, scaled 2 x 1 by a Mapping node, from the second of two UV maps, by name)."""
    scene = cornell_box(resolution=resolution)
    scene.name = "Textured Box"
    floor, back = bpy.data.objects["Floor"], bpy.data.objects["Back Wall"]
    unit_square_uvs(floor)
    unit_square_uvs(back, "First")
    layer = unit_square_uvs(back, "Walls")
    # the second map mirrored, so that reading the wrong one shows
    uv = np.empty(len(back.data.loops) * 2, np.float32)
    layer.data.foreach_get("uv", uv)
    uv[0::2] = 1.0 - uv[0::2]
    layer.data.foreach_set("uv", uv)
    floor.data.materials[0] = textured_material("Checker Floor", checker_image(), *floor_shader)
    back.data.materials[0] = textured_material("Striped Wall", stripes_image(), interpolation="Closest",
                                               uv_map="Walls", scale=(2.0, 1.0, 1.0))
    return scene


def sky_image(name="Sky", width=256, height=128, sun_elevation=40.0, sun_azimuth=0.0, sun_radiance=120.0,
              sun_pixels=6):
    """An equirectangular HDRI as a float image: a sky graded from a pale horizon to blue overhead, a
    brownish ground, and a sun of sun_pixels x sun_pixels of radiance sun_radiance, at sun_elevation
    degrees, sun_azimuth degrees from the image's centre (which looks along +X)."""
    v = (np.arange(height) + 0.5) / height
    elevation = (v - 0.5) * 180.0
    up = np.clip(elevation / 90.0, 0.0, 1.0)[:, None]
    sky = (1.0 - up) * np.array([0.9, 0.95, 1.0]) + up * np.array([0.25, 0.45, 0.9])
    ground = np.array([0.25, 0.2, 0.15])
    rows = np.where((elevation > 0.0)[:, None], 0.8 * sky, ground)
    rgb = np.repeat(rows[:, None, :], width, axis=1)
    j = int(round((sun_elevation + 90.0) / 180.0 * height - sun_pixels / 2))
    i = int(round((0.5 - sun_azimuth / 360.0) * width - sun_pixels / 2))
    rgb[j:j + sun_pixels, i:i + sun_pixels] = sun_radiance
    image = bpy.data.images.new(name, width, height, float_buffer=True)
    rgba = np.concatenate([rgb, np.ones((height, width, 1))], axis=2).astype(np.float32)
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    image.pack()
    return image


def background_world(scene, name, strength):
    """(world, its node tree, its Background node): a new world of `scene` whose output a Background of
    `strength` feeds, its Color for the caller to link."""
    world = bpy.data.worlds.new(name)
    if world.node_tree is None:
        world.use_nodes = True
    tree = world.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputWorld")
    background = tree.nodes.new("ShaderNodeBackground")
    background.inputs["Strength"].default_value = strength
    tree.links.new(background.outputs["Background"], out.inputs["Surface"])
    scene.world = world
    return world, tree, background


def hdri_world(scene, image, strength=1.0, rotation_z=0.0):
    """A world whose Background shows `image` through an Environment Texture, turned about Z by a
    Mapping node from the Texture Coordinate's Generated output."""
    world, tree, background = background_world(scene, "HDRI", strength)
    env = tree.nodes.new("ShaderNodeTexEnvironment")
    env.image = image
    mapping = tree.nodes.new("ShaderNodeMapping")
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, rotation_z)
    coordinates = tree.nodes.new("ShaderNodeTexCoord")
    tree.links.new(coordinates.outputs["Generated"], mapping.inputs["Vector"])
    tree.links.new(mapping.outputs["Vector"], env.inputs["Vector"])
    tree.links.new(env.outputs["Color"], background.inputs["Color"])
    return world


def glass_in_hdri(resolution=512, strength=1.0):
    """A glass ball and a red box on a white floor under an HDRI's sun and sky; no other light."""
    scene = reset()
    scene.name = "Glass in HDRI"
    floor = diffuse_material("Floor", (0.8, 0.8, 0.8))
    mesh_object("Floor", [(-6, -6, 0), (6, -6, 0), (6, 6, 0), (-6, 6, 0)], [(0, 1, 2, 3)], floor, scene)
    sphere_object("Glass Ball", 0.5, (0.3, 0.0, 0.5), glass_material("Glass", 1.5), scene)
    box_object("Red Box", (0.6, 0.6, 0.6), (-1.0, 0.6, 0.0), math.radians(25.0),
               diffuse_material("Red", (0.7, 0.1, 0.08)), scene)
    add_camera(scene, (0.0, -4.5, 1.9), (math.radians(72.0), 0.0, 0.0), lens=40.0)
    finish(scene, resolution)
    # the sun 40 degrees up and 50 degrees round from the image's centre, turned on by the Mapping node to
    # stand behind the ball (110 degrees round from +X: towards +Y, a little to the left), so that the
    # caustic falls in front of it
    hdri_world(scene, sky_image(sun_azimuth=50.0), strength, rotation_z=math.radians(-60.0))
    return scene


def sky_world(scene, strength=0.2, sun_elevation=35.0, sun_rotation=-70.0):
    """A world of Blender's default Sky Texture (its sun disc included), the sun sun_elevation degrees up."""
    world, tree, background = background_world(scene, "Sky", strength)
    sky = tree.nodes.new("ShaderNodeTexSky")
    sky.sun_elevation = math.radians(sun_elevation)
    sky.sun_rotation = math.radians(sun_rotation)
    tree.links.new(sky.outputs["Color"], background.inputs["Color"])
    return world


def glass_under_sky(resolution=512, strength=0.2):
    """The glass_in_hdri objects under Blender's Sky Texture instead of the HDRI."""
    scene = glass_in_hdri(resolution)
    scene.name = "Glass under Sky"
    sky_world(scene, strength)
    return scene


def compositing(resolution=128, light_power=40.0):
    """The glass and mirror spheres box, small, composited with the caustics boosted and the indirect light tinted."""
    scene = cornell_spheres(resolution, light_power)
    scene.name = "Compositing"
    recombine_passes(scene, CAUSTICS_GAIN, INDIRECT_TINT)
    return scene


def window_room(resolution=512):
    """A room of thick walls lit through one window by a low sun and the sky (scene_data.ROOM_*)."""
    from mathutils import Vector
    scene = reset()
    scene.name = "Window Room"
    materials = {name: diffuse_material(name, color) for name, color in ROOM_COLORS.items()}
    for name, (size, location, rotation, material) in ROOM_BLOCKS.items():
        box_object(name, size, location, math.radians(rotation), materials[material], scene)
    half, z, material = 0.5 * ROOM_GROUND[0], ROOM_GROUND[1], ROOM_GROUND[2]
    mesh_object("Ground", [(-half, -half, z), (half, -half, z), (half, half, z), (-half, half, z)],
                [(0, 1, 2, 3)], materials[material], scene)
    sun_data = bpy.data.lights.new("Sun", "SUN")
    sun_data.energy = ROOM_SUN["strength"]
    sun_data.angle = math.radians(ROOM_SUN["angle"])
    sun = bpy.data.objects.new("Sun", sun_data)
    sun.rotation_euler = (math.radians(90.0 - ROOM_SUN["elevation"]), 0.0, math.radians(ROOM_SUN["azimuth"]))
    scene.collection.objects.link(sun)
    eye, target = Vector(ROOM_CAMERA["eye"]), Vector(ROOM_CAMERA["target"])
    rotation = (target - eye).to_track_quat("-Z", "Y").to_euler()
    add_camera(scene, eye, rotation, lens=ROOM_CAMERA["lens"])
    finish(scene, resolution)
    _, tree, background = background_world(scene, "Sky", ROOM_SKY[1])
    background.inputs["Color"].default_value = (*ROOM_SKY[0], 1.0)
    return scene


def mirror_caustic(resolution=320, lamp_power=60.0):
    """A point lamp (radius 0) under an open-bottomed shade over a flat mirror, tilted towards the back wall
    of a room open towards the camera (4:3): the mirror throws a bright patch of the lamp's light onto the
    wall, which the lamp does not light directly. A path tracer cannot find that patch: from the wall, a path
    reaches a lamp of no size through a perfect mirror with probability 0. Made in memory for
    docs/mirror_caustic.png, not saved."""
    scene = reset()
    scene.name = "Mirror Caustic"
    white = diffuse_material("White", (0.8, 0.8, 0.8))
    grey = diffuse_material("Grey", (0.5, 0.5, 0.5))
    # a room 3 m wide, 3 m deep, 2 m high, open towards the camera (y = -1)
    walls = {"Floor": ([(-1.5, -1, 0), (1.5, -1, 0), (1.5, 2, 0), (-1.5, 2, 0)], grey),
             "Ceiling": ([(-1.5, -1, 2), (-1.5, 2, 2), (1.5, 2, 2), (1.5, -1, 2)], white),
             "Back Wall": ([(-1.5, 2, 0), (1.5, 2, 0), (1.5, 2, 2), (-1.5, 2, 2)], white),
             "Left Wall": ([(-1.5, -1, 0), (-1.5, 2, 0), (-1.5, 2, 2), (-1.5, -1, 2)], white),
             "Right Wall": ([(1.5, -1, 0), (1.5, -1, 2), (1.5, 2, 2), (1.5, 2, 0)], white)}
    for name, (vertices, material) in walls.items():
        mesh_object(name, vertices, [(0, 1, 2, 3)], material, scene)
    # the shade: a box 0.3 m across and 0.25 m high without its bottom face, its opening 0.15 m below the
    # lamp, so that the lamp lights a cone of 45 degrees about the vertical and never the walls
    sx, sy, z0, z1 = 0.15, 0.15, 0.65, 0.9
    v = [(x, y, z) for z in (z0, z1) for y in (-sy, sy) for x in (-sx, sx)]
    shade = mesh_object("Shade", v, [(4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)],
                        grey, scene)
    shade.location = (0.0, 0.6, 0.0)
    lamp_data = bpy.data.lights.new("Lamp", "POINT")
    lamp_data.energy = lamp_power
    lamp_data.shadow_soft_size = 0.0
    lamp = bpy.data.objects.new("Lamp", lamp_data)
    lamp.location = (0.0, 0.6, 0.8)
    scene.collection.objects.link(lamp)
    # the mirror, 0.4 m square, tilted 30 degrees towards the back wall (its normal towards +y) on the floor
    mirror = node_material("Mirror", "ShaderNodeBsdfPrincipled", Metallic=1.0, Roughness=0.0)
    mirror.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.9, 0.9, 0.9, 1.0)
    h = 0.2
    plane = mesh_object("Mirror", [(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], [(0, 1, 2, 3)], mirror, scene)
    plane.location = (0.0, 0.6, h * math.sin(math.radians(30.0)) + 0.005)
    plane.rotation_euler = (math.radians(-30.0), 0.0, 0.0)
    add_camera(scene, (0.0, -2.6, 1.1), (math.radians(87.0), 0.0, 0.0), lens=30.0)
    finish(scene, resolution)
    scene.render.resolution_y = resolution * 3 // 4
    return scene


def volume_material(name, density, color=(1.0, 1.0, 1.0), anisotropy=0.0):
    """A material of one Principled Volume on the Volume output, no Surface: fog in a mesh that is not drawn."""
    mat = node_material(name, "ShaderNodeVolumePrincipled", Density=density, Anisotropy=anisotropy)
    tree = mat.node_tree
    out = tree.get_output_node("CYCLES")
    for link in list(out.inputs["Surface"].links):
        tree.links.remove(link)
    node = tree.nodes["Principled Volume"]
    node.inputs["Color"].default_value = (*color, 1.0)
    tree.links.new(node.outputs[0], out.inputs["Volume"])
    return mat


def spot_light(scene, name, location, target, energy, degrees, blend=0.0, radius=0.0):
    """A spot at `location` aimed at `target`, its cone `degrees` across."""
    from mathutils import Vector
    rotation = (Vector(target) - Vector(location)).to_track_quat("-Z", "Y").to_euler()
    data = bpy.data.lights.new(name, "SPOT")
    data.energy = energy
    data.spot_size = math.radians(degrees)
    data.spot_blend = blend
    data.shadow_soft_size = radius
    light = bpy.data.objects.new(name, data)
    light.location = location
    light.rotation_euler = rotation
    scene.collection.objects.link(light)
    return light


def closed_room(scene):
    """A closed room 4 m square and 3 m high of white walls, floor at z = 0; returns their material."""
    white = diffuse_material("White", (0.7, 0.7, 0.7))
    walls = {"Floor": [(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)],
             "Ceiling": [(-2, -2, 3), (-2, 2, 3), (2, 2, 3), (2, -2, 3)],
             "Back Wall": [(-2, 2, 0), (2, 2, 0), (2, 2, 3), (-2, 2, 3)],
             "Left Wall": [(-2, -2, 0), (-2, 2, 0), (-2, 2, 3), (-2, -2, 3)],
             "Right Wall": [(2, -2, 0), (2, -2, 3), (2, 2, 3), (2, 2, 0)],
             "Front Wall": [(-2, -2, 0), (-2, -2, 3), (2, -2, 3), (2, -2, 0)]}
    for name, vertices in walls.items():
        mesh_object(name, vertices, [(0, 1, 2, 3)], white, scene)
    return white


def fog_shaft(resolution=512, energy=400.0, density=0.08):
    """A spot's shaft of light through a room of thin fog: the spot high in the left wall's corner aims down
    across the room past a tall box, whose shadow cuts the shaft; the fog (Principled Volume, forward
    scattering) fills the room, in a cube with no surface a little inside the walls."""
    scene = reset()
    scene.name = "Fog Shaft"
    white = closed_room(scene)
    box_object("Pillar", (0.4, 0.4, 1.8), (-0.6, 0.5, 0.0), math.radians(20.0), white, scene)
    fog = volume_material("Fog", density, anisotropy=0.3)
    box_object("Fog", (3.96, 3.96, 2.98), (0.0, 0.0, 0.01), 0.0, fog, scene)
    # aimed from the upper left corner down towards the floor's right half
    spot_light(scene, "Spot", (-1.8, 1.7, 2.8), (0.9, -0.3, 0.0), energy, 25.0, blend=0.15, radius=0.02)
    add_camera(scene, (0.3, -1.9, 1.3), (math.radians(88.0), 0.0, 0.0), lens=18.0)
    return finish(scene, resolution)


def volume_caustic(resolution=512, energy=300.0, density=0.15):
    """A glass sphere under a narrow spot focuses its light into a room of fog: a cone of light narrowing
    to the sphere's focus and widening again to the floor's caustic (a volume caustic: light that passes
    the glass and then scatters, which a path tracer reaches only when a path from the camera scatters in
    the fog straight towards the glass and the glass refracts it onto the lamp)."""
    scene = reset()
    scene.name = "Volume Caustic"
    white = closed_room(scene)
    sphere_object("Glass Ball", 0.35, (0.0, 0.4, 2.0), glass_material("Glass", 1.5), scene)
    fog = volume_material("Fog", density)
    box_object("Fog", (3.96, 3.96, 2.98), (0.0, 0.0, 0.01), 0.0, fog, scene)
    # straight down at the ball from just under the ceiling, its cone a little wider than the ball
    spot_light(scene, "Spot", (0.0, 0.4, 2.9), (0.0, 0.4, 0.0), energy, 50.0, blend=0.1, radius=0.05)
    add_camera(scene, (0.0, -1.9, 1.4), (math.radians(88.0), 0.0, 0.0), lens=20.0)
    return finish(scene, resolution)


SAMPLES = {"cornell_box": cornell_box, "cornell_spheres": cornell_spheres, "metal_ring": metal_ring,
           "depth_of_field": depth_of_field, "textured_box": textured_box, "glass_in_hdri": glass_in_hdri,
           "glass_under_sky": glass_under_sky, "compositing": compositing, "window_room": window_room,
           "fog_shaft": fog_shaft, "volume_caustic": volume_caustic}


def save(path):
    if os.path.exists(path):
        os.remove(path)  # no .blend1 backup beside it
    bpy.ops.wm.save_as_mainfile(filepath=path, compress=True)


def main(names):
    """Make the named samples (all of them when none is named)."""
    unknown = sorted(set(names) - set(SAMPLES))
    if unknown:
        raise SystemExit(f"error: no sample named {', '.join(unknown)}; the samples are {', '.join(SAMPLES)}")
    for name, build in SAMPLES.items():
        if names and name not in names:
            continue
        build()
        path = os.path.join(HERE, f"{name}.blend")
        save(path)
        print("wrote", path, file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])
