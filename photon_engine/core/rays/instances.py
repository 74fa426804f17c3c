"""Instances: a mesh held once in the triangle table, in its own space, and drawn at many places.

The triangle table holds the world's triangles first and then each instanced mesh's (a prototype) in the
mesh's own space. Embree traces the prototypes through instances (rays/embree.py), and a hit on one names
its triangle as one number: `prim = instance * count + triangle`, where `count` is the table's triangle
count and instance 0 is the world itself (its triangles' numbers are their rows). Everything read per
triangle (materials, UVs, attributes) is read at `triangle`; what is read per object, at the instance's
object row; and the triangle's place, edges and normals in the world are the prototype's through the
instance's matrix, computed at the hit (instanced_* below), so that a mesh drawn 10,000 times is held once.

An instance's row (INSTANCE_WIDTH float32, the matrices Embree traces with): its matrix world <- mesh
(3 x 4, rows) and the matrix that carries normals (3 x 3, rows: the inverse transpose, times the sign of
the determinant so that a mirrored instance's normal stays its triangles' winding normal). The rows follow
the triangles' magnitudes in the geometry tables' `magnitude` array (instance k's from nt + (k - 1) x
INSTANCE_WIDTH on): an array more in the tables would cost every hit's shading, instanced or not, the time
the kernels take to hand it on.
"""

import math

import numpy as np

from ..kernels.jit import compiled
from ..kernels.vectors import times3, unit as _unit

INSTANCE_MATRIX = 0      # 12: world <- mesh, 3 x 4 rows
INSTANCE_NORMAL = 12     # 9: the normals' matrix, 3 x 3 rows
INSTANCE_WIDTH = 24
# as geometry.OFFSET_SCALE (which imports this module)
_OFFSET_SCALE = 2.0 ** -17


def instance_table(matrices):
    """(ni, INSTANCE_WIDTH) float32 rows of instances' matrices (ni, 3, 4) (world <- mesh)."""
    matrices = np.asarray(matrices, np.float32).astype(np.float64).reshape(-1, 3, 4)
    table = np.zeros((len(matrices), INSTANCE_WIDTH), np.float64)
    for k, m in enumerate(matrices):
        linear = m[:, :3]
        det = np.linalg.det(linear)
        with np.errstate(all="ignore"):
            normal = np.linalg.inv(linear).T * np.sign(det) if det != 0.0 else np.zeros((3, 3))
        table[k, INSTANCE_MATRIX:INSTANCE_MATRIX + 12] = m.ravel()
        table[k, INSTANCE_NORMAL:INSTANCE_NORMAL + 9] = normal.ravel()
    return np.ascontiguousarray(table, np.float32)


@compiled(inline="always")
def split(prim, count):
    """(instance, row of the table) of a hit's triangle number (instance 0: the world's own triangles)."""
    if prim < count:
        return 0, prim
    k = prim // count
    return k, prim - k * count


@compiled(inline="always")
def _linear(m, at, x, y, z):
    return (m[at] * x + m[at + 1] * y + m[at + 2] * z, m[at + 4] * x + m[at + 5] * y + m[at + 6] * z,
            m[at + 8] * x + m[at + 9] * y + m[at + 10] * z)


@compiled(inline="always")
def _normal(m, at, x, y, z):
    return times3(m, at + INSTANCE_NORMAL, x, y, z)


@compiled(inline="always")
def _instance(g, prim):
    """(the array its row is in, where the row starts, the table's row of its triangle) of an instance's hit."""
    count = g.v0.shape[1]
    k, t = split(prim, count)
    return g.magnitude, count + (k - 1) * INSTANCE_WIDTH, t


@compiled()
def instanced_edges(g, prim):
    """Corner 0 and the edges from it (v0, e1, e2: 3-tuples, float64) of an instance's triangle in the
    world."""
    m, at, t = _instance(g, prim)
    v0, e1, e2 = g.v0, g.e1, g.e2
    ax, ay, az = _linear(m, at, np.float64(v0[0, t]), np.float64(v0[1, t]), np.float64(v0[2, t]))
    return ((ax + m[at + 3], ay + m[at + 7], az + m[at + 11]),
            _linear(m, at, np.float64(e1[0, t]), np.float64(e1[1, t]), np.float64(e1[2, t])),
            _linear(m, at, np.float64(e2[0, t]), np.float64(e2[1, t]), np.float64(e2[2, t])))


@compiled()
def instanced_frame(g, prim):
    """An instance's triangle in the world as the geometry's tables give a world triangle: v0, e1, e2, its
    unit (winding) normal (3-tuples), its coordinates' magnitude and its three edge margins (3-tuple), the
    margins by Geometry's rule from its world corners (geometry.Geometry)."""
    (ox, oy, oz), (ax, ay, az), (bx, by, bz) = instanced_edges(g, prim)
    m, at, t = _instance(g, prim)
    n = g.normals
    nx, ny, nz = _unit(*_normal(m, at, np.float64(n[0, t]), np.float64(n[1, t]), np.float64(n[2, t])))
    magnitude = max(max(abs(ox), max(abs(oy), abs(oz))),
                    max(max(abs(ox + ax), max(abs(oy + ay), abs(oz + az))),
                        max(abs(ox + bx), max(abs(oy + by), abs(oz + bz)))))
    cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    double_area = math.sqrt(cx * cx + cy * cy + cz * cz)
    m0 = m1 = m2 = 0.0
    if double_area > 0.0:
        scale = _OFFSET_SCALE * magnitude / double_area
        m0 = scale * math.sqrt((bx - ax) ** 2 + (by - ay) ** 2 + (bz - az) ** 2)
        m1 = scale * math.sqrt(bx * bx + by * by + bz * bz)
        m2 = scale * math.sqrt(ax * ax + ay * ay + az * az)
        if not m0 + m1 + m2 < 0.5:
            m0 = m1 = m2 = 0.0
    return (ox, oy, oz), (ax, ay, az), (bx, by, bz), (nx, ny, nz), magnitude, (m0, m1, m2)


@compiled()
def instanced_point(g, prim, u, v):
    """geometry's hit point (kept inside the edges by the margins) on an instance's triangle."""
    (ox, oy, oz), (ax, ay, az), (bx, by, bz), _, _, (m0, m1, m2) = instanced_frame(g, prim)
    b1 = max(u, m1)
    b2 = max(v, m2)
    b0 = max(1.0 - u - v, m0)
    scale = 1.0 / (b0 + b1 + b2)
    b1 *= scale
    b2 *= scale
    return ox + b1 * ax + b2 * bx, oy + b1 * ay + b2 * by, oz + b1 * az + b2 * bz


@compiled()
def instanced_shading_normal(g, prim, u, v):
    """The interpolated corner normal (not of unit length) of an instance's triangle at u, v, in the world:
    each corner's normal turned by the instance and made unit first, as a world mesh's are at export."""
    m, at, t = _instance(g, prim)
    cn = g.corner_normals
    w = 1.0 - u - v
    x0, y0, z0 = _unit(*_normal(m, at, np.float64(cn[0, 0, t]), np.float64(cn[0, 1, t]), np.float64(cn[0, 2, t])))
    x1, y1, z1 = _unit(*_normal(m, at, np.float64(cn[1, 0, t]), np.float64(cn[1, 1, t]), np.float64(cn[1, 2, t])))
    x2, y2, z2 = _unit(*_normal(m, at, np.float64(cn[2, 0, t]), np.float64(cn[2, 1, t]), np.float64(cn[2, 2, t])))
    # the corner normals' own sign is the mesh's; a mirrored instance's carry the determinant's sign
    # through the normals' matrix, which a shading normal must not take: Blender flips neither
    a = at
    d = (m[a] * (m[a + 5] * m[a + 10] - m[a + 6] * m[a + 9]) - m[a + 1] * (m[a + 4] * m[a + 10] - m[a + 6] * m[a + 8])
         + m[a + 2] * (m[a + 4] * m[a + 9] - m[a + 5] * m[a + 8]))
    s = -1.0 if d < 0.0 else 1.0
    return (s * (w * x0 + u * x1 + v * x2), s * (w * y0 + u * y1 + v * y2), s * (w * z0 + u * z1 + v * z2))


@compiled(inline="always")
def normal_at(g, prim):
    """The geometric (winding) normal of triangle prim in the world, float32."""
    if prim < g.normals.shape[1]:
        return g.normals[0, prim], g.normals[1, prim], g.normals[2, prim]
    n = instanced_frame(g, prim)[3]
    return np.float32(n[0]), np.float32(n[1]), np.float32(n[2])


@compiled(inline="always")
def edges_at(g, prim):
    """The edges e1, e2 from corner 0 of triangle prim in the world (3-tuples, float32)."""
    if prim < g.e1.shape[1]:
        return ((g.e1[0, prim], g.e1[1, prim], g.e1[2, prim]), (g.e2[0, prim], g.e2[1, prim], g.e2[2, prim]))
    _, a, b = instanced_edges(g, prim)
    return ((np.float32(a[0]), np.float32(a[1]), np.float32(a[2])),
            (np.float32(b[0]), np.float32(b[1]), np.float32(b[2])))


@compiled(inline="always")
def magnitude_at(g, prim):
    """The largest coordinate magnitude of triangle prim's corners in the world, float32."""
    if prim < g.v0.shape[1]:
        return g.magnitude[prim]
    return np.float32(instanced_frame(g, prim)[4])


def _gather_examples():
    from .geometry import example_geometry_tables
    k = 1
    return [(example_geometry_tables(), np.zeros(k, np.int64), np.empty((3, k), np.float32), np.empty((3, k), np.float32),
             np.empty((3, k), np.float32), np.empty((3, k), np.float32), np.empty((3, 3, k), np.float32),
             np.empty((3, k), np.float32), np.empty(k, np.float32))]


@compiled(examples=_gather_examples)
def gather_frames(g, prim, v0, e1, e2, normals, corner_normals, margin, magnitude):
    """The world frames of triangles prim (k,) (instances' or the world's) as (3, k) / (3, 3, k) / (k,)
    float32 columns, as Geometry's own tables hold a world triangle's."""
    count = g.v0.shape[1]
    for i in range(prim.shape[0]):
        p = prim[i]
        if p < count:
            for c in range(3):
                v0[c, i] = g.v0[c, p]
                e1[c, i] = g.e1[c, p]
                e2[c, i] = g.e2[c, p]
                normals[c, i] = g.normals[c, p]
                margin[c, i] = g.edge_margin[c, p]
                for j in range(3):
                    corner_normals[j, c, i] = g.corner_normals[j, c, p]
            magnitude[i] = g.magnitude[p]
            continue
        o, a, b, n, mag, mg = instanced_frame(g, p)
        for c in range(3):
            v0[c, i] = o[c]
            e1[c, i] = a[c]
            e2[c, i] = b[c]
            normals[c, i] = n[c]
            margin[c, i] = mg[c]
        magnitude[i] = mag
        for j in range(3):
            # a corner's own normal: the interpolation at that corner
            s = instanced_shading_normal(g, p, 1.0 if j == 1 else 0.0, 1.0 if j == 2 else 0.0)
            for c in range(3):
                corner_normals[j, c, i] = s[c]
