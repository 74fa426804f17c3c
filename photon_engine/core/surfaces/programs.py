"""Shader programs: a material's node graph, compiled at export into a small register machine, run at a hit.

A program is a texture of its own kind (scene.textures: encoding PROGRAM): where a material's slot names
it (its colour, roughness, blend weight, alpha, emission or bump height), the hit runs it in place of an
image lookup, by camera rays, shadow rays, gather rays and photons alike. Programs are data, so a new
material never compiles anything; the machine below is compiled once.

The program's words (Textures.code, int32) are a header, then instructions:
    header:      total words, constants, the constants' offset into Textures.data, the output registers
                 (three: a program of one output names it three times; a material's program computes the
                 colour, roughness and bump height its slots would each compute, sharing what they share)
    instruction: opcode, n, then n operands (register indices or integer parameters, as the op reads them)
Registers are float64; a vector or a colour takes three in a row. The constants are the first registers'
starting values (the compiler puts every unlinked socket's value there), so an instruction's operands are
registers only. Opcodes are split by family: the hit's inputs and image lookups here (1-99), then
nodes_math (100-149: Math, Vector Math and the vector converters), nodes_color (150-199: Mix and the
colour converters), nodes_noise (200-239: Noise, White Noise), nodes_voronoi (240-269) and nodes_patterns
(270-299: Checker, Gradient, Wave, Magic, Brick, Gabor).

What a hit gives a program (its HitContext): the point (rebased world), the geometric and shading normals on
the side the ray came from, the direction towards where the ray came from (Blender's Incoming), the
triangle and its barycentrics, whether the ray met the front, and the kind of ray (RAY_*). The object's
own data (its matrices, texture space, Object Info) come from the material table's object rows, by the
triangle's object (scene.objects).
"""

import math
import threading
from collections import namedtuple

import numpy as np

from ..kernels import jit, native
from ..kernels.jit import compiled
from ..kernels.stack import stack_array
from ..kernels.vectors import unit as _unit3
from ..scene.objects import (ATTRIBUTE_CORNERS, OBJECT_ALPHA, OBJECT_COLOR, OBJECT_INDEX, OBJECT_LOCATION,
                             OBJECT_MATERIAL_INDEX, OBJECT_NORMAL, OBJECT_RANDOM, OBJECT_TEXSPACE, OBJECT_TO_LOCAL,
                             SCENE_CAMERA, SCENE_ORIGIN, SCENE_ROW)
from . import nodes_color, nodes_math, nodes_noise, nodes_patterns, nodes_voronoi
from .texels import sample

HEADER = 6
OUTPUTS = 3
REGISTERS = 512

# What kind of ray met the surface (Light Path): a camera ray, a shadow ray, a ray after a diffuse, glossy
# or transmission bounce; photons are followed as the light's own rays after a bounce of that kind.
RAY_CAMERA, RAY_SHADOW, RAY_DIFFUSE, RAY_GLOSSY, RAY_TRANSMISSION = range(5)

# --- the hit's inputs (opcodes 1-99) ----------------------------------------------------------------------
# operands: [kind, out] (three registers from out); kinds as below
OP_COORDINATES = 1      # Texture Coordinate: GENERATED, NORMAL, UV, OBJECT, CAMERA, WINDOW, REFLECTION
COORD_GENERATED, COORD_NORMAL, COORD_UV, COORD_OBJECT, COORD_CAMERA, COORD_WINDOW, COORD_REFLECTION = range(7)
OP_GEOMETRY = 2         # Geometry: POSITION, NORMAL, TRUE_NORMAL, INCOMING, PARAMETRIC (vectors), BACKFACING
GEOMETRY_POSITION, GEOMETRY_NORMAL, GEOMETRY_TRUE_NORMAL, GEOMETRY_INCOMING, GEOMETRY_PARAMETRIC, \
    GEOMETRY_BACKFACING = range(6)     # (its Tangent: OP_TANGENT)
OP_OBJECT_INFO = 3      # Object Info: [kind, out]: LOCATION, COLOR (3), ALPHA, OBJECT_INDEX, MATERIAL_INDEX, RANDOM
INFO_LOCATION, INFO_COLOR, INFO_ALPHA, INFO_OBJECT_INDEX, INFO_MATERIAL_INDEX, INFO_RANDOM = range(6)
OP_ATTRIBUTE = 4        # [attribute index (-1: none), out]: colour (3) at out, alpha at out + 3
OP_IMAGE = 5            # [image, vector, out]: colour (3) at out, alpha at out + 3 (1: no alpha channel)
OP_FRESNEL = 6          # [ior, normal, out]
OP_LAYER_WEIGHT = 7     # [blend, normal, out]: Fresnel at out, Facing at out + 1
OP_LIGHT_PATH = 8       # [kind, out]: the output LIGHT_* below
LIGHT_CAMERA, LIGHT_SHADOW, LIGHT_DIFFUSE, LIGHT_GLOSSY, LIGHT_SINGULAR, LIGHT_REFLECTION, LIGHT_TRANSMISSION, \
    LIGHT_RAY_LENGTH, LIGHT_RAY_DEPTH, LIGHT_DIFFUSE_DEPTH, LIGHT_GLOSSY_DEPTH, LIGHT_TRANSPARENT_DEPTH, \
    LIGHT_TRANSMISSION_DEPTH = range(13)
OP_CAMERA_DATA = 9      # [out]: View Vector (3) at out, View Z Depth at out + 3, View Distance at out + 4
OP_COPY = 10            # [count, from, to]
OP_NORMAL_FROM_HEIGHT = 11  # reserved for Bump's own evaluation
OP_MATRIX = 12          # [kind, out]: a 3 x 4 matrix (rows, 12 registers) between Blender's world space and
                        # the hit's object's or the camera's (Cycles': x right, y up, z ahead), kinds below
MATRIX_WORLD_TO_OBJECT, MATRIX_OBJECT_TO_WORLD, MATRIX_WORLD_TO_CAMERA, MATRIX_CAMERA_TO_WORLD = range(4)
OP_TANGENT = 13         # [kind, out]: a tangent as Cycles makes one around the object's X, Y or Z axis
                        # (kinds below) through its texture space's centre (Generated coordinates), turned
                        # into the world as a normal is and made perpendicular to the shading normal
TANGENT_RADIAL_X, TANGENT_RADIAL_Y, TANGENT_RADIAL_Z = range(3)


# the machine's registers
_registers = stack_array(REGISTERS)


@compiled(inline="always")
def _put3(regs, at, x, y, z):
    regs[at] = x
    regs[at + 1] = y
    regs[at + 2] = z


@compiled(inline="always")
def _local_point(objects, row, px, py, pz):
    """The rebased world point in the object's own space."""
    m = objects[row]
    k = OBJECT_TO_LOCAL
    return (m[k] * px + m[k + 1] * py + m[k + 2] * pz + m[k + 3],
            m[k + 4] * px + m[k + 5] * py + m[k + 6] * pz + m[k + 7],
            m[k + 8] * px + m[k + 9] * py + m[k + 10] * pz + m[k + 11])


@compiled(inline="always")
def _local_normal(objects, row, nx, ny, nz):
    m = objects[row]
    k = OBJECT_NORMAL
    return _unit3(m[k] * nx + m[k + 1] * ny + m[k + 2] * nz, m[k + 3] * nx + m[k + 4] * ny + m[k + 5] * nz,
                  m[k + 6] * nx + m[k + 7] * ny + m[k + 8] * nz)


@compiled(inline="always")
def triangle(mt, prim):
    """The table's row of a hit's triangle number (an instance's triangle: its mesh's row; instances.py), for
    a material table or the machine's tables (their info's last row holds the triangle count, 0 for none)."""
    count = mt.info[mt.info.shape[0] - 1, 1]
    if count == 0 or prim < count:
        return prim
    return prim % count


@compiled(inline="always")
def _row(mt, prim):
    """The object row of a hit's triangle number: its triangle's, or its instance's (after the triangles'
    in prim_object)."""
    count = mt.info[mt.info.shape[0] - 1, 1]
    if count != 0 and prim >= count:
        return mt.prim_object[count + prim // count - 1]
    return mt.prim_object[prim] if 0 <= prim < mt.prim_object.shape[0] else SCENE_ROW


@compiled(inline="always")
def _uv(mt, prim, u, v):
    prim = triangle(mt, prim)
    if prim < 0 or prim >= mt.uv.shape[0]:
        return 0.0, 0.0
    w = 1.0 - u - v
    uv = mt.uv
    return (w * uv[prim, 0, 0] + u * uv[prim, 1, 0] + v * uv[prim, 2, 0],
            w * uv[prim, 0, 1] + u * uv[prim, 1, 1] + v * uv[prim, 2, 1])


@compiled(inline="always")
def _coordinates(mt, kind, regs, out, hit):
    prim, u, v, p, ng, ns, wo, front, ray = hit
    objects = mt.objects
    row = _row(mt, prim)
    if kind == COORD_GENERATED or kind == COORD_OBJECT:
        x, y, z = p[0], p[1], p[2]              # no object (the machine alone): its space is the world's
        if row != SCENE_ROW:
            x, y, z = _local_point(objects, row, x, y, z)
        if kind == COORD_GENERATED and row != SCENE_ROW:
            t = OBJECT_TEXSPACE
            sx, sy, sz = objects[row, t + 3], objects[row, t + 4], objects[row, t + 5]
            x = (x - (objects[row, t] - sx)) / (2.0 * sx) if sx != 0.0 else 0.0
            y = (y - (objects[row, t + 1] - sy)) / (2.0 * sy) if sy != 0.0 else 0.0
            z = (z - (objects[row, t + 2] - sz)) / (2.0 * sz) if sz != 0.0 else 0.0
        _put3(regs, out, x, y, z)
    elif kind == COORD_NORMAL:
        x, y, z = ns[0], ns[1], ns[2]
        if row != SCENE_ROW:
            x, y, z = _local_normal(objects, row, x, y, z)
        _put3(regs, out, x, y, z)
    elif kind == COORD_UV:
        a, b = _uv(mt, prim, u, v)
        _put3(regs, out, a, b, 0.0)
    elif kind == COORD_REFLECTION:
        c = 2.0 * (wo[0] * ns[0] + wo[1] * ns[1] + wo[2] * ns[2])
        _put3(regs, out, c * ns[0] - wo[0], c * ns[1] - wo[1], c * ns[2] - wo[2])
    else:                                   # camera space (and Window, read as it until the camera's film is here)
        m = objects[SCENE_ROW]
        k = SCENE_CAMERA
        px, py, pz = p[0], p[1], p[2]
        _put3(regs, out, m[k] * px + m[k + 1] * py + m[k + 2] * pz + m[k + 3],
              m[k + 4] * px + m[k + 5] * py + m[k + 6] * pz + m[k + 7],
              m[k + 8] * px + m[k + 9] * py + m[k + 10] * pz + m[k + 11])


@compiled(inline="always")
def _geometry(mt, kind, regs, out, hit):
    prim, u, v, p, ng, ns, wo, front, ray = hit
    if kind == GEOMETRY_POSITION:
        o = mt.objects[SCENE_ROW]
        _put3(regs, out, p[0] + o[SCENE_ORIGIN], p[1] + o[SCENE_ORIGIN + 1], p[2] + o[SCENE_ORIGIN + 2])
    elif kind == GEOMETRY_NORMAL:
        _put3(regs, out, ns[0], ns[1], ns[2])
    elif kind == GEOMETRY_TRUE_NORMAL:
        _put3(regs, out, ng[0], ng[1], ng[2])
    elif kind == GEOMETRY_INCOMING:
        _put3(regs, out, wo[0], wo[1], wo[2])
    elif kind == GEOMETRY_PARAMETRIC:
        _put3(regs, out, 1.0 - u - v, u, 0.0)
    elif kind == GEOMETRY_BACKFACING:
        regs[out] = 0.0 if front else 1.0
    else:
        regs[out] = 0.0


@compiled()
def _tangent(mt, code, a, regs, hit):
    """OP_TANGENT: Cycles' radial tangent (about an axis of the object through its texture space's centre),
    turned into the world as a normal is and made perpendicular to the shading normal."""
    kind, out = code[a], code[a + 1]
    prim, ns = hit[0], hit[5]
    objects = mt.objects
    row = _row(mt, prim)
    _coordinates(mt, COORD_GENERATED, regs, out, hit)
    gx, gy, gz = regs[out] - 0.5, regs[out + 1] - 0.5, regs[out + 2] - 0.5
    if kind == TANGENT_RADIAL_X:
        x, y, z = 0.0, -gz, gy
    elif kind == TANGENT_RADIAL_Y:
        x, y, z = -gz, 0.0, gx
    else:
        x, y, z = -gy, gx, 0.0
    if row != SCENE_ROW:         # as a normal is turned: by the transpose of world -> object
        m, k = objects[row], OBJECT_TO_LOCAL
        x, y, z = (m[k] * x + m[k + 4] * y + m[k + 8] * z, m[k + 1] * x + m[k + 5] * y + m[k + 9] * z,
                   m[k + 2] * x + m[k + 6] * y + m[k + 10] * z)
    x, y, z = _unit3(x, y, z)
    nx, ny, nz = ns[0], ns[1], ns[2]
    # cross(n, unit(cross(t, n))): the tangent's part across the normal, of unit length
    cx, cy, cz = _unit3(y * nz - z * ny, z * nx - x * nz, x * ny - y * nx)
    _put3(regs, out, ny * cz - nz * cy, nz * cx - nx * cz, nx * cy - ny * cx)


@compiled(inline="always")
def _object_info(mt, kind, regs, out, hit):
    prim = hit[0]
    objects = mt.objects
    row = _row(mt, prim)
    if kind == INFO_LOCATION:
        _put3(regs, out, objects[row, OBJECT_LOCATION], objects[row, OBJECT_LOCATION + 1],
              objects[row, OBJECT_LOCATION + 2])
    elif kind == INFO_COLOR:
        _put3(regs, out, objects[row, OBJECT_COLOR], objects[row, OBJECT_COLOR + 1], objects[row, OBJECT_COLOR + 2])
    elif kind == INFO_ALPHA:
        regs[out] = objects[row, OBJECT_ALPHA]
    elif kind == INFO_OBJECT_INDEX:
        regs[out] = objects[row, OBJECT_INDEX]
    elif kind == INFO_MATERIAL_INDEX:
        regs[out] = objects[row, OBJECT_MATERIAL_INDEX]
    else:
        regs[out] = objects[row, OBJECT_RANDOM]


@compiled(inline="always")
def _attribute(mt, index, regs, out, hit):
    """A corner attribute interpolated at the hit (0 where no mesh has it, as Cycles gives)."""
    prim, u, v = triangle(mt, hit[0]), hit[1], hit[2]
    table = mt.attributes
    if index < 0 or index >= table.shape[0] or prim < 0 or prim >= table.shape[1]:
        _put3(regs, out, 0.0, 0.0, 0.0)
        regs[out + 3] = 0.0
        return
    w = 1.0 - u - v
    for c in range(ATTRIBUTE_CORNERS):
        regs[out + c] = w * table[index, prim, 0, c] + u * table[index, prim, 1, c] + v * table[index, prim, 2, c]


@compiled(inline="always")
def _fresnel_dielectric(cos_i, eta):
    """Blender's Fresnel node: the dielectric reflectance for cos_i from the side with relative index eta
    (the node's own formula, which holds cos_i of either sign)."""
    c = abs(cos_i)
    g = eta * eta - 1.0 + c * c
    if g > 0.0:
        g = math.sqrt(g)
        a = (g - c) / (g + c)
        b = (c * (g + c) - 1.0) / (c * (g - c) + 1.0)
        return 0.5 * a * a * (1.0 + b * b)
    return 1.0


@compiled()
def _view_dependent(op, code, a, regs, hit):
    """Fresnel and Layer Weight: the shading normal they are given (or the hit's) against the Incoming."""
    wo, front = hit[6], hit[7]
    n = code[a + 1]
    # the normal as given (Cycles does not normalise it)
    cos_i = wo[0] * regs[n] + wo[1] * regs[n + 1] + wo[2] * regs[n + 2]
    out = code[a + 2]
    value = regs[code[a]]
    if op == OP_FRESNEL:
        eta = max(value, 1e-5)
        regs[out] = _fresnel_dielectric(cos_i, eta if front else 1.0 / eta)
        return
    eta = 1.0 / max(1.0 - value, 1e-5)
    regs[out] = _fresnel_dielectric(cos_i, eta if front else 1.0 / eta)
    facing = abs(cos_i)
    if value != 0.5:
        b = min(max(value, 0.0), 1.0 - 1e-5)
        b = 2.0 * b if b < 0.5 else 0.5 / (1.0 - b)
        facing = facing ** b
    regs[out + 1] = 1.0 - facing


@compiled()
def _light_path(kind, regs, out, hit):
    ray = hit[8]
    kind_of_ray = ray % 8
    depth = ray // 8
    value = 0.0
    if kind == LIGHT_CAMERA:
        value = 1.0 if kind_of_ray == RAY_CAMERA else 0.0
    elif kind == LIGHT_SHADOW:
        value = 1.0 if kind_of_ray == RAY_SHADOW else 0.0
    elif kind == LIGHT_DIFFUSE:
        value = 1.0 if kind_of_ray == RAY_DIFFUSE else 0.0
    elif kind == LIGHT_GLOSSY:
        value = 1.0 if kind_of_ray == RAY_GLOSSY else 0.0
    elif kind == LIGHT_REFLECTION:
        value = 1.0 if kind_of_ray == RAY_GLOSSY or kind_of_ray == RAY_DIFFUSE else 0.0
    elif kind == LIGHT_TRANSMISSION:
        value = 1.0 if kind_of_ray == RAY_TRANSMISSION else 0.0
    elif kind == LIGHT_RAY_DEPTH:
        value = float(depth)
    elif kind == LIGHT_RAY_LENGTH:
        value = 0.0
    regs[out] = value


@compiled(inline="always")
def _world_row(m, r, origin):
    t = m[r + 3] - (m[r] * origin[0] + m[r + 1] * origin[1] + m[r + 2] * origin[2])
    return np.float64(m[r]), np.float64(m[r + 1]), np.float64(m[r + 2]), t


@compiled(inline="always")
def _world_to(m, k, origin):
    """The 3 x 4 rows at m[k:k + 12] (a map of rebased world points) as a map of Blender's world points."""
    return _world_row(m, k, origin), _world_row(m, k + 4, origin), _world_row(m, k + 8, origin)


@compiled(inline="always")
def _inverse(r0, r1, r2):
    """The inverse of the affine map of rows r0, r1, r2 (3 x 4); zero where it has none."""
    a, b, c = r0[0], r0[1], r0[2]
    d, e, f = r1[0], r1[1], r1[2]
    g, h, i = r2[0], r2[1], r2[2]
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    s = 1.0 / det if det != 0.0 else 0.0
    m = ((s * (e * i - f * h), s * (c * h - b * i), s * (b * f - c * e)),
         (s * (f * g - d * i), s * (a * i - c * g), s * (c * d - a * f)),
         (s * (d * h - e * g), s * (b * g - a * h), s * (a * e - b * d)))
    tx, ty, tz = r0[3], r1[3], r2[3]
    return ((m[0][0], m[0][1], m[0][2], -(m[0][0] * tx + m[0][1] * ty + m[0][2] * tz)),
            (m[1][0], m[1][1], m[1][2], -(m[1][0] * tx + m[1][1] * ty + m[1][2] * tz)),
            (m[2][0], m[2][1], m[2][2], -(m[2][0] * tx + m[2][1] * ty + m[2][2] * tz)))


@compiled()
def _matrix(mt, kind, regs, out, hit):
    """OP_MATRIX: with no object (the machine alone) object space is world space."""
    prim = hit[0]
    objects = mt.objects
    row = _row(mt, prim)
    scene = objects[SCENE_ROW]
    origin = (np.float64(scene[SCENE_ORIGIN]), np.float64(scene[SCENE_ORIGIN + 1]),
              np.float64(scene[SCENE_ORIGIN + 2]))
    r0, r1, r2 = (1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0)
    if kind == MATRIX_WORLD_TO_CAMERA or kind == MATRIX_CAMERA_TO_WORLD:
        r0, r1, r2 = _world_to(scene, SCENE_CAMERA, origin)
        if kind == MATRIX_CAMERA_TO_WORLD:
            r0, r1, r2 = _inverse(r0, r1, r2)
    elif row != SCENE_ROW:
        m = objects[row]
        if kind == MATRIX_WORLD_TO_OBJECT:
            r0, r1, r2 = _world_to(m, OBJECT_TO_LOCAL, origin)
        else:                           # the object's own matrix: OBJECT_NORMAL holds its 3 x 3 transposed
            n, p = OBJECT_NORMAL, OBJECT_LOCATION
            r0 = (np.float64(m[n]), np.float64(m[n + 3]), np.float64(m[n + 6]), np.float64(m[p]))
            r1 = (np.float64(m[n + 1]), np.float64(m[n + 4]), np.float64(m[n + 7]), np.float64(m[p + 1]))
            r2 = (np.float64(m[n + 2]), np.float64(m[n + 5]), np.float64(m[n + 8]), np.float64(m[p + 2]))
    for i in range(4):
        regs[out + i] = r0[i]
        regs[out + 4 + i] = r1[i]
        regs[out + 8 + i] = r2[i]


@compiled(inline="always")
def _image(mt, code, a, regs):
    image = code[a]
    at = code[a + 1]
    out = code[a + 2]
    r, g, b = sample(mt.info, mt.texels, mt.bytes, image, regs[at], regs[at + 1])
    _put3(regs, out, r, g, b)
    regs[out + 3] = 1.0


@compiled(inline="always")
def _input(mt, op, code, a, regs, hit):
    """The instructions that read the hit (opcodes below 100). Compiled into the machine with the common
    ones it calls: a call that is handed the tables and the hit passes them as a hundred numbers, which
    was half of what a program of one Texture Coordinate node cost (160 ns against 74 ns)."""
    if op == OP_COORDINATES:
        _coordinates(mt, code[a], regs, code[a + 1], hit)
    elif op == OP_GEOMETRY:
        _geometry(mt, code[a], regs, code[a + 1], hit)
    elif op == OP_OBJECT_INFO:
        _object_info(mt, code[a], regs, code[a + 1], hit)
    elif op == OP_ATTRIBUTE:
        _attribute(mt, code[a], regs, code[a + 1], hit)
    elif op == OP_IMAGE:
        _image(mt, code, a, regs)
    elif op == OP_FRESNEL or op == OP_LAYER_WEIGHT:
        _view_dependent(op, code, a, regs, hit)
    elif op == OP_LIGHT_PATH:
        _light_path(code[a], regs, code[a + 1], hit)
    elif op == OP_MATRIX:
        _matrix(mt, code[a], regs, code[a + 1], hit)
    elif op == OP_TANGENT:
        _tangent(mt, code, a, regs, hit)
    elif op == OP_COPY:
        for i in range(code[a]):
            regs[code[a + 2] + i] = regs[code[a + 1] + i]


@compiled(inline="always")
def hit_context(prim, u, v, p, ng, ns, wo, front, ray):
    """A program's HitContext, in the one set of types the machine is compiled for (every caller's numbers
    cast alike: one compiled machine, not one per caller)."""
    return (np.int64(prim), np.float64(u), np.float64(v),
            (np.float64(p[0]), np.float64(p[1]), np.float64(p[2])),
            (np.float64(ng[0]), np.float64(ng[1]), np.float64(ng[2])),
            (np.float64(ns[0]), np.float64(ns[1]), np.float64(ns[2])),
            (np.float64(wo[0]), np.float64(wo[1]), np.float64(wo[2])), bool(front), np.int64(ray))


@compiled(inline="always")
def evaluate(mt, start, hit):
    """The colours (r, g, b) x OUTPUTS the program at word `start` of mt's code (mt: ProgramTables) gives at
    `hit` (prim, u, v, p, ng, ns, wo, front, ray), one after the other; a value that is not a finite number
    gives 0, as Blender's nodes give where they cannot compute one."""
    code, data = mt.code, mt.data
    regs = _registers()
    end = start + code[start]
    constants, at = code[start + 1], code[start + 2]
    for i in range(constants):
        regs[i] = data[at + i]
    pc = start + HEADER
    while pc < end:
        op = code[pc]
        a = pc + 2
        if op < 100:
            _input(mt, op, code, a, regs, hit)
        elif op < 150:
            nodes_math.run(op, code, a, regs)
        elif op < 200:
            nodes_color.run(op, code, a, regs)
        elif op < 240:
            nodes_noise.run(op, code, a, regs)
        elif op < 270:
            nodes_voronoi.run(op, code, a, regs)
        else:
            nodes_patterns.run(op, code, a, regs)
        pc = a + code[pc + 1]
    o, p, q = code[start + 3], code[start + 4], code[start + 5]
    return (_finite(regs[o]), _finite(regs[o + 1]), _finite(regs[o + 2]), _finite(regs[p]), _finite(regs[p + 1]),
            _finite(regs[p + 2]), _finite(regs[q]), _finite(regs[q + 1]), _finite(regs[q + 2]))


@compiled(inline="always")
def _finite(x):
    return x if math.isfinite(x) else 0.0


# --- the machine, compiled once ----------------------------------------------------------------------------
# The kernels do not compile the machine into themselves: each of them (a dozen call it) would carry its own
# copy, and numba optimises a function again with everything it calls in every function that calls it, which
# doubled the kernels' first compile. The machine is one C function (numba.cfunc, cached like the kernels);
# a kernel calls it through its address, which the material table carries (the last row of its info table,
# set only where the scene has programs), and hands it what it reads by pointer: the tables, the hit,
# and where its numbers go (three for each of its OUTPUTS).

# What the machine reads of the material table.
ProgramTables = namedtuple("ProgramTables", "code data objects prim_object attributes uv info texels bytes")


def _machine_types():
    from numba import types
    array = types.Array
    tables = types.NamedTuple([array(types.int32, 1, "C"), array(types.float32, 1, "C"), array(types.float32, 2, "C"),
                               array(types.int32, 1, "C"), array(types.float32, 4, "C"), array(types.float32, 3, "C"),
                               array(types.int64, 2, "C"), array(types.float32, 2, "C"), array(types.uint8, 2, "C")],
                              ProgramTables)
    vector = types.UniTuple(types.float64, 3)
    hit = types.Tuple([types.int64, types.float64, types.float64, vector, vector, vector, vector, types.boolean,
                       types.int64])
    return tables, hit


_TABLES_TYPE, _HIT_TYPE = _machine_types()


def _intrinsics():
    """The calls across the machine's boundary: the kernels' side (call) and the machine's (load, store)."""
    from llvmlite import ir
    from numba import types
    from numba.core import cgutils
    from numba.core.errors import TypingError
    from numba.extending import intrinsic
    word = ir.IntType(64)
    signature = ir.FunctionType(ir.VoidType(), [word, word, word, word])

    @intrinsic
    def call(typingctx, address, tables, start, hit):
        if tables != _TABLES_TYPE or hit != _HIT_TYPE:
            raise TypingError(f"the shader machine takes {_TABLES_TYPE} and {_HIT_TYPE}, not {tables} and {hit}")

        def codegen(context, builder, sig, args):
            function, tables_value, start_value, hit_value = args
            tables_at = cgutils.alloca_once_value(builder, tables_value)
            hit_at = cgutils.alloca_once_value(builder, hit_value)
            out = cgutils.alloca_once(builder, ir.DoubleType(), size=3 * OUTPUTS)
            builder.call(builder.inttoptr(function, signature.as_pointer()),
                         [builder.ptrtoint(tables_at, word), start_value, builder.ptrtoint(hit_at, word),
                          builder.ptrtoint(out, word)])
            values = [builder.load(builder.gep(out, [ir.Constant(word, i)])) for i in range(3 * OUTPUTS)]
            return context.make_tuple(builder, sig.return_type, values)
        return types.UniTuple(types.float64, 3 * OUTPUTS)(types.int64, tables, types.int64, hit), codegen

    def loader(kind):
        @intrinsic
        def load(typingctx, address):
            def codegen(context, builder, sig, args):
                return builder.load(builder.inttoptr(args[0], context.get_value_type(kind).as_pointer()))
            return kind(types.int64), codegen
        return load

    @intrinsic
    def store(typingctx, address, values):
        def codegen(context, builder, sig, args):
            out = builder.inttoptr(args[0], ir.DoubleType().as_pointer())
            for i in range(3 * OUTPUTS):
                builder.store(builder.extract_value(args[1], i), builder.gep(out, [ir.Constant(word, i)]))
            return context.get_dummy_value()
        return types.void(types.int64, types.UniTuple(types.float64, 3 * OUTPUTS)), codegen
    return call, loader(_TABLES_TYPE), loader(_HIT_TYPE), store


_call_machine, _load_tables, _load_hit, _store = _intrinsics()


def _machine(tables, start, hit, out):
    _store(out, evaluate(_load_tables(tables), start, _load_hit(hit)))


_machines = []
_machine_lock = threading.Lock()


def machine():
    """The compiled machine (numba.cfunc; compiled, or loaded from the kernels' cache, at the first call)."""
    with _machine_lock:
        if not _machines:
            numba = native.numba()
            cached = jit.cache_directory() is not None
            compile_machine = numba.cfunc(numba.types.void(*(numba.types.int64,) * 4), cache=cached,
                                          error_model="numpy", fastmath=False, _nrt=False)
            _machines.append(compile_machine(_machine))
        return _machines[0]


def machine_address():
    """Where the machine's code is (this process's), for the material table (tables.material_table)."""
    return machine().address


@compiled()
def run_all(mt, start, hit):
    """The colours (r, g, b) x OUTPUTS the program at word `start` of the material table mt's code gives at
    `hit` (a hit_context), one after the other: the machine called through its address (all 0 where the
    table has none)."""
    address = mt.info[mt.info.shape[0] - 1, 0]
    if address == 0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    tables = ProgramTables(mt.code, mt.data, mt.objects, mt.prim_object, mt.attributes, mt.uv, mt.info, mt.texels,
                           mt.bytes)
    return _call_machine(address, tables, np.int64(start), hit)


@compiled(inline="always")
def run(mt, start, hit):
    """The colour (r, g, b) the program at word `start` of the material table mt's code gives at `hit` (its
    first output)."""
    o = run_all(mt, start, hit)
    return o[0], o[1], o[2]


def constant_program(r, g, b):
    """(words, constants) of a program that gives the colour (r, g, b) everywhere."""
    return np.array([HEADER, 3, 0, 0, 0, 0], np.int32), np.array([r, g, b], np.float32)


def _points_examples():
    from ..scene.records import Materials, MaterialRow
    from ..scene.textures import Textures
    from .tables import material_table
    table = material_table(Materials.build([MaterialRow()]),
                           Textures.build([("grey", constant_program(0.5, 0.5, 0.5), "LINEAR", "REPEAT", "PROGRAM")]))
    points = np.zeros((3, 1))
    return [(table, 0, points, points, points, np.zeros((3, 1)))]


@compiled(examples=_points_examples)
def run_at_points(mt, start, points, normals, incoming, out):
    """out (3, n) = the program at `start` at points (3, n) (rebased world) with shading and true normal
    `normals` and Incoming `incoming`, seen by a camera ray from the front, on no triangle (the scene's own
    row: object space is world space): the machine alone, for the tests."""
    for i in range(points.shape[1]):
        p = (points[0, i], points[1, i], points[2, i])
        n = (normals[0, i], normals[1, i], normals[2, i])
        w = (incoming[0, i], incoming[1, i], incoming[2, i])
        r, g, b = run(mt, start, hit_context(-1, 0.0, 0.0, p, n, n, w, True, RAY_CAMERA))
        out[0, i], out[1, i], out[2, i] = r, g, b


def _object_points_examples():
    table, start, points, _, _, _ = _points_examples()[0]
    return [(table, start, np.zeros(1, np.int32), points, np.zeros(1, np.float32))]


@compiled(examples=_object_points_examples)
def run_in_object(mt, start, rows, points, out):
    """out (n,) = the first output's red of the program at `start` at points (3, n) (rebased world) as a
    volume's shader sees them inside the object of row rows[0] (its Object and Generated coordinates;
    the normals up, Incoming along them), for a density sampled over the object. mt is a material table
    with no UV and no corner attributes (a volume has none: they read 0, as in Cycles)."""
    address = mt.info[mt.info.shape[0] - 1, 0]
    if address == 0:
        return
    tables = ProgramTables(mt.code, mt.data, mt.objects, rows, mt.attributes, mt.uv, mt.info, mt.texels, mt.bytes)
    up = (0.0, 0.0, 1.0)
    for i in range(points.shape[1]):
        p = (points[0, i], points[1, i], points[2, i])
        o = _call_machine(address, tables, np.int64(start), hit_context(0, 0.0, 0.0, p, up, up, up, True, RAY_CAMERA))
        out[i] = o[0]
