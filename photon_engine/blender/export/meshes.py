"""Surface objects -> the builder's triangles: meshes, and curves, surfaces, metaballs and text as Blender
evaluates them into meshes, each mesh read once; their texture coordinates as their materials read them; and
the faces of materials with only a Volume output as the boundaries of their media (media.py)."""

from typing import NamedTuple

import numpy as np

from .. import compat
from .material_table import material_entry
from .media import BOUNDARY, FILLED, SURFACE
from .matrices import normal_matrix
from ...core.scene.objects import ObjectInfo

# Object types that have a surface (Blender converts them to meshes for rendering).
SURFACE_TYPES = {"MESH", "CURVE", "SURFACE", "META", "FONT"}


class Surfaces:
    """Adds surface objects to the builder, reading each mesh and material once."""

    def __init__(self, builder, images, warnings, media):
        self.builder, self.images, self.warnings, self.media = builder, images, warnings, media
        self.meshes = {}
        self.materials = {}     # material key -> (index in the builder, the UV map its texture reads or None)
        self.prototypes = {}    # (object, mesh[, instancer]) -> the builder's prototype, or None (draws nothing)
        self.instanced = set()  # (object, mesh) of the instances read so far
        self.texture_spaces = {}  # mesh key -> its texture space as ObjectInfo holds it
        self.boundaries = {}    # (object, mesh) -> its volume boundaries in its own space (_boundaries)

    def add(self, obj, matrix, name, random_id=0, instancer=None, is_instance=False):
        """Add an evaluated surface object at `matrix` (4, 4) under `name` (an instance's random_id gives
        its Object Info Random; instancer the object that instances it, whose properties Instancer
        attributes read); the faces of its volume-only materials bound their media instead, in world space
        for each instance. An instance of another object's (a particle, a collection or geometry nodes
        instance) draws its mesh, read once, where it is: 10,000 instances of one mesh hold it once (the
        builder draws a mesh drawn once as world triangles)."""
        mesh = mesh_arrays(obj, self.meshes, self.warnings)
        if mesh is None:
            return
        # slots are the object's (a slot may link its material to the object, not the mesh)
        slots = [s.material for s in obj.material_slots] or list(mesh.materials) or [None]
        boundaries = self.boundaries.get((obj.name, _mesh_key(obj)))
        if boundaries is None:
            boundaries = self.boundaries[(obj.name, _mesh_key(obj))] = self._boundaries(obj, mesh, slots)
        # (a mirroring matrix turns the faces' winding: reversed, their fronts still face out, as in Cycles)
        mirrored = bool(boundaries) and np.linalg.det(matrix[:3, :3]) < 0.0
        info = self._info(obj, mesh, slots, matrix, random_id, is_instance)
        for positions, triangles, medium in boundaries:
            with np.errstate(invalid="ignore", over="ignore"):
                world_pos = positions @ matrix[:3, :3].T + matrix[:3, 3]
            # (the object as its volume's density program sees it: its Object and Generated coordinates)
            self.builder.add_medium_boundary(name, world_pos, triangles[:, ::-1] if mirrored else triangles, medium,
                                             info=info)
        # (geometry nodes' instances of a geometry, not of an object, come as objects named as the instancer)
        if is_instance and instancer is not None:
            # one mesh for every instance of the object (and of its instancer, where a material reads the
            # instancer's properties: its materials are read, and what they read known, at the first)
            key = (obj.name, _mesh_key(obj))
            local = None
            if key not in self.instanced:
                local = self._local(obj, mesh, slots, instancer)
                self.instanced.add(key)
            if any(n.startswith("instancer:") for n in self.builder.attribute_names):
                key += (instancer.name,)
            if key not in self.prototypes:
                local = local or self._local(obj, mesh, slots, instancer)
                self.prototypes[key] = None if local is None else self.builder.add_prototype(*local)
            if self.prototypes[key] is not None:
                self.builder.add_instance(self.prototypes[key], matrix, name, info)
            return
        local = self._local(obj, mesh, slots, instancer)
        if local is None:
            return
        positions, triangles, normals, material, uv, corners = local
        if np.linalg.det(matrix[:3, :3]) < 0.0 and self.builder.fills(material):
            # a mirrored surface that holds a medium: its winding reversed, so that its fronts still face
            # out (where a ray enters the medium), its corners' data with it
            triangles, normals = triangles[:, ::-1], normals[:, ::-1]
            uv = uv[:, ::-1] if uv is not None else None
            corners = {k: v[:, ::-1] for k, v in corners.items()}
        # NaN and infinite vertices pass through (validate() drops their triangles, by name)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            world_pos = positions @ matrix[:3, :3].T + matrix[:3, 3]
            world_normals = normals.reshape(-1, 3) @ normal_matrix(matrix).T
            world_normals /= np.linalg.norm(world_normals, axis=1, keepdims=True)
        self.builder.add_mesh(name, world_pos, triangles, world_normals.reshape(-1, 3, 3), material, uv=uv,
                              info=info, attributes=corners)

    def _info(self, obj, mesh, slots, matrix, random_id, is_instance):
        """The object as programs see it (its matrix, texture space and Object Info)."""
        space = self.texture_spaces.get(_mesh_key(obj))
        if space is None:
            # (a mesh with infinite vertices has an infinite texture space: Generated coordinates mean nothing
            # there)
            centre, half = np.asarray(mesh.texspace_location, np.float64), np.asarray(mesh.texspace_size, np.float64)
            finite = (np.all(np.isfinite(centre)) and np.all(np.isfinite(half))
                      and np.abs(np.r_[centre, half]).max() < 1e30)
            space = self.texture_spaces[_mesh_key(obj)] = ((tuple(centre), tuple(half)) if finite
                                                     else ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)))
        return ObjectInfo(matrix=np.asarray(matrix, np.float64), texspace_location=space[0],
                          texspace_size=space[1], color=tuple(obj.color),
                          pass_index=int(getattr(obj, "pass_index", 0)),
                          material_index=int(getattr(slots[0], "pass_index", 0)) if slots[0] is not None else 0,
                          random=object_random(random_id, None if is_instance else obj.name))

    def _local(self, obj, mesh, slots, instancer):
        """(positions, triangles, corner normals, material (nt,), uv, corner attributes) of the faces an
        object draws, in its own space; None when it draws none."""
        roles = [self.media.of_material(m) for m in slots]
        drawn = [role != BOUNDARY for role, _ in roles]
        entries = [material_entry(self.builder, m, self.materials, self.images, self.warnings, obj) if shown
                   else (-1, None) for m, shown in zip(slots, drawn)]
        for (role, medium), (index, _) in zip(roles, entries):
            if role == FILLED:
                self.builder.fill(index, medium)
        material = np.array([index for index, _ in entries], dtype=np.int64)
        local_material = np.clip(mesh.material_index, 0, len(slots) - 1)
        uv = triangle_uvs(obj.name, mesh, [layer for _, layer in entries], local_material, self.warnings)
        triangles, normals = mesh.triangles, mesh.normals
        keep = None
        if not all(drawn):
            keep = np.asarray(drawn)[local_material]
            if not keep.any():
                return None
            triangles, normals, local_material = triangles[keep], normals[keep], local_material[keep]
            uv = uv[keep] if uv is not None else None
        wanted = self.builder.attribute_names
        corners = {}
        if wanted:
            mesh = mesh_arrays(obj, self.meshes, self.warnings,
                               [n for n in wanted
                                if n.partition(":")[0] in ("uv", "color", "attr", "geometry")])
            corners = {self.builder.attribute(n): mesh.attributes[n] for n in wanted
                       if mesh.attributes.get(n) is not None}
            for n in wanted:
                kind, _, own = n.partition(":")
                if kind in ("object", "instancer"):
                    holders = (instancer, obj) if kind == "instancer" else (obj,)
                    value = next((v for v in (object_attribute(h, own) for h in holders if h is not None)
                                  if v is not None), None)
                    if value is not None:
                        corners[self.builder.attribute(n)] = np.broadcast_to(value, (len(mesh.triangles), 3, 4))
                    elif kind == "instancer" and instancer is not None:
                        # (Blender gives add-ons no attribute that geometry nodes store on instances)
                        self.warnings.append(
                            f"Object '{obj.name}': its material reads the Instancer attribute '{own}', which "
                            f"neither its instancer '{instancer.name}' nor it holds as a property; it gives 0 "
                            "(an attribute geometry nodes store on instances cannot be read by an add-on)")
            if keep is not None:
                corners = {k: v[keep] for k, v in corners.items()}
        return mesh.positions, triangles, normals, material[local_material], uv, corners

    def _boundaries(self, obj, mesh, slots):
        """[(positions (nv, 3) float64, triangles (nt, 3), medium)] in the object's space: the faces of each
        of its volume-only materials, with the vertices they use. An object whose faces around a medium
        (of volume-only materials or of materials with a Surface too) do not close is named in a warning:
        it is rendered as Cycles renders it, each face entering the medium by its front and leaving by its
        back."""
        if _gas_domain(obj):
            if any(self.media.of_material(m)[0] != SURFACE for m in slots):
                self.warnings.append(f"Object '{obj.name}': a smoke simulation's domain; Photon Map does not read "
                                     "the grids Blender simulates into it, and leaves its volume out (a volume of "
                                     "uniform density would fill the whole domain). Its cache's OpenVDB files "
                                     "render as a Volume object (File > Import > OpenVDB)")
            return []
        local_material = np.clip(mesh.material_index, 0, len(slots) - 1)
        out, open_around = [], []
        for slot, material in enumerate(slots):
            role, medium = self.media.of_material(material)
            if role == SURFACE or material in slots[:slot]:      # (one material in two slots: once)
                continue
            same = [s for s, m in enumerate(slots) if m == material]
            triangles = mesh.triangles[np.isin(local_material, same)]
            if not len(triangles):
                continue
            if not closed(triangles):
                open_around.append(material.name)
            if role == BOUNDARY:
                used, inverse = np.unique(triangles, return_inverse=True)
                out.append((mesh.positions[used], inverse.reshape(-1, 3), medium))
        if open_around:
            names = ", ".join(f"'{n}'" for n in open_around)
            self.warnings.append(f"Object '{obj.name}': its faces with the volume of {names} do not close (some "
                                 "edges border one face only); rendered as Cycles renders them, each face "
                                 "entering the volume by its front and leaving it by its back")
        return out


def closed(triangles):
    """Whether a mesh of triangles (nt, 3) vertex indices is closed: every edge borders two faces or more."""
    edges = np.sort(triangles[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, count = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(count >= 2))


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
    attributes: dict = {}          # name (graph.inputs' naming) -> (nt, 3, 4) float32 corner values, or None


def _measured(mesh, what, triangles, loops):
    """(nt, 3, 4) float32 corner values of what Cycles computes from a mesh when it syncs it: "pointiness"
    (per vertex) or "island" (Random Per Island, per triangle); None for anything else."""
    nv, ne = len(mesh.vertices), len(mesh.edges)
    positions = np.empty(nv * 3, np.float32)
    mesh.vertices.foreach_get("co", positions)
    edges = np.empty(ne * 2, np.int32)
    mesh.edges.foreach_get("vertices", edges)
    edges = edges.reshape(ne, 2)
    if what == "pointiness":
        normals = np.empty(nv * 3, np.float32)
        mesh.vertices.foreach_get("normal", normals)
        with np.errstate(all="ignore"):      # (NaN vertices give NaN there, which validate() drops)
            values = pointiness(positions.reshape(nv, 3), normals.reshape(nv, 3), edges)[triangles]
    elif what == "island":
        corner_verts = np.empty(len(mesh.loops), np.int32)
        mesh.loops.foreach_get("vertex_index", corner_verts)
        first = corner_verts[loops.reshape(-1, 3)[:, 0]]
        values = np.repeat(island_random(nv, edges, first)[:, None], 3, axis=1)
    else:
        return None
    out = np.ones((len(triangles), 3, 4), np.float32)
    out[..., :3] = values[..., None]
    return out


def pointiness(positions, normals, edges):
    """(nv,) float32 Pointiness per vertex, as Cycles computes it: vertices at one place welded, and at each
    the angle between its (welded) normal and the mean direction of its edges, over pi, then averaged with
    its neighbours' across its edges. positions, normals (nv, 3) float32, edges (ne, 2) vertex indices."""
    nv = len(positions)
    if nv == 0:
        return np.zeros(0, np.float32)
    # welding: every vertex points to the first vertex at exactly its place (Cycles also welds two whose
    # coordinates' sums lie within 3 float32 epsilons and whose distance is under sqrt(epsilon))
    _, first, inverse = np.unique(positions, axis=0, return_index=True, return_inverse=True)
    welded = first[inverse.reshape(-1)]
    total = np.zeros((nv, 3), np.float32)
    np.add.at(total, welded, normals)
    normal = total[welded]
    with np.errstate(invalid="ignore", divide="ignore"):
        normal = np.nan_to_num(normal / np.linalg.norm(normal, axis=1, keepdims=True)).astype(np.float32)
    # each edge once between welded vertices (in either direction), in the mesh's order
    ends = welded[edges] if len(edges) else np.zeros((0, 2), np.int64)
    _, once = np.unique(np.sort(ends, axis=1), axis=0, return_index=True)
    ends = ends[np.sort(once)]
    a, b = ends[:, 0], ends[:, 1]
    step = positions[b] - positions[a]
    with np.errstate(invalid="ignore", divide="ignore"):
        length = np.linalg.norm(step, axis=1, keepdims=True)
        step = np.where(length > 0.0, step / length, 0.0).astype(np.float32)
    along = np.zeros((nv, 3), np.float32)
    np.add.at(along, a, step)
    np.add.at(along, b, -step)
    count = np.zeros(nv, np.int64)
    np.add.at(count, a, 1)
    np.add.at(count, b, 1)
    raw = np.zeros(nv, np.float32)
    own = (welded == np.arange(nv)) & (count > 0)
    mean = along[own] / count[own, None].astype(np.float32)
    cosine = np.clip(np.einsum("ij,ij->i", normal[own], mean), -1.0, 1.0)
    raw[own] = (np.arccos(cosine) * np.float32(1.0 / np.pi)).astype(np.float32)
    # one blur across the edges (a two-ring neighbourhood, roughly)
    value = raw.copy()
    np.add.at(value, a, raw[b])
    np.add.at(value, b, raw[a])
    value /= (count + 1).astype(np.float32)
    return value[welded]


def island_random(nv, edges, first_vertex):
    """(nt,) float32 Random Per Island of triangles whose first corners are vertices first_vertex (nt,), as
    Cycles computes it: vertices joined across the edges (union by rank, in the edges' order), and each
    triangle's island root hashed (lookup3) into [0, 1]."""
    parent, rank = list(range(nv)), [0] * nv

    def find(x):
        root = x
        while parent[root] != root:
            root = parent[root]
        while parent[x] != root:
            parent[x], x = root, parent[x]
        return root
    for x, y in edges.tolist():
        x, y = find(x), find(y)
        if x == y:
            continue
        if rank[x] < rank[y]:
            x, y = y, x
        parent[y] = x
        if rank[x] == rank[y]:
            rank[x] += 1
    roots = np.array([find(int(v)) for v in first_vertex], np.int64)
    unique, index = np.unique(roots, return_inverse=True)
    hashed = np.array([hash_to_float(lookup3(r & 0xFFFFFFFF)) for r in unique.tolist()], np.float32)
    return hashed[index.reshape(-1)]


def object_attribute(obj, name):
    """(4,) float32 of an Object attribute of `obj` as Cycles looks one up: a property by its path (such as
    "color" or "location"), else a custom property of the object, else of its data; None when none is
    there or it is not a number or a short sequence of them (alpha 1 unless given)."""
    found = None
    for holder in (obj, getattr(obj, "original", None), getattr(obj, "data", None)):
        if holder is None:
            continue
        try:
            found = holder.path_resolve(name)
        except (ValueError, TypeError, AttributeError):
            try:
                found = holder.get(name)
            except (TypeError, AttributeError):
                found = None
        if found is not None:
            break
    try:
        values = [float(v) for v in found] if hasattr(found, "__len__") else [float(found)]
    except (TypeError, ValueError):
        return None
    if not 1 <= len(values) <= 4:
        return None
    if len(values) == 1:
        values = values * 3
    values = (values + [0.0] * (3 - len(values)))[:4]
    return np.array(values + [1.0] * (4 - len(values)), np.float32)


def object_random(random_id, name=None):
    """Object Info's Random, as Cycles makes it: an instance's random_id (Blender's, for what a particle
    system or a collection instances), or for an object of its own (name given) the lookup3 hash of the
    hash of its name, scaled into [0, 1]."""
    if name is not None:
        text = 0
        for byte in name.encode():
            text = (text * 37 + byte) & 0xFFFFFFFF
        random_id = lookup3(text, 0)
    return hash_to_float(random_id)


def lookup3(*words):
    """Bob Jenkins' lookup3 of one to three 32-bit words, in Python integers, as Cycles' hash_uint,
    hash_uint2, hash_uint3 (core.surfaces.hashes compiles them)."""
    mask = 0xFFFFFFFF

    def rot(x, k):
        return ((x << k) | (x >> (32 - k))) & mask
    state = [(0xDEADBEEF + (len(words) << 2) + 13) & mask] * 3
    for i, word in enumerate(words):
        state[i] = (state[i] + word) & mask
    a, b, c = state
    for x, y, k in (("c", "b", 14), ("a", "c", 11), ("b", "a", 25), ("c", "b", 16), ("a", "c", 4), ("b", "a", 14),
                    ("c", "b", 24)):
        named = {"a": a, "b": b, "c": c}
        named[x] = ((named[x] ^ named[y]) - rot(named[y], k)) & mask
        a, b, c = named["a"], named["b"], named["c"]
    return c


def hash_to_float(h):
    """A 32-bit hash in [0, 1], as Cycles turns one into a number (float32 h / (2^32 - 1))."""
    return float(np.float32(np.float32(int(h) & 0xFFFFFFFF) * np.float32(1.0 / 4294967295.0)))


def mesh_arrays(obj, cache, warnings, attributes=()):
    """MeshArrays of an evaluated object, read once per mesh datablock (again when it is asked for corner
    attributes it was not read with); None when it has no triangles."""
    key = _mesh_key(obj)
    if key in cache and (cache[key] is None or set(attributes) <= set(cache[key].attributes)):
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
        if getattr(mesh, "normals_domain", "CORNER") == "FACE":
            normals = _triangle_normals(positions.reshape(nv, 3), triangles.reshape(nt, 3), normals)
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
        corners = {name: corner_attribute(mesh, name, loops, triangles, uv_layers, active) for name in attributes}
    finally:
        obj.to_mesh_clear()
    entry = MeshArrays(positions.reshape(nv, 3).astype(np.float64), triangles.reshape(nt, 3), normals,
                       own_materials, material_index, uv_layers, active, *space,
                       corners) if nt else None     # (a name the mesh lacks kept as None: not read again)
    cache[key] = entry
    return entry


def _triangle_normals(positions, triangles, fallback):
    """(nt, 3, 3) float32 each triangle's own normal at its three corners: how Cycles shades a mesh whose
    faces are all flat (a quad that is not planar shows two facets, not its face's one normal); `fallback`
    (nt, 3, 3) where a triangle has no area."""
    corners = positions[triangles].astype(np.float64)
    with np.errstate(all="ignore"):          # (a broken mesh's NaN or infinite vertices pass through)
        normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        length = np.linalg.norm(normal, axis=1, keepdims=True)
        normal = normal / length
    flat = np.repeat(normal[:, None, :], 3, axis=1).astype(np.float32)
    good = (length[:, 0] > 0.0) & np.all(np.isfinite(normal), axis=1)
    return np.where(good[:, None, None], flat, fallback)


def _texture_space(obj, mesh):
    """(centre, half size) (3,) of the texture space that Generated coordinates span: the original mesh's
    (its automatic one is its bounding box before modifiers), else the evaluated mesh's."""
    for data in (getattr(obj.original, "data", None), mesh):
        if data is not None and hasattr(data, "texspace_location"):
            return (np.array(data.texspace_location, dtype=np.float64),
                    np.array(data.texspace_size, dtype=np.float64))
    return np.zeros(3), np.ones(3)


# Attribute value fields by data type, and how many numbers each has.
_ATTRIBUTE_FIELDS = {"FLOAT": ("value", 1), "INT": ("value", 1), "BOOLEAN": ("value", 1), "INT8": ("value", 1),
                     "FLOAT_VECTOR": ("vector", 3), "FLOAT2": ("vector", 2), "FLOAT_COLOR": ("color", 4),
                     "BYTE_COLOR": ("color", 4), "INT32_2D": ("value", 2)}


def corner_attribute(mesh, name, loops, triangles, uv_layers, active_uv):
    """(nt, 3, 4) float32 of a mesh's attribute at its triangles' corners, named as graph.inputs names it
    ("uv:" a UV map, "color:" a colour attribute, "attr:" any attribute; "" the render default): colour or
    vector, and alpha (1 for what has none, as Cycles reads it); None when the mesh has none."""
    kind, _, own = name.partition(":")
    nt = len(loops) // 3
    if kind == "geometry":
        return _measured(mesh, own, triangles.reshape(-1, 3), loops)
    if kind == "uv":
        corners = uv_layers.get(own or active_uv)
        if corners is None:
            return None
        out = np.zeros((nt, 3, 4), np.float32)
        out[..., :2] = corners
        out[..., 3] = 1.0
        return out
    attributes = getattr(mesh, "color_attributes", None) if kind == "color" else mesh.attributes
    if attributes is None:
        return None
    if kind == "color" and not own:
        index = getattr(attributes, "render_color_index", -1)
        layer = attributes[index] if 0 <= index < len(attributes) else None
    else:
        layer = attributes.get(own)
    if layer is None or layer.data_type not in _ATTRIBUTE_FIELDS:
        return None
    field, width = _ATTRIBUTE_FIELDS[layer.data_type]
    values = np.empty(len(layer.data) * width, np.float32)
    layer.data.foreach_get(field, values)
    values = values.reshape(-1, width)
    if layer.domain == "POINT":
        values = values[triangles].reshape(nt, 3, width)
    elif layer.domain == "CORNER":
        values = values[loops].reshape(nt, 3, width)
    elif layer.domain == "FACE":
        polygon = np.empty(nt, np.int32)
        mesh.loop_triangles.foreach_get("polygon_index", polygon)
        values = np.repeat(values[polygon][:, None, :], 3, axis=1)
    else:
        return None
    out = np.zeros((nt, 3, 4), np.float32)
    if width == 1:
        out[..., :3] = values[..., :1]
    else:
        out[..., :min(width, 4)] = values[..., :4]
    if width < 4:
        out[..., 3] = 1.0
    return out


def _gas_domain(obj):
    """Whether the object is the domain of a smoke or fire simulation (a Fluid modifier's gas domain)."""
    return any(m.type == "FLUID" and m.fluid_type == "DOMAIN" and getattr(m.domain_settings, "domain_type", "") == "GAS"
               for m in obj.modifiers)
