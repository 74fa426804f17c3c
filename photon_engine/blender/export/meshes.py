"""Surface objects -> the builder's triangles: meshes, and curves, surfaces, metaballs and text as Blender
evaluates them into meshes, each mesh read once; their texture coordinates as their materials read them."""

from typing import NamedTuple

import numpy as np

from .. import compat
from .material_table import material_entry
from .matrices import normal_matrix

# Object types that have a surface (Blender converts them to meshes for rendering).
SURFACE_TYPES = {"MESH", "CURVE", "SURFACE", "META", "FONT"}


class Surfaces:
    """Adds surface objects to the builder, reading each mesh and material once."""

    def __init__(self, builder, images, warnings, unsupported):
        self.builder, self.images, self.warnings, self.unsupported = builder, images, warnings, unsupported
        self.meshes = {}
        self.materials = {}     # material key -> (index in the builder, the UV map its texture reads or None)

    def add(self, obj, matrix, name):
        """Add an evaluated surface object at `matrix` (4, 4) under `name`, without the faces of its
        volume-only materials (unsupported.left_out)."""
        mesh = mesh_arrays(obj, self.meshes, self.warnings)
        if mesh is None:
            return
        # slots are the object's (a slot may link its material to the object, not the mesh)
        slots = [s.material for s in obj.material_slots] or list(mesh.materials) or [None]
        drawn = [not self.unsupported.left_out(m, obj.name) for m in slots]
        entries = [material_entry(self.builder, m, self.materials, self.images, self.warnings, obj) if shown
                   else (-1, None) for m, shown in zip(slots, drawn)]
        material = np.array([index for index, _ in entries], dtype=np.int64)
        local_material = np.clip(mesh.material_index, 0, len(slots) - 1)
        uv = triangle_uvs(obj.name, mesh, [layer for _, layer in entries], local_material, self.warnings)
        # NaN and infinite vertices pass through (validate() drops their triangles, by name)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            world_pos = mesh.positions @ matrix[:3, :3].T + matrix[:3, 3]
            world_normals = mesh.normals.reshape(-1, 3) @ normal_matrix(matrix).T
            world_normals /= np.linalg.norm(world_normals, axis=1, keepdims=True)
        triangles, normals = mesh.triangles, world_normals.reshape(-1, 3, 3)
        if not all(drawn):
            keep = np.asarray(drawn)[local_material]
            if not keep.any():
                return
            triangles, normals, local_material = triangles[keep], normals[keep], local_material[keep]
            uv = uv[keep] if uv is not None else None
        self.builder.add_mesh(name, world_pos, triangles, normals, material[local_material], uv=uv)


def triangle_uvs(object_name, mesh, layers, local_material, warnings):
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


def mesh_arrays(obj, cache, warnings):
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
