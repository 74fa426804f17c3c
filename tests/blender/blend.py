"""Helpers for tests that drive Blender (bpy): render a scene with an engine and read its passes back."""

import make_samples
from photon_engine.core.rendering import film


def render_passes(bpy, scene, path, engine="PHOTON_MAP"):
    """Render `scene` with `engine` into a multilayer float EXR at `path`; {pass: (h, w, c)} of its view layer."""
    from photon_engine.blender import compat
    scene.render.engine = engine
    image = scene.render.image_settings
    compat.set_file_format(image, "OPEN_EXR_MULTILAYER")
    image.color_depth = "32"
    scene.render.use_file_extension = False
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True, scene=scene.name)
    return compat.standard_pass_names(film.passes_from_channels(film.read_exr(path), layer=scene.view_layers[0].name))


def use_cycles(scene, samples, seed=0, bounces=0):
    """Cycles on the CPU with a fixed seed, no denoising, adaptive sampling or light threshold."""
    cy = scene.cycles
    cy.device = "CPU"
    cy.samples = samples
    cy.seed = seed
    cy.use_denoising = False
    cy.use_adaptive_sampling = False
    cy.light_sampling_threshold = 0.0
    cy.max_bounces = bounces
    cy.diffuse_bounces = bounces
    cy.glossy_bounces = bounces
    cy.transmission_bounces = bounces
    cy.transparent_max_bounces = 8
    cy.caustics_reflective = True
    cy.caustics_refractive = True
    cy.sample_clamp_direct = 0.0
    cy.sample_clamp_indirect = 0.0
    cy.blur_glossy = 0.0
    layer = scene.view_layers[0]
    layer.use_pass_diffuse_direct = True
    layer.use_pass_diffuse_indirect = True
    layer.use_pass_diffuse_color = True


def cycles_direct_diffuse(passes):
    """Cycles' direct diffuse radiance: Diffuse Direct x Diffuse Color."""
    return passes["Diffuse Direct"] * passes["Diffuse Color"]


def diffuse_material(bpy, name, color):
    return make_samples.diffuse_material(name, color)


def add_plane(bpy, scene, name="Floor", size=20.0, material=None, location=(0.0, 0.0, 0.0)):
    h = size / 2.0
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], [], [(0, 1, 2, 3)])
    if material is not None:
        mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    scene.collection.objects.link(obj)
    return obj


def add_camera(bpy, scene, location=(0.0, 0.0, 10.0), rotation=(0.0, 0.0, 0.0), ortho_scale=None, lens=50.0):
    return make_samples.add_camera(scene, location, rotation, lens=lens, ortho_scale=ortho_scale)


def add_collection_instances(bpy, scene, collection, prefix, offsets):
    """Empties named prefix 0, 1, ... that instance `collection`, one at each offset (x, y, z)."""
    for i, offset in enumerate(offsets):
        empty = bpy.data.objects.new(f"{prefix} {i}", None)
        empty.instance_type = "COLLECTION"
        empty.instance_collection = collection
        empty.location = offset
        scene.collection.objects.link(empty)


def add_light(bpy, scene, kind, name=None, location=(0.0, 0.0, 3.0), rotation=(0.0, 0.0, 0.0), **props):
    data = bpy.data.lights.new(name or kind.title(), kind)
    for key, value in props.items():
        setattr(data, key, value)
    obj = bpy.data.objects.new(name or kind.title(), data)
    obj.location = location
    obj.rotation_euler = rotation
    scene.collection.objects.link(obj)
    return obj


def small_render(scene, width, height, samples=16):
    scene.render.resolution_x = width
    scene.render.resolution_y = height
    scene.render.resolution_percentage = 100
    scene.photon_map.samples = samples
