"""Evaluated depsgraph -> one core Scene: the depsgraph's instances read into the builder, one reader per kind
of data: meshes.py (meshes, and what Blender turns into meshes), material_table.py (materials and their
textures), bakes.py (the inputs Cycles bakes for them), media.py (the materials' and the world's volumes),
lights.py, camera.py, world.py, and unsupported.py (what is not rendered, named).

Meshes are read with modifiers applied (the evaluated objects), triangulated
by Blender (loop triangles), and transformed to world space here in float64
before the builder rebases everything near the origin. Mesh data shared by
many instances is read once.
"""

from ...core.scene.records import SceneBuilder
from ..materials import Reading
from . import world
from .camera import animation_views, convert_camera, render_size
from .lights import convert_light
from .bakes import bake_inputs
from .matrices import matrix_of
from .media import Media
from .meshes import SURFACE_TYPES, Surfaces
from .volume_objects import VolumeObjects
from .unsupported import Unsupported, instance_name

__all__ = ["scene_from_depsgraph", "render_size", "animation_views", "convert_camera", "convert_light",
           "SURFACE_TYPES"]


def scene_from_depsgraph(depsgraph, bake=True, views=()):
    """(core Scene, warnings) for what the depsgraph renders; bake: whether inputs that need Cycles to bake
    them are baked (at the scene's Bake Resolution); views: the cameras of all the frames rendered with the
    same photon maps (animation_views), in world space."""
    images = Reading()  # images read once however many materials use them
    # Inputs that need Cycles to bake them are baked first, from the original objects and materials, before
    # anything evaluated is read: a bake changes a material's nodes for a moment, and Blender evaluates
    # them again.
    images.baked = bake_inputs(depsgraph) if bake else {}
    scene = depsgraph.scene
    warnings = []
    builder = SceneBuilder()
    if scene.camera is not None:
        builder.camera_to_world = matrix_of(scene.camera.matrix_world)   # programs' Camera coordinates
    unsupported = Unsupported()
    unsupported.scene(scene)
    media = Media(builder, warnings)
    media.world(scene.world)
    surfaces = Surfaces(builder, images, warnings, media)
    lights = _read_instances(depsgraph, surfaces, VolumeObjects(builder, warnings), unsupported, warnings)
    camera = convert_camera(scene, depsgraph, warnings)
    background, environment, sun = world.convert(scene, builder, images, warnings)
    lights += [sun] if sun is not None else []
    built = builder.build(camera=camera, lights=lights, world=background,
                          film_transparent=scene.render.film_transparent, environment=environment, views=tuple(views))
    # a material read once per object says the same things for each: once is enough
    return built, list(dict.fromkeys(warnings + unsupported.warnings()))


def _read_instances(depsgraph, surfaces, volumes, unsupported, warnings):
    """Add every surface and Volume object the depsgraph renders to the builder (surfaces, volumes); the
    light records."""
    lights = []
    pending, meshed = {}, set()
    for inst in depsgraph.object_instances:
        obj = inst.object
        # A render's depsgraph has already left out objects hidden from rendering;
        # a viewport one has not.
        if obj.original.hide_render:
            continue
        unsupported.instance(inst)
        # show_self is off for an emitter that hides itself
        if not inst.show_self:
            continue
        if obj.type == "LIGHT":
            record = convert_light(obj, matrix_of(inst.matrix_world), warnings)
            if record is not None:
                lights.append(record)
        elif obj.type == "VOLUME":
            volumes.add(obj, matrix_of(inst.matrix_world), instance_name(inst))
        elif obj.type in SURFACE_TYPES:
            if obj.type != "MESH" and not inst.is_instance:
                # A curve, text, surface or metaball is evaluated into a mesh that the depsgraph gives as an
                # instance of the object (the one Cycles draws): the object is converted here only when
                # that mesh does not come.
                pending[obj.name] = (obj, matrix_of(inst.matrix_world), inst.random_id)   # (not an instance)
                continue
            if inst.is_instance and inst.parent is not None and inst.parent.name == obj.name:
                meshed.add(obj.name)
            surfaces.add(obj, matrix_of(inst.matrix_world), instance_name(inst), inst.random_id,
                         inst.parent if inst.is_instance else None, inst.is_instance)
    for name, (obj, matrix, random_id) in pending.items():
        if name not in meshed:
            surfaces.add(obj, matrix, name, random_id)
    return lights
