"""The records the shading kernels read and write: the material table by field name, a hit's surface and
material, and the batches of photons, camera paths and gather rays that go through a bounce.

Records are namedtuples of arrays and numbers, which numba compiles as tuples whose fields it reads by
name (without its runtime: every array is the caller's). The material table holds one structured row per
material (MATERIAL), so a kernel reads `mt.material[m].roughness` rather than a row of a table through an
index constant; a row of one array, not an array per field, since every array a record holds costs the
batch kernels' loops time, textured or not (the Cornell box's shading took 0.80 s on one thread with 21
arrays, 0.89 s with 28, 0.50 s with 9).
"""

import functools
from collections import namedtuple

import numpy as np

from ..scene.records import MaterialRow, Materials
from ..scene.objects import ATTRIBUTE_CORNERS, OBJECT_WIDTH
from ..scene.textures import Textures
from . import materials as materials_module

# A texture coordinate map (u, v -> s = a u + b v + c, t = d u + e v + f: six numbers) per use of a texture:
# MATERIAL's uv_maps[UV_*].
UV_COLOUR, UV_NORMAL, UV_ROUGHNESS, UV_MIX, UV_ALPHA, UV_EMISSION = range(6)

# One material as the kernels read it: its d / s / t colours, numbers, the textures it reads (an image
# index, -1 for none; texture_use the TEXTURE_* bits of what the colour texture colours, mix_with the row a
# blend picks with probability its mix texture's luminance) and their coordinate maps.
MATERIAL = np.dtype([
    ("diffuse", np.float32, (3,)), ("specular", np.float32, (3,)), ("transmission", np.float32, (3,)),
    ("roughness", np.float32), ("ior", np.float32), ("coat", np.float32), ("coat_ior", np.float32),
    ("normal_strength", np.float32), ("bump_distance", np.float32), ("alpha", np.float32),
    ("multiscatter", np.float32),
    ("texture", np.int32), ("texture_use", np.int32), ("normal_texture", np.int32),
    ("roughness_texture", np.int32), ("mix_with", np.int32), ("mix_texture", np.int32),
    ("alpha_texture", np.int32), ("emission_texture", np.int32),
    ("program", np.int32),              # the colour, roughness and height programs at once (-1 none)
    ("reads_textures", np.bool_),       # any texture read at a hit (the colour, normal, roughness or mix one)
    ("uv_maps", np.float32, (6, 6)),    # [UV_*, the map's six numbers]
], align=True)

# The material table (material_table): material (m,) MATERIAL rows; the textures' info, float and byte
# texels (textures.Textures); the triangles' texture coordinates uv (nt, 3, 2) float32; the coats' tables
# coats (m, 3, cosines, alphas) float32 (materials.coat_tables); and what shader programs read
# (programs.py): their words code (int32) and constants data (float32), the object rows objects
# (1 + objects, OBJECT_WIDTH) float32 (scene.objects), each triangle's row prim_object (nt,) int32, and the
# corner attributes (attributes, nt, 3, 4) float32. With instances (rays/instances.py), prim_object holds each
# instance's row after the triangles' (nt + instances,), and the triangle count nt that a hit's triangle
# number is read with is the info table's last row's second number (0: no instances).
# The info table has one row more than the textures: its last row's first number is the shader machine's
# address where the textures hold programs (programs.machine), else 0 (a field of its own would have cost
# the batch kernels' loops time, as every array a record holds does: an image's shading took 4x as long;
# the instances' table as a field cost it 13%).
MaterialTable = namedtuple("MaterialTable", "material info texels bytes uv coats code data objects prim_object "
                                            "attributes")

# A ray's hit as material_hit sees it: the point p, geometric and shading normals ng, ns on the side the
# ray came from (3-tuples), whether it met the triangle's front, the material that shades it (the
# triangle's, or its blend's other row), its d, s, t (3-tuples) seen from the ray, and its specular
# roughness there.
SurfaceHit = namedtuple("SurfaceHit", "p ng ns front material d s t roughness")

# What `surfaces` writes at a batch's hits: points, ng, ns (3, k) float32, front (k,) bool, material (k,)
# int32, diffuse, specular, transmission (3, k) float32 and roughness (k,) float32.
Surfaces = namedtuple("Surfaces", "points ng ns front material diffuse specular transmission roughness")

# Photons in flight, as rows (n, 3) float32: origins o, directions d, power; bounced (n,) bool (some bounce
# was diffuse) and ids (n,) int32 (what each came from, such as its cell of the emission guide).
PhotonRays = namedtuple("PhotonRays", "o d power bounced ids")
# Photons stored, as columns (3, k) float32: position, power, direction of travel, shading normal; bounced
# (k,) bool and ids (k,) int32.
StoredPhotons = namedtuple("StoredPhotons", "position power direction normal bounced ids")

# Final-gather rays in flight, as rows (n, 3) float32: origins o, directions d, throughput beta; path (n,)
# int64 (the gather ray each belongs to).
GatherRays = namedtuple("GatherRays", "o d beta path")
# Queries for the precomputed irradiance where gather rays meet a diffuse part: points, ng, ns (3, q)
# float32, prim (q,) int64, weight (3, q) float32 (beta x albedo / pi), path (q,) int64, t (q,) float32
# (the hit's distance).
IrradianceQueries = namedtuple("IrradianceQueries", "points ng ns prim weight path t")

# Camera paths that go on through a specular lobe (specular_scatter): hit (j,) int64 (which of the hits),
# lobe (j,) int8, origins and directions (3, j) float32, weights (3, j) float32 (the new throughput).
SpecularRays = namedtuple("SpecularRays", "hit lobe origins directions weights")


def material_table(materials, textures=None, uv=None, objects=None, prim_object=None, attributes=None,
                   instance_rows=None):
    """The MaterialTable of materials (scene.records.Materials), with the textures (textures.Textures), the
    triangles' texture coordinates uv (nt, 3, 2) that textured materials read, what shader programs
    read of the objects (scene.objects: the object rows, each triangle's row, the corner attributes), and
    the instances' rows (scene.instance_rows: the triangle count, each instance's object row; None: none)."""
    if textures is None:
        textures = Textures()
    if uv is None or not materials.textured:
        uv = np.zeros((1, 3, 2), np.float32)
    count = 0
    if objects is None or not textures.programs():
        objects, prim_object = np.zeros((1, OBJECT_WIDTH), np.float32), np.zeros(1, np.int32)
    if instance_rows is not None and len(instance_rows) > 1:
        count = int(instance_rows[0])
        prim_object = np.concatenate([np.broadcast_to(np.asarray(prim_object, np.int32), (count,)),
                                      np.asarray(instance_rows[1:], np.int32)])
    if attributes is None or len(attributes) == 0 or not textures.programs():
        attributes = np.zeros((1, 1, 3, ATTRIBUTE_CORNERS), np.float32)
    m = len(materials.roughness)
    rows = np.zeros(m, MATERIAL)
    rows["diffuse"], rows["specular"], rows["transmission"] = (
        np.asarray(materials.diffuse_t, np.float32).T, np.asarray(materials.specular_t, np.float32).T,
        np.asarray(materials.transmission_t, np.float32).T)
    for name in ("roughness", "ior", "coat", "coat_ior", "normal_strength", "bump_distance", "alpha", "multiscatter",
                 "texture", "texture_use", "normal_texture", "roughness_texture", "mix_with", "mix_texture",
                 "alpha_texture", "emission_texture", "program"):
        rows[name] = getattr(materials, name)
    rows["reads_textures"] = ((materials.texture >= 0) | (materials.normal_texture >= 0)
                              | (materials.roughness_texture >= 0) | (materials.mix_texture >= 0))
    rows["uv_maps"] = np.stack([materials.uv_map, materials.normal_uv_map, materials.roughness_uv_map,
                                materials.mix_uv_map, materials.alpha_uv_map, materials.emission_uv_map], axis=1)
    machine = np.array([[_machine_address() if textures.programs() else 0, count, 0, 0, 0, -1]], np.int64)
    info = np.ascontiguousarray(np.concatenate([textures.info, machine]), np.int64)
    return MaterialTable(rows, info, textures.texels, textures.bytes, np.ascontiguousarray(uv, np.float32),
                         materials_module.coat_tables(materials), textures.code, textures.data,
                         np.ascontiguousarray(objects, np.float32), np.ascontiguousarray(prim_object, np.int32),
                         np.ascontiguousarray(attributes, np.float32))


def _machine_address():
    from . import programs       # the machine is compiled (or loaded) when a table first holds a program
    return programs.machine_address()


def scene_material_table(scene):
    """material_table of a scene's materials, textures, texture coordinates and what programs read."""
    return material_table(scene.materials, scene.textures, scene.uv, scene.objects, scene.prim_object,
                          scene.attributes, scene.instance_rows)


@functools.cache
def example_material_table():
    """The table of one default material, for kernels' examples."""
    return material_table(Materials.build([MaterialRow()]))
