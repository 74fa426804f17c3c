"""Direct light, compiled: one sample of every light at each shading point, and its shadow ray.

The lights are packed once per render into a table (LightTable.build): a kind and a row of constants per
light (each light writes its own: base.Light.direct_row), and the emissive triangles' pick table. `samples`
draws one direction towards each light per point by its kind's rules (written out in numpy, as the
reference these are tested against, in tests/core/light_reference.py: a point, a facing disk or a sphere for
round lights with their spot cone, the sun's cone, a point on an area light with its spread, an emissive
triangle picked by power, the world cosine-weighted, or with an image half by its table and half by the
cosine, weighted by the two densities together) and writes the shadow rays of the samples that arrive
on the side the surface is seen from; Embree then tests them, and `sample_direct` returns what arrives.
"""

import math
from collections import namedtuple

import numpy as np

from ..kernels import timing
from ..rays.sampling import take_columns
from ..rays.geometry import FAR, OFFSET_SCALE, example_geometry_tables
from . import environment
from .environment import W_MAP, W_RADIANCE
from ..kernels.jit import compiled
from ..surfaces.tables import example_material_table
from ..surfaces.texels import sample as texel_colour
from ..surfaces.shading import (INV_PI, _dot, basis, coat_share, cosine_direction, fresnel, ggx_reflection, hit_point,
                      multiscatter_share, offset_origin, reflection_normal, to_world)

POINT, SPOT, SUN, AREA, EMISSIVE, WORLD = range(6)

# row layout: round lights (point, spot)
R_POSITION, R_INTENSITY, R_RADIUS, R_SOFT, R_RADIANCE, R_FRAME, R_COS_HALF, R_SMOOTH = 0, 3, 6, 7, 8, 11, 20, 21
# sun
S_TOWARD, S_COS_MAX, S_LI, S_RADIANCE = 0, 3, 4, 7
# area
A_CENTER, A_HALF_U, A_HALF_V, A_NORMAL, A_ELLIPSE, A_AREA, A_RADIANCE, A_TAN_HALF, A_SPREAD_NORM = (
    0, 3, 6, 9, 12, 13, 14, 17, 18)
# the world: environment.W_*
ROW = 24

STOP_SHORT = 4.0 * OFFSET_SCALE

# The lights as the kernels read them (LightTable.tables): kinds (L,) int64, rows (L, ROW) float64, the
# emissive triangles' table (cdf, prims, inv_pdf, radiance, images, corners) and the world's image tables.
LightTables = namedtuple("LightTables", "kinds rows emissive environment")
# The points lights are sampled at: prim (k,) int64 (their triangles), points, ng, ns (3, k) float32.
ShadingPoints = namedtuple("ShadingPoints", "prim points ng ns")
# What `samples` writes, one entry a sample that arrives: wi, li (3, j) float32 (its direction and
# radiance / pdf), point (j,) int64 (which point), and its shadow ray, rows origins and directions (j, 3)
# and lengths tmax (j,) float32.
LightSamples = namedtuple("LightSamples", "wi li point origins directions tmax")
# The points light samples are reflected at (reflect_samples): diffuse, specular (3, k) float32, alpha (k,)
# float32 (the specular lobe's GGX alpha), glossy (k,) bool (reflect by the lobe too), wo, ns, ng (3, k)
# float32 and material (k,) int64.
LitPoints = namedtuple("LitPoints", "diffuse specular alpha glossy wo ns ng material")


class LightTable:
    """The render's lights as the kernels read them: kinds (L,) int64, rows (L, ROW) float64, and the
    emissive triangles' table (cdf, prims, inv_pdf, radiance; empty without them), the world's image
    tables (environment.no_tables() without one); shaped and camera_visible (L,) bool: Light.has_shape and
    Light.camera_visible."""

    def __init__(self, kinds, rows, emissive, shaped=None, camera_visible=None, environment_tables=None):
        self.kinds, self.rows, self.emissive = kinds, rows, emissive
        self.environment = environment.no_tables() if environment_tables is None else environment_tables
        self.shaped = np.zeros(len(kinds), bool) if shaped is None else shaped
        self.camera_visible = np.zeros(len(kinds), bool) if camera_visible is None else camera_visible

    def __len__(self):
        return len(self.kinds)

    @property
    def tables(self):
        """The lights as the kernels read them (LightTables)."""
        return LightTables(self.kinds, self.rows, self.emissive, self.environment)

    @staticmethod
    def build(lights):
        """The table of lights (base.Light): each writes its own row and names its kind (Light.direct_row), and
        hands over the tables beyond its row it needs (Light.direct_tables)."""
        kinds = np.zeros(len(lights), np.int64)
        rows = np.zeros((len(lights), ROW), np.float64)
        emissive = (np.zeros(1), np.zeros(1, np.int64), np.zeros(1, np.float32), np.zeros((3, 1), np.float32),
                    np.full(1, -1, np.int64), np.zeros((1, 3, 2)))
        tables = None
        textures = None
        for i, light in enumerate(lights):
            kinds[i] = light.direct_row(rows[i])
            extra = light.direct_tables()
            if extra is not None:
                emissive = emissive if extra.emissive is None else extra.emissive
                tables = tables if extra.environment is None else extra.environment
                textures = textures if extra.textures is None else extra.textures
        if tables is None and textures is not None:
            # emission textures are read from the world's tables: the scene's images, without a world image
            empty = environment.no_tables()
            tables = (np.ascontiguousarray(textures.info, np.int64), np.ascontiguousarray(textures.texels),
                      np.ascontiguousarray(textures.bytes), empty[3], empty[4])
        return LightTable(kinds, rows, emissive, np.array([light.has_shape for light in lights], bool),
                          np.array([light.camera_visible for light in lights], bool), tables)


# --- one sample of one light --------------------------------------------------------------

@compiled(inline="always")
def _stop_short(distance, qx, qy, qz, magnitude):
    """A shadow ray's length to a light point q, stopped short of it by more than a surface offset there."""
    m = max(magnitude, max(abs(qx), max(abs(qy), abs(qz))))
    return max(distance - STOP_SHORT * m, 0.0)


@compiled(inline="always")
def _uniform_cone(u1, u2, cos_max):
    z = 1.0 - u1 * (1.0 - cos_max)
    r = math.sqrt(max(0.0, 1.0 - z * z))
    phi = 2.0 * math.pi * u2
    return r * math.cos(phi), r * math.sin(phi), z


@compiled(inline="always")
def _spot_attenuation(cos_angle, cos_half, smooth):
    if smooth <= 0.0:
        return 1.0 if cos_angle > cos_half else 0.0
    x = min(max((cos_angle - cos_half) / smooth, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


@compiled(inline="always")
def _round(row, px, py, pz, u0, u1):
    """A point or spot light's sample at p (before its cone): (wi, tmax, li scale on the row's radiance or
    intensity, which of the two: 0 intensity, 1 radiance)."""
    tx, ty, tz = row[R_POSITION] - px, row[R_POSITION + 1] - py, row[R_POSITION + 2] - pz
    d = math.sqrt(tx * tx + ty * ty + tz * tz)
    r = row[R_RADIUS]
    inv = 1.0 / d if d > 0.0 else 0.0
    if r <= 0.0:
        return (tx * inv, ty * inv, tz * inv), _stop_short(d, row[R_POSITION], row[R_POSITION + 1],
                                                           row[R_POSITION + 2], 0.0), inv * inv, 0
    ax, ay, az = tx * inv, ty * inv, tz * inv
    if row[R_SOFT] != 0.0:
        # a uniform point on the disk facing p: li = L cos_l A / dist^2
        rr = r * math.sqrt(u0)
        phi = 2.0 * math.pi * u1
        x, y = rr * math.cos(phi), rr * math.sin(phi)
        t, b = basis(ax, ay, az)
        qx, qy, qz = tx + x * t[0] + y * b[0], ty + x * t[1] + y * b[1], tz + x * t[2] + y * b[2]
        dist2 = qx * qx + qy * qy + qz * qz
        dist = math.sqrt(dist2)
        inv_q = 1.0 / dist if dist > 0.0 else 0.0
        wx, wy, wz = qx * inv_q, qy * inv_q, qz * inv_q
        cos_l = _dot(wx, wy, wz, ax, ay, az)
        scale = cos_l * math.pi * r * r * (1.0 / dist2 if dist2 > 0.0 else 0.0)
        return (wx, wy, wz), _stop_short(dist, px + qx, py + qy, pz + qz, 0.0), scale, 1
    # a sphere: uniform in the cone it subtends; li = L x solid angle
    if d <= r:
        # inside the sphere: the light is a point at its centre
        return (ax, ay, az), _stop_short(d, px + ax * d, py + ay * d, pz + az * d, 0.0), inv * inv, 0
    sin2 = r * r / (d * d)
    cos_max = math.sqrt(max(0.0, 1.0 - sin2))
    lx, ly, lz = _uniform_cone(u0, u1, cos_max)
    wx, wy, wz = to_world(lx, ly, lz, ax, ay, az)
    dist = max(d * lz - math.sqrt(max(0.0, r * r - d * d * (1.0 - lz * lz))), 0.0)
    return ((wx, wy, wz), _stop_short(dist, px + wx * dist, py + wy * dist, pz + wz * dist, 0.0),
            2.0 * math.pi * sin2 / (1.0 + cos_max), 1)


@compiled(inline="always")
def _spread(row, cos_l):
    """An area light's radiance factor at angle acos(cos_l) from its normal (Area.spread_factor)."""
    if cos_l <= 0.0:
        return 0.0
    tan_half = row[A_TAN_HALF]
    if tan_half < 0.0:
        return 1.0
    tan_t = math.sqrt(max(0.0, 1.0 - cos_l * cos_l)) / cos_l
    return max(0.0, tan_half - tan_t) * row[A_SPREAD_NORM]


@compiled(inline="always")
def _emissive(lights, g, px, py, pz, u0, u1, u2):
    """sample_light for an emissive mesh: a triangle picked by its power (three numbers u0, u1, u2), a uniform
    point on it, and its emission texture there: (wi, tmax, li)."""
    env = lights.environment
    cdf, prims, inv_pdf, radiance, images, corners = lights.emissive
    total = cdf[cdf.shape[0] - 1]
    pick = min(np.searchsorted(cdf, u0 * total, side="right"), cdf.shape[0] - 1)
    prim = prims[pick]
    s = math.sqrt(u1)
    b1, b2 = 1.0 - s, u2 * s
    normals, magnitude = g.normals, g.magnitude
    qx, qy, qz = hit_point(g, prim, b1, b2)
    tx, ty, tz = qx - px, qy - py, qz - pz
    d2 = tx * tx + ty * ty + tz * tz
    d = math.sqrt(d2)
    inv = 1.0 / d if d > 0.0 else 0.0
    wx, wy, wz = tx * inv, ty * inv, tz * inv
    cos_l = abs(_dot(wx, wy, wz, normals[0, prim], normals[1, prim], normals[2, prim]))
    scale = cos_l * inv_pdf[pick] * inv * inv
    r, gr, b = radiance[0, pick] * scale, radiance[1, pick] * scale, radiance[2, pick] * scale
    image = images[pick]
    if image >= 0:
        # the emission texture at the point (its tables are the world's: env)
        w0 = 1.0 - b1 - b2
        ts = w0 * corners[pick, 0, 0] + b1 * corners[pick, 1, 0] + b2 * corners[pick, 2, 0]
        tt = w0 * corners[pick, 0, 1] + b1 * corners[pick, 1, 1] + b2 * corners[pick, 2, 1]
        fr, fg, fb = texel_colour(env[0], env[1], env[2], image, ts, tt)
        r, gr, b = r * fr, gr * fg, b * fb
    return (wx, wy, wz), _stop_short(d, qx, qy, qz, magnitude[prim]), (r, gr, b)


@compiled(inline="always")
def sample_light(kind, row, lights, g, p, n, u):
    """One direction from p (shading normal n; 3-tuples) towards a light of kind `kind` with its row of
    lights (LightTables), by three numbers u: (wi, tmax, li) with li = radiance / pdf."""
    (px, py, pz), (nx, ny, nz), (u0, u1, u2), env = p, n, u, lights.environment
    if kind == POINT or kind == SPOT:
        wi, tmax, scale, of_radiance = _round(row, px, py, pz, u0, u1)
        at = R_RADIANCE if of_radiance == 1 else R_INTENSITY
        if kind == SPOT:
            # the cone, judged from the light's centre in its local frame
            vx, vy, vz = px - row[R_POSITION], py - row[R_POSITION + 1], pz - row[R_POSITION + 2]
            lz = row[R_FRAME + 6] * vx + row[R_FRAME + 7] * vy + row[R_FRAME + 8] * vz
            lx = row[R_FRAME] * vx + row[R_FRAME + 1] * vy + row[R_FRAME + 2] * vz
            ly = row[R_FRAME + 3] * vx + row[R_FRAME + 4] * vy + row[R_FRAME + 5] * vz
            length = math.sqrt(lx * lx + ly * ly + lz * lz)
            cos_angle = -lz / length if length > 0.0 else 0.0
            scale *= _spot_attenuation(cos_angle, row[R_COS_HALF], row[R_SMOOTH])
        return wi, tmax, (row[at] * scale, row[at + 1] * scale, row[at + 2] * scale)
    if kind == SUN:
        tx, ty, tz = row[S_TOWARD], row[S_TOWARD + 1], row[S_TOWARD + 2]
        if row[S_COS_MAX] < 1.0:
            lx, ly, lz = _uniform_cone(u0, u1, row[S_COS_MAX])
            tx, ty, tz = to_world(lx, ly, lz, tx, ty, tz)
        return (tx, ty, tz), FAR, (row[S_LI], row[S_LI + 1], row[S_LI + 2])
    if kind == AREA:
        if row[A_ELLIPSE] != 0.0:
            rr = math.sqrt(u0)
            phi = 2.0 * math.pi * u1
            x, y = rr * math.cos(phi), rr * math.sin(phi)
        else:
            x, y = 2.0 * u0 - 1.0, 2.0 * u1 - 1.0
        qx = row[A_CENTER] + x * row[A_HALF_U] + y * row[A_HALF_V]
        qy = row[A_CENTER + 1] + x * row[A_HALF_U + 1] + y * row[A_HALF_V + 1]
        qz = row[A_CENTER + 2] + x * row[A_HALF_U + 2] + y * row[A_HALF_V + 2]
        tx, ty, tz = qx - px, qy - py, qz - pz
        d2 = tx * tx + ty * ty + tz * tz
        d = math.sqrt(d2)
        inv = 1.0 / d if d > 0.0 else 0.0
        wx, wy, wz = tx * inv, ty * inv, tz * inv
        cos_l = -_dot(wx, wy, wz, row[A_NORMAL], row[A_NORMAL + 1], row[A_NORMAL + 2])
        scale = _spread(row, cos_l) * cos_l * row[A_AREA] * inv * inv
        return ((wx, wy, wz), _stop_short(d, qx, qy, qz, 0.0),
                (row[A_RADIANCE] * scale, row[A_RADIANCE + 1] * scale, row[A_RADIANCE + 2] * scale))
    if kind == EMISSIVE:
        return _emissive(lights, g, px, py, pz, u0, u1, u2)
    if row[W_MAP] == 0.0:
        # the constant world: cosine-weighted around the shading normal; li = L pi / cos
        wx, wy, wz = cosine_direction(u0, u1, nx, ny, nz)
        cos = _dot(wx, wy, wz, nx, ny, nz)
        scale = math.pi / cos if cos > 1e-7 else 0.0
        return (wx, wy, wz), FAR, (row[W_RADIANCE] * scale, row[W_RADIANCE + 1] * scale,
                                   row[W_RADIANCE + 2] * scale)
    # the world's image: half the pixel's stratified pairs go to the image's table, half to the cosine (u0
    # split in two, so that both halves stay stratified); li = L / the density of the two together, so
    # that either finds what the other misses
    if u0 < 0.5:
        wx, wy, wz = cosine_direction(2.0 * u0, u1, nx, ny, nz)
        p_map = environment.density(row, env, wx, wy, wz)
    else:
        w, p_map = environment.draw(row, env, 2.0 * u0 - 1.0, u1)
        wx, wy, wz = w[0], w[1], w[2]
    pdf = 0.5 * (max(_dot(wx, wy, wz, nx, ny, nz), 0.0) * INV_PI + p_map)
    if not pdf > 0.0:
        return (wx, wy, wz), FAR, (0.0, 0.0, 0.0)
    r, gr, b = environment.radiance(row, env, wx, wy, wz)
    return (wx, wy, wz), FAR, (r / pdf, gr / pdf, b / pdf)


@compiled(inline="always")
def light_hit(kind, row, ox, oy, oz, dx, dy, dz, tmax):
    """The radiance a ray from o along unit d sees of a light with a shape before tmax, or None-like zeros
    (the tests' light_reference.visible: the round light's facing disk or sphere with its spot cone at o, the
    sun's disk for a ray that leaves the scene, the area light's emitting side with its spread), and the
    distance along the ray at which it is seen (FAR for the sun)."""
    if kind == POINT or kind == SPOT:
        cx, cy, cz = row[R_POSITION] - ox, row[R_POSITION + 1] - oy, row[R_POSITION + 2] - oz
        along = _dot(cx, cy, cz, dx, dy, dz)
        oc2 = cx * cx + cy * cy + cz * cz
        miss2 = oc2 - along * along
        r = row[R_RADIUS]
        if row[R_SOFT] != 0.0:
            t = oc2 / along if along > 0.0 else math.inf      # the disk facing the ray's origin
        else:
            t = along - math.sqrt(max(r * r - miss2, 0.0))
        if not (miss2 <= r * r and along > 0.0 and t < tmax):
            return 0.0, 0.0, 0.0, 0.0
        scale = 1.0
        if kind == SPOT:
            vx, vy, vz = -cx, -cy, -cz
            lx = row[R_FRAME] * vx + row[R_FRAME + 1] * vy + row[R_FRAME + 2] * vz
            ly = row[R_FRAME + 3] * vx + row[R_FRAME + 4] * vy + row[R_FRAME + 5] * vz
            lz = row[R_FRAME + 6] * vx + row[R_FRAME + 7] * vy + row[R_FRAME + 8] * vz
            length = math.sqrt(lx * lx + ly * ly + lz * lz)
            scale = _spot_attenuation(-lz / length if length > 0.0 else 0.0, row[R_COS_HALF], row[R_SMOOTH])
        return row[R_RADIANCE] * scale, row[R_RADIANCE + 1] * scale, row[R_RADIANCE + 2] * scale, t
    if kind == SUN:
        if _dot(dx, dy, dz, row[S_TOWARD], row[S_TOWARD + 1], row[S_TOWARD + 2]) >= row[S_COS_MAX] and \
                tmax >= 0.5 * FAR:
            return row[S_RADIANCE], row[S_RADIANCE + 1], row[S_RADIANCE + 2], FAR
        return 0.0, 0.0, 0.0, 0.0
    if kind == AREA:
        nx, ny, nz = row[A_NORMAL], row[A_NORMAL + 1], row[A_NORMAL + 2]
        denom = _dot(dx, dy, dz, nx, ny, nz)
        if not denom < 0.0:             # only the emitting side is seen
            return 0.0, 0.0, 0.0, 0.0
        t = _dot(ox - row[A_CENTER], oy - row[A_CENTER + 1], oz - row[A_CENTER + 2], nx, ny, nz) / -denom
        if not (t > 0.0 and t < tmax):
            return 0.0, 0.0, 0.0, 0.0
        qx, qy, qz = ox + t * dx - row[A_CENTER], oy + t * dy - row[A_CENTER + 1], oz + t * dz - row[A_CENTER + 2]
        ux, uy, uz = row[A_HALF_U], row[A_HALF_U + 1], row[A_HALF_U + 2]
        vx, vy, vz = row[A_HALF_V], row[A_HALF_V + 1], row[A_HALF_V + 2]
        x = _dot(qx, qy, qz, ux, uy, uz) / (ux * ux + uy * uy + uz * uz)
        y = _dot(qx, qy, qz, vx, vy, vz) / (vx * vx + vy * vy + vz * vz)
        inside = x * x + y * y <= 1.0 if row[A_ELLIPSE] != 0.0 else abs(x) <= 1.0 and abs(y) <= 1.0
        if not inside:
            return 0.0, 0.0, 0.0, 0.0
        scale = _spread(row, -denom)
        return row[A_RADIANCE] * scale, row[A_RADIANCE + 1] * scale, row[A_RADIANCE + 2] * scale, t
    return 0.0, 0.0, 0.0, 0.0


@compiled(inline="always")
def light_seen(kind, row, ox, oy, oz, dx, dy, dz, tmax):
    """light_hit's radiance alone."""
    r, g, b, _ = light_hit(kind, row, ox, oy, oz, dx, dy, dz, tmax)
    return r, g, b


@compiled(inline="always")
def _seen_of(kind, row, origins, directions, tmax, sees, beta, sample, target):
    """add_seen's loop over the rays for one light, of a kind the caller passes as a constant."""
    for i in range(origins.shape[1]):
        if not sees[i]:
            continue
        r = light_seen(kind, row, origins[0, i], origins[1, i], origins[2, i], directions[0, i],
                       directions[1, i], directions[2, i], tmax[i])
        if r[0] == 0.0 and r[1] == 0.0 and r[2] == 0.0:
            continue
        j = sample[i]
        for c in range(3):
            target[c, j] += r[c] * beta[c, i]


def _add_seen_examples():
    table = _samples_examples()[0][0]
    column, up, one = np.zeros((3, 1), np.float32), np.array([[0.0], [0.0], [1.0]], np.float32), np.zeros(1, np.int64)
    return [(table.kinds, table.rows, np.ones(6, bool), column, up, np.ones(1, np.float32), np.ones(1, bool),
             column.copy(), one, column.copy())]


@compiled(examples=_add_seen_examples)
def add_seen(kinds, rows, use, origins, directions, tmax, sees, beta, sample, target):
    """Light the rays (3, n) see of the lights marked `use` before tmax (n,), where `sees` (n,) (the path got
    there by a delta bounce or from the camera), times the throughput beta (3, n), added to
    target[:, sample]. (The loop over the rays is written out per kind of light, as in samples.)"""
    for light in range(kinds.shape[0]):
        if not use[light]:
            continue
        kind, row = kinds[light], rows[light]
        if kind == POINT:
            _seen_of(POINT, row, origins, directions, tmax, sees, beta, sample, target)
        elif kind == SPOT:
            _seen_of(SPOT, row, origins, directions, tmax, sees, beta, sample, target)
        elif kind == SUN:
            _seen_of(SUN, row, origins, directions, tmax, sees, beta, sample, target)
        elif kind == AREA:
            _seen_of(AREA, row, origins, directions, tmax, sees, beta, sample, target)


# --- batches -------------------------------------------------------------------------------

@compiled(inline="always")
def _light_samples(kind, light, row, lights, g, at, u, out, count):
    """samples' loop over the points for one light, of a kind the caller passes as a constant."""
    points, ng, ns = at.points, at.ng, at.ns
    wi, li, point, origins, directions, tmax = out.wi, out.li, out.point, out.origins, out.directions, out.tmax
    for i in range(points.shape[1]):
        px, py, pz = points[0, i], points[1, i], points[2, i]
        nx, ny, nz = ns[0, i], ns[1, i], ns[2, i]
        w, distance, l = sample_light(kind, row, lights, g, (px, py, pz), (nx, ny, nz),
                                      (u[0, light, i], u[1, light, i], u[2, light, i]))
        if not (_dot(nx, ny, nz, w[0], w[1], w[2]) > 0.0 and _dot(ng[0, i], ng[1, i], ng[2, i], w[0], w[1], w[2])
                > 0.0 and max(l[0], max(l[1], l[2])) > 0.0):
            continue
        ox, oy, oz = offset_origin(g, at.prim[i], px, py, pz, w[0], w[1], w[2])
        if distance < 0.5 * FAR:
            # aimed from the offset origin at the light point itself
            ax = px + w[0] * distance - ox
            ay = py + w[1] * distance - oy
            az = pz + w[2] * distance - oz
            length = math.sqrt(ax * ax + ay * ay + az * az)
            if length > 0.0:
                ax, ay, az = ax / length, ay / length, az / length
            else:
                ax, ay, az = w[0], w[1], w[2]
        else:
            ax, ay, az, length = w[0], w[1], w[2], distance
        for c in range(3):
            wi[c, count] = w[c]
            li[c, count] = l[c]
        point[count] = i
        origins[count, 0], origins[count, 1], origins[count, 2] = ox, oy, oz
        directions[count, 0], directions[count, 1], directions[count, 2] = ax, ay, az
        tmax[count] = min(length, FAR)
        count += 1
    return count


def _samples_examples():
    """Every kind of light at one point, for samples' examples."""
    table = LightTable(np.arange(6, dtype=np.int64), np.zeros((6, ROW)), LightTable.build([]).emissive)
    table.rows[:, R_RADIUS] = 0.1
    up = np.array([[0.0], [0.0], [1.0]], np.float32)
    out = LightSamples(np.empty((3, 6), np.float32), np.empty((3, 6), np.float32), np.empty(6, np.int64),
                       np.empty((6, 3), np.float32), np.empty((6, 3), np.float32), np.empty(6, np.float32))
    return [(table.tables, example_geometry_tables(), ShadingPoints(np.zeros(1, np.int64), np.zeros((3, 1), np.float32),
                                                                    up, up.copy()),
             np.full((3, 6, 1), 0.5, np.float32), out)]


@compiled(examples=_samples_examples)
def samples(lights, g, at, u, out):
    """One sample of every light (LightTables) at each point of at (ShadingPoints, (3, k)), u (3, lights,
    k): the samples that arrive on the side the surface is seen from (by both normals: no light through
    thin walls) and carry light are written in order into out (LightSamples), with their shadow rays aimed
    from just off the surface at the light point itself. Returns how many were written.

    The loop over the points is written out for each kind of light with the kind a constant, so that the
    compiler drops the other kinds' branches from it (measured on an area light: 9 ns a sample, against
    140 ns with the kind read in the loop)."""
    count = 0
    for light in range(lights.kinds.shape[0]):
        kind, row = lights.kinds[light], lights.rows[light]
        if kind == POINT:
            count = _light_samples(POINT, light, row, lights, g, at, u, out, count)
        elif kind == SPOT:
            count = _light_samples(SPOT, light, row, lights, g, at, u, out, count)
        elif kind == SUN:
            count = _light_samples(SUN, light, row, lights, g, at, u, out, count)
        elif kind == AREA:
            count = _light_samples(AREA, light, row, lights, g, at, u, out, count)
        elif kind == EMISSIVE:
            count = _light_samples(EMISSIVE, light, row, lights, g, at, u, out, count)
        else:
            count = _light_samples(WORLD, light, row, lights, g, at, u, out, count)
    return count


def _reflect_examples():
    one, column = np.zeros(1, np.int64), lambda: np.zeros((3, 1), np.float32)
    up = np.array([[0.0], [0.0], [1.0]], np.float32)
    at = LitPoints(column(), column(), np.full(1, 0.5, np.float32), np.ones(1, bool), up, up.copy(), up.copy(), one)
    return [(one, one, up.copy(), up.copy(), at, example_material_table(), column(), column())]


@compiled(examples=_reflect_examples)
def reflect_samples(need, point, wi, li, at, mt, out_diffuse, out_glossy):
    """The light samples (wi, li (3, j); point (j,) into need, the hits (k,) that were sampled) reflected
    at the points `at` (LitPoints) towards wo by the diffuse part (d / pi x li x cos, into out_diffuse
    (3, k)) and, at hits marked glossy, by the rough specular lobe about the camera's reflection normal
    (s x li x GGX f cos, into out_glossy); alpha (k,) the lobe's GGX alpha. At a coated material (its row
    of the material table mt) the coat's share of s (shading.coated) is weighed by the Fresnel of each
    sample's microfacet instead: a rough dielectric reflects little at grazing half-vectors. Where the
    material's multiscatter is set, the rest of s (a metal's, a glossy lobe's) returns the light its
    single scattering loses (materials.multiscatter_gain)."""
    diffuse, specular, alpha, glossy, wo, ns, ng = at.diffuse, at.specular, at.alpha, at.glossy, at.wo, at.ns, at.ng
    coat_tables = mt.coats
    for j in range(point.shape[0]):
        h = need[point[j]]
        w = (wi[0, j], wi[1, j], wi[2, j])
        nx, ny, nz = ns[0, h], ns[1, h], ns[2, h]
        cos = max(_dot(nx, ny, nz, w[0], w[1], w[2]), 0.0) * INV_PI
        for c in range(3):
            out_diffuse[c, h] += diffuse[c, h] * li[c, j] * cos
        if glossy[h]:
            ox, oy, oz = wo[0, h], wo[1, h], wo[2, h]
            mx, my, mz = reflection_normal(ng[0, h], ng[1, h], ng[2, h], ox, oy, oz, nx, ny, nz)
            f = ggx_reflection(ox, oy, oz, w[0], w[1], w[2], mx, my, mz, alpha[h])
            m = at.material[h]
            row = mt.material[m]
            k = multiscatter_share(coat_tables, m, _dot(ox, oy, oz, nx, ny, nz), alpha[h]) \
                if row.multiscatter != 0.0 else 0.0
            weight = row.coat
            if weight > 0.0:
                share = weight * coat_share(coat_tables, m, _dot(ox, oy, oz, nx, ny, nz), alpha[h], 1)
                hx, hy, hz = ox + w[0], oy + w[1], oz + w[2]
                length = math.sqrt(hx * hx + hy * hy + hz * hz)
                cos_h = _dot(ox, oy, oz, hx, hy, hz) / length if length > 0.0 else 1.0
                own = weight * fresnel(cos_h, row.coat_ior)
                for c in range(3):
                    rest = max(specular[c, h] - share, 0.0)
                    out_glossy[c, h] += (rest / (1.0 - rest * k) + own) * li[c, j] * f
            else:
                for c in range(3):
                    out_glossy[c, h] += specular[c, h] / (1.0 - specular[c, h] * k) * li[c, j] * f


def sample_direct(geometry, table, surface, rng, u=None, through=None):
    """One light sample per light at each point of `surface`, with shadow rays (u (3, lights, k): the
    numbers to use, else drawn from rng).

    Returns (wi (3, j), li (3, j), point (j,)): the unoccluded samples that arrive on the side the surface
    is seen from, their radiance / pdf, and the index of their point. through(origins, directions, tmax,
    point), given: the share (3, j) of the light that gets through along the unoccluded shadow rays (rows)
    from the points `point` (the media on the way), by which li is multiplied.
    """
    k, lights = surface.points.shape[1], len(table)
    if k == 0 or lights == 0:
        return np.zeros((3, 0), np.float32), np.zeros((3, 0), np.float32), np.zeros(0, np.int64)
    n = k * lights
    if u is None:
        u = rng.random((3, lights, k), dtype=np.float32)
    u = np.ascontiguousarray(u, np.float32)
    wi, li = np.empty((3, n), np.float32), np.empty((3, n), np.float32)
    point = np.empty(n, np.int64)
    origins, directions, tmax = np.empty((n, 3), np.float32), np.empty((n, 3), np.float32), np.empty(n, np.float32)
    at = ShadingPoints(surface.prim, np.ascontiguousarray(surface.points, np.float32),
                       np.ascontiguousarray(surface.ng, np.float32), np.ascontiguousarray(surface.ns, np.float32))
    with timing.timed("shading"):
        count = samples(table.tables, geometry.tables, at, u, LightSamples(wi, li, point, origins, directions, tmax))
    free = np.flatnonzero(~geometry.occluded_rows(origins[:count], directions[:count], tmax[:count]))
    li = take_columns(li, free)
    if through is not None and len(free):
        li = li * through(origins[free], directions[free], tmax[free], point[free])
    return take_columns(wi, free), li, point[free]
