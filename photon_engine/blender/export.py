"""Evaluated depsgraph -> one core Scene: meshes, instances, materials, lights, camera, world.

Meshes are read with modifiers applied (the evaluated objects), triangulated
by Blender (loop triangles), and transformed to world space here in float64
before the builder rebases everything near the origin. Mesh data shared by
many instances is read once.
"""

import math
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from ..core.scene.records import (IDENTITY_UV_MAP, AreaLight, Camera, Environment, PointLight, SceneBuilder, SpotLight,
                          SunLight)
from . import compat
from .materials import Reading, material_row, world_light
from .unsupported import Unsupported, instance_name

# Object types that have a surface (Blender converts them to meshes for rendering).
SURFACE_TYPES = {"MESH", "CURVE", "SURFACE", "META", "FONT"}


def render_size(scene):
    """Rendered width and height in pixels, with the resolution percentage applied."""
    r = scene.render
    scale = r.resolution_percentage / 100.0
    return max(1, int(r.resolution_x * scale)), max(1, int(r.resolution_y * scale))


def scene_from_depsgraph(depsgraph, bake=True, views=()):
    """(core Scene, warnings) for what the depsgraph renders; bake: whether inputs that need Cycles to bake
    them are baked (at the scene's Bake Resolution); views: the cameras of all the frames rendered with the
    same photon maps (animation_views), in world space."""
    images = Reading()  # images read once however many materials use them
    # Inputs that need Cycles to bake them are baked first, from the original objects and materials, before
    # anything evaluated is read: a bake changes a material's nodes for a moment, and Blender evaluates
    # them again.
    images.baked = _bake_inputs(depsgraph) if bake else {}
    scene = depsgraph.scene
    warnings = []
    builder = SceneBuilder()
    unsupported = Unsupported()
    unsupported.scene(scene)
    surfaces = _Surfaces(builder, images, warnings, unsupported)
    lights = _read_instances(depsgraph, surfaces, unsupported, warnings)
    camera = camera_record(scene, depsgraph, warnings)
    world, image = world_light(scene.world, warnings, images, scene.photon_map.world_resolution)
    environment = None
    if image is not None:
        index = builder.texture(image.key, image.pixels, image.interpolation, "REPEAT", name=image.name,
                                encoding=image.encoding)
        environment = Environment(index, image.strength, image.frame)
        if image.sun is not None:
            toward, size, irradiance = image.sun
            lights.append(SunLight(f"{scene.world.name} (sun disc)", -np.asarray(toward, np.float64),
                                   np.asarray(irradiance, np.float64), float(size), camera_visible=True))
    built = builder.build(camera=camera, lights=lights, world=world, film_transparent=scene.render.film_transparent,
                          environment=environment, views=tuple(views))
    # a material read once per object says the same things for each: once is enough
    return built, list(dict.fromkeys(warnings + unsupported.warnings()))


def _read_instances(depsgraph, surfaces, unsupported, warnings):
    """Add every surface the depsgraph renders to the builder (surfaces); the light records."""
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
            record = light_record(obj, _matrix(inst.matrix_world), warnings)
            if record is not None:
                lights.append(record)
        elif obj.type in SURFACE_TYPES:
            if obj.type != "MESH" and not inst.is_instance:
                # A curve, text, surface or metaball is evaluated into a mesh that the depsgraph gives as an
                # instance of the object (the one Cycles draws): the object is converted here only when
                # that mesh does not come.
                pending[obj.name] = (obj, _matrix(inst.matrix_world))
                continue
            if inst.is_instance and inst.parent is not None and inst.parent.name == obj.name:
                meshed.add(obj.name)
            surfaces.add(obj, _matrix(inst.matrix_world), instance_name(inst))
    for name, (obj, matrix) in pending.items():
        if name not in meshed:
            surfaces.add(obj, matrix, name)
    return lights


class _Surfaces:
    """Adds surface objects to the builder, reading each mesh and material once."""

    def __init__(self, builder, images, warnings, unsupported):
        self.builder, self.images, self.warnings, self.unsupported = builder, images, warnings, unsupported
        self.meshes = {}
        self.materials = {}     # material key -> (index in the builder, the UV map its texture reads or None)

    def add(self, obj, matrix, name):
        """Add an evaluated surface object at `matrix` (4, 4) under `name`, without the faces of its
        volume-only materials (unsupported.left_out)."""
        mesh = _mesh_arrays(obj, self.meshes, self.warnings)
        if mesh is None:
            return
        # slots are the object's (a slot may link its material to the object, not the mesh)
        slots = [s.material for s in obj.material_slots] or list(mesh.materials) or [None]
        drawn = [not self.unsupported.left_out(m, obj.name) for m in slots]
        entries = [_material(self.builder, m, self.materials, self.images, self.warnings, obj) if shown
                   else (-1, None) for m, shown in zip(slots, drawn)]
        material = np.array([index for index, _ in entries], dtype=np.int64)
        local_material = np.clip(mesh.material_index, 0, len(slots) - 1)
        uv = _triangle_uvs(obj.name, mesh, [layer for _, layer in entries], local_material, self.warnings)
        # NaN and infinite vertices pass through (validate() drops their triangles, by name)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            world_pos = mesh.positions @ matrix[:3, :3].T + matrix[:3, 3]
            world_normals = mesh.normals.reshape(-1, 3) @ _normal_matrix(matrix).T
            world_normals /= np.linalg.norm(world_normals, axis=1, keepdims=True)
        triangles, normals = mesh.triangles, world_normals.reshape(-1, 3, 3)
        if not all(drawn):
            keep = np.asarray(drawn)[local_material]
            if not keep.any():
                return
            triangles, normals, local_material = triangles[keep], normals[keep], local_material[keep]
            uv = uv[keep] if uv is not None else None
        self.builder.add_mesh(name, world_pos, triangles, normals, material[local_material], uv=uv)


# --- materials and textures ------------------------------------------------------

def _bake_inputs(depsgraph):
    """{(material name, node name, input identifier, object name): (pixels, UV map name) or the BakeError}
    for every input of the materials of the depsgraph's surface objects that Photon Map does not read node
    by node, baked by Cycles on each object (material_bake) at the scene's Bake Resolution; {} when it is
    0. The materials are read from their originals, without their images' pixels."""
    scene = depsgraph.scene.original
    width = int(getattr(scene.photon_map, "bake_resolution", 0))
    if width <= 0:
        return {}
    from . import material_bake
    # the originals first: nothing evaluated is held while the bakes run
    pairs = []
    for obj in depsgraph.objects:
        if obj.type in SURFACE_TYPES and not obj.original.hide_render:
            for slot in obj.material_slots:
                if slot.material is not None and (obj.original, slot.material.original) not in pairs:
                    pairs.append((obj.original, slot.material.original))
    wanted = {}
    for _, material in pairs:
        if material.name_full not in wanted:
            probe = Reading(probing=True)
            material_row(material, [], probe)
            wanted[material.name_full] = list(probe.unread)
    baked = {}
    refused = material_bake.refusal()
    for obj, material in pairs:
        for shown_name, node_name, identifier in wanted[material.name_full]:
            if refused is not None:
                baked[shown_name, node_name, identifier, obj.name_full] = refused
                continue
            node = material.node_tree.nodes.get(node_name)
            socket = next((s for s in node.inputs if s.identifier == identifier), None) if node else None
            try:
                if socket is None:
                    raise material_bake.BakeError("the input is not in the material's own nodes")
                result = material_bake.bake_input(obj, material, socket, width, scene.frame_current)
            except material_bake.BakeError as error:
                result = error
            baked[shown_name, node_name, identifier, obj.name_full] = result
    if baked and depsgraph.mode != "RENDER":
        # the bakes evaluated this (the view layer's) depsgraph with their nodes: the materials as they are
        # again (a render's depsgraph is one of its own, which the bakes leave alone)
        depsgraph.update()
    return baked


def _material(builder, material, known, images, warnings, obj=None):
    """(the builder's index of a Blender material, the UV map name its texture reads or None), reading each
    material once and registering its texture's image with the builder; a material with inputs baked on
    each object (images.baked: _bake_inputs) once per object `obj`, with that object's bakes."""
    key = _material_key(material)
    object_name = obj.original.name_full if obj is not None else None
    own = (key, object_name)
    if own in known:
        return known[own]
    if material is not None and obj is not None and any(k[0] == material.name and k[3] == object_name
                                                        for k in images.baked):
        images.bake_key = object_name
        key = own
    elif key in known:
        return known[key]
    try:
        row = material_row(material, warnings, images)
    finally:
        images.bake_key = None
    mix = row.pop("mix", None)
    layer = _register_textures(builder, row, None)
    if mix is not None:
        weight, second = mix
        second_layer = _register_textures(builder, second, layer)
        layer = layer or second_layer
        row["mix_texture"] = builder.texture(weight.key, weight.pixels, weight.interpolation, weight.extension,
                                             name=weight.name, encoding=weight.encoding)
        row["mix_uv_map"] = weight.uv_map
        if layer is not None and (weight.coordinates, weight.uv_layer) != layer:
            warnings.append(f"Material '{material.name}': the texture that blends its shaders reads other "
                            "coordinates than its other textures; Photon Map gives it theirs")
        layer = layer or (weight.coordinates, weight.uv_layer)
        # lights are made of the first row's emission: the second shows the same
        second.update(name=f"{row.get('name', key)} (blended)", emission=row.get("emission", (0.0, 0.0, 0.0)),
                      emission_texture=row.get("emission_texture", -1),
                      emission_uv_map=row.get("emission_uv_map", IDENTITY_UV_MAP))
        row["mix_with"] = builder.material((key, "blended"), **second)
    known[key] = (builder.material(key, **row), layer)
    return known[key]


def _register_textures(builder, row, layer):
    """Register a material row's textures with the builder (their indices replace them in the row); the
    (coordinates, UV map) they read, the normal map's first, or `layer` when they read none."""
    found = None
    # the normal map first: the colour texture's UV map, when both have one, is the one both read
    for field, map_field in (("emission_texture", "emission_uv_map"), ("alpha_texture", "alpha_uv_map"),
                             ("roughness_texture", "roughness_uv_map"),
                             ("normal_texture", "normal_uv_map"), ("texture", "uv_map")):
        texture = row.pop(field, None)
        if texture is not None:
            row[field] = builder.texture(texture.key, texture.pixels, texture.interpolation, texture.extension,
                                         name=texture.name, encoding=texture.encoding)
            row[map_field] = texture.uv_map
            found = (texture.coordinates, texture.uv_layer)
    return found or layer


def _triangle_uvs(object_name, mesh, layers, local_material, warnings):
    """(nt, 3, 2) texture coordinates of a mesh's triangles, each as its material's texture reads them
    (layers: per slot (what the coordinates are, UV map name ("" for the active render map)), or None for
    no texture); None when no material has a texture. Generated coordinates are the object's x, y across
    its texture space (0 to 1), Object coordinates its x, y as they are."""
    if all(layer is None for layer in layers):
        return None
    uv = np.zeros((len(mesh.triangles), 3, 2), np.float32)
    for slot, layer in enumerate(layers):
        if layer is None:
            continue
        at = local_material == slot
        coordinates, name = layer
        if coordinates != "UV":
            corners = mesh.positions[mesh.triangles[at]][..., :2]
            if coordinates == "GENERATED":
                low = mesh.texspace_location[:2] - mesh.texspace_size[:2]
                span = 2.0 * np.where(mesh.texspace_size[:2] != 0.0, mesh.texspace_size[:2], 1.0)
                corners = (corners - low) / span
            uv[at] = corners
            continue
        name = name or mesh.uv_active_render
        corners = mesh.uv_layers.get(name)
        if corners is None:
            if mesh.uv_layers:
                fallback = mesh.uv_active_render or next(iter(mesh.uv_layers))
                warnings.append(f"Object '{object_name}': there is no UV map '{name}'; its texture reads "
                                f"'{fallback}'")
                corners = mesh.uv_layers[fallback]
            else:
                warnings.append(f"Object '{object_name}': a texture reads UVs, but the mesh has no UV map; "
                                "it shows the texture's corner texel")
                continue
        uv[at] = corners[at]
    return uv


# --- meshes ----------------------------------------------------------------------

def _matrix(m):
    # matrix_world of an instance is reused by the iterator: copy it now.
    return np.array([list(row) for row in m], dtype=np.float64)


def _normal_matrix(matrix):
    linear = matrix[:3, :3]
    try:
        return np.linalg.inv(linear).T
    except np.linalg.LinAlgError:
        return linear  # a flattened object: its normals are meaningless anyway


def _material_key(material):
    return None if material is None else material.original.name_full


def _mesh_key(obj):
    data = obj.data
    return data.as_pointer() if obj.type == "MESH" and data is not None else ("object", obj.as_pointer())


class MeshArrays(NamedTuple):
    """One evaluated mesh in object space."""

    positions: np.ndarray       # (nv, 3) float64
    triangles: np.ndarray       # (nt, 3) int32
    normals: np.ndarray         # (nt, 3, 3) float32 corner normals (smooth, flat and custom alike)
    materials: list             # the mesh's own materials (used when the object has no slots)
    material_index: np.ndarray  # (nt,) int32 slot of each triangle
    uv_layers: dict             # UV map name -> (nt, 3, 2) float32 texture coordinates at the corners
    uv_active_render: str       # the UV map a texture reads by default ("" when the mesh has none)
    texspace_location: np.ndarray  # (3,) the centre of the mesh's texture space (Generated coordinates)
    texspace_size: np.ndarray      # (3,) its half size along each axis


def _mesh_arrays(obj, cache, warnings):
    """MeshArrays of an evaluated object, read once per mesh datablock; None when it has no triangles."""
    key = _mesh_key(obj)
    if key in cache:
        return cache[key]
    try:
        mesh = obj.to_mesh()
    except RuntimeError as error:
        warnings.append(f"Object '{obj.name}': could not be converted to a mesh ({error}); skipped")
        cache[key] = None
        return None
    if mesh is None:
        cache[key] = None
        return None
    try:
        mesh.calc_loop_triangles()
        nv, nt = len(mesh.vertices), len(mesh.loop_triangles)
        positions = np.empty(nv * 3, np.float32)
        mesh.vertices.foreach_get("co", positions)
        triangles = np.empty(nt * 3, np.int32)
        mesh.loop_triangles.foreach_get("vertices", triangles)
        loops = np.empty(nt * 3, np.int32)
        mesh.loop_triangles.foreach_get("loops", loops)
        material_index = np.empty(nt, np.int32)
        mesh.loop_triangles.foreach_get("material_index", material_index)
        corner = compat.corner_normals(mesh, np.empty(len(mesh.loops) * 3, np.float32))
        normals = corner.reshape(-1, 3)[loops].reshape(nt, 3, 3)
        own_materials = list(mesh.materials)
        uv_layers, active = {}, ""
        for layer in mesh.uv_layers:
            flat = np.empty(len(mesh.loops) * 2, np.float32)
            layer.data.foreach_get("uv", flat)
            uv_layers[layer.name] = flat.reshape(-1, 2)[loops].reshape(nt, 3, 2)
            if layer.active_render:
                active = layer.name
        if uv_layers and not active:
            active = next(iter(uv_layers))
        space = _texture_space(obj, mesh)
    finally:
        obj.to_mesh_clear()
    entry = MeshArrays(positions.reshape(nv, 3).astype(np.float64), triangles.reshape(nt, 3), normals,
                       own_materials, material_index, uv_layers, active, *space) if nt else None
    cache[key] = entry
    return entry


def _texture_space(obj, mesh):
    """(centre, half size) (3,) of the texture space that Generated coordinates span: the original mesh's
    (its automatic one is its bounding box before modifiers), else the evaluated mesh's."""
    for data in (getattr(obj.original, "data", None), mesh):
        if data is not None and hasattr(data, "texspace_location"):
            return (np.array(data.texspace_location, dtype=np.float64),
                    np.array(data.texspace_size, dtype=np.float64))
    return np.zeros(3), np.ones(3)


# --- lights ------------------------------------------------------------------------

def light_record(obj, matrix, warnings):
    """The core record of a Blender light, in Blender's units (see core/lights.py for what they mean)."""
    light = obj.data
    color = np.array(light.color[:3], dtype=np.float64)
    if getattr(light, "use_temperature", False):
        color = color * np.array(light.temperature_color[:3], dtype=np.float64)
    power = color * float(light.energy) * 2.0 ** float(getattr(light, "exposure", 0.0))
    normalize = bool(getattr(light, "normalize", True))
    visible = bool(getattr(obj, "visible_camera", False))
    position = matrix[:3, 3].copy()
    axis_z = matrix[:3, 2]
    down = -axis_z / max(np.linalg.norm(axis_z), 1e-300)
    if light.type in ("POINT", "SPOT"):
        radius = float(light.shadow_soft_size)
        soft = bool(getattr(light, "use_soft_falloff", True))
        if not normalize:
            # Unnormalised, Blender's power is the radiance x pi of the light's
            # surface (of a point: intensity x pi); express it as a power.
            power = power * (4.0 * np.pi * radius * radius if radius > 0.0 else 4.0)
        if light.type == "POINT":
            return PointLight(obj.name, position, power, radius, soft, visible)
        try:
            local_from_world = np.linalg.inv(matrix[:3, :3])
        except np.linalg.LinAlgError:
            warnings.append(f"Light '{obj.name}': the spot's object is scaled to zero; skipped")
            return None
        return SpotLight(obj.name, position, power, down, float(light.spot_size), float(light.spot_blend),
                         radius, soft, visible, local_from_world)
    if light.type == "SUN":
        angle = float(light.angle)
        if not normalize and angle > 0.0:
            # Unnormalised, the strength is the sun's radiance.
            power = power * np.pi * np.sin(0.5 * angle) ** 2
        return SunLight(obj.name, down, power, angle)
    if light.type == "AREA":
        shape = light.shape
        size_x = float(light.size)
        size_y = float(light.size_y) if shape in ("RECTANGLE", "ELLIPSE") else size_x
        record = AreaLight(obj.name, position, 0.5 * size_x * matrix[:3, 0], 0.5 * size_y * matrix[:3, 1], down,
                           power, "ELLIPSE" if shape in ("DISK", "ELLIPSE") else "RECTANGLE",
                           float(getattr(light, "spread", math.pi)), visible)
        if not normalize:
            # Unnormalised, the power is per square metre of light.
            record = replace(record, power=power * record.area)
        return record
    warnings.append(f"Light '{obj.name}': light type {light.type} is not supported; skipped")
    return None


# --- camera ------------------------------------------------------------------------

def animation_views(scene, frames):
    """{frame: core Camera} of the scene's camera at each of `frames`, each frame evaluated in turn
    (scene.frame_set, so on Blender's main thread only); the scene is left at the frame it was at. A frame
    without a camera is left out."""
    current, subframe = scene.frame_current, scene.frame_subframe
    # the scene's own view layer's depsgraph (the context's may be another scene's)
    depsgraph = scene.view_layers[0].depsgraph
    views = {}
    try:
        for frame in frames:
            scene.frame_set(int(frame))
            depsgraph.update()
            record = camera_record(scene, depsgraph, [])
            if record is not None:
                views[int(frame)] = record
    finally:
        scene.frame_set(current, subframe=subframe)
    return views


def camera_record(scene, depsgraph, warnings):
    if scene.camera is None:
        return None
    cam = scene.camera.evaluated_get(depsgraph)
    width, height = render_size(scene)
    r = scene.render
    if cam.type != "CAMERA":
        warnings.append(f"Object '{cam.name}' is the scene camera but not a camera; using its view as a camera")
    elif cam.data.type == "PANO":
        warnings.append(f"Camera '{cam.name}': panoramic cameras are not supported; rendering as perspective")
    projection = cam.calc_matrix_camera(depsgraph, x=width, y=height, scale_x=r.pixel_aspect_x,
                                        scale_y=r.pixel_aspect_y)
    to_world = _matrix(cam.matrix_world.normalized())
    ortho = cam.type == "CAMERA" and cam.data.type == "ORTHO"
    record = Camera(to_world=to_world, projection=_matrix(projection), width=width, height=height,
                    orthographic=ortho)
    if cam.type == "CAMERA" and cam.data.dof.use_dof:
        record = replace(record, **lens_record(cam, to_world, ortho, warnings))
    return record


def lens_record(cam, to_world, ortho, warnings):
    """The depth of field fields of the core Camera for a Blender camera object whose DOF is on: the
    aperture's radius as Cycles takes it from the f-stop (the focal length in millimetres as metres over
    2 f-stop; an orthographic camera's 1 / (2 f-stop)), and the focus distance, or the focus object's (or
    its bone's) distance along the view axis."""
    dof = cam.data.dof
    fstop = max(float(dof.aperture_fstop), 1e-5)
    aperture = 1.0 / (2.0 * fstop) if ortho else float(cam.data.lens) * 1e-3 / (2.0 * fstop)
    distance = float(dof.focus_distance)
    target = dof.focus_object
    if target is not None:
        point = np.array(target.matrix_world.translation, dtype=np.float64)
        bone_name = getattr(dof, "focus_subtarget", "")
        if bone_name and target.pose is not None:
            bone = target.pose.bones.get(bone_name)
            if bone is None:
                warnings.append(f"Camera '{cam.name}': the focus bone '{bone_name}' is not in '{target.name}'; "
                                "focusing on the object")
            else:
                point = _matrix(target.matrix_world) @ np.append(np.array(bone.head, dtype=np.float64), 1.0)
                point = point[:3]
        view = to_world[:3, 2] / max(np.linalg.norm(to_world[:3, 2]), 1e-300)
        distance = abs(float(np.dot(view, to_world[:3, 3] - point)))
    return dict(aperture=aperture, focus_distance=distance, blades=int(dof.aperture_blades),
                blade_rotation=float(dof.aperture_rotation), aperture_ratio=float(dof.aperture_ratio))
