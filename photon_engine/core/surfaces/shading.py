"""Compiled surface work that photon paths and camera paths share: the shading frame at a hit, the
material's d / s / t seen from the incoming direction, Russian roulette with a direction from the chosen
lobe, and the offset of the next ray's origin.

The per-hit functions take and return scalars; the batch kernels below loop over a batch's hits with
them. They follow geometry.py (hit points kept inside the edges, two-sided normals, offsets scaled by
the coordinates' magnitude) and materials.py (the d / s / t model, Fresnel, GGX lobes, the reflection
normal of leaning shading normals), which state each rule and keep numpy forms of them for the
directions the rest of the core still draws in numpy.

The kernels take named records: the geometry's per-triangle tables (geometry.GeometryTables), the
material table (tables.MaterialTable, read by field name), the rays' hits (geometry.Hits), and the batch
records of tables.py that a bounce reads and writes; material_hit returns a tables.SurfaceHit. Random
numbers come in from the caller's stream (four per hit), so a batch's result depends on its seed alone;
a blend's choice of row and alpha's of a hole are hashes of the hit.
"""

import math

import numpy as np

from ..rays.geometry import OFFSET_SCALE, example_geometry_tables, example_hits
from ..rays.instances import (edges_at, instanced_frame, instanced_point, instanced_shading_normal, magnitude_at,
                              normal_at, split)
from ..kernels.jit import compiled
from ..kernels.vectors import dot as _dot, unit as _unit
from .materials import (COAT_ALPHAS, COAT_COSINES, LOBE_DIFFUSE, LOBE_NONE, LOBE_SPECULAR, LOBE_TRANSMISSION,
                        SMOOTH_ROUGHNESS)
from ..scene.records import TEXTURE_DIFFUSE, TEXTURE_SPECULAR, TEXTURE_TRANSMISSION
from .tables import (UV_ALPHA, UV_COLOUR, UV_EMISSION, UV_MIX, UV_NORMAL, UV_ROUGHNESS, GatherRays,
                     IrradianceQueries, PhotonRays, SpecularRays, StoredPhotons, SurfaceHit, Surfaces,
                     example_material_table)
from .texels import sample
from ..scene.textures import PROGRAM
from . import programs
from .programs import RAY_CAMERA, RAY_DIFFUSE, RAY_SHADOW

SMOOTH_ALPHA = SMOOTH_ROUGHNESS ** 2
# How far above the face (the cosine to the geometric normal) a normal map's normal is kept at least.
NORMAL_MAP_LIFT = 0.01
INV_PI = 1.0 / math.pi
# Specular surfaces a camera path's gather ray passes through before it reads the map (the camera pass's
# final gathering, and the importance's gather paths that follow it).
GATHER_SPECULAR_DEPTH = 4


# --- vectors ---------------------------------------------------------------------------

@compiled(inline="always")
def basis(nx, ny, nz):
    """Tangents (t, b) with (t, b, n) right-handed for a unit n (Duff et al. 2017), as sampling.orthonormal_basis."""
    sign = 1.0 if nz >= 0.0 else -1.0
    a = -1.0 / (sign + nz)
    b = nx * ny * a
    return (1.0 + sign * nx * nx * a, sign * b, -sign * nx), (b, sign + ny * ny * a, -ny)


@compiled(inline="always")
def to_world(lx, ly, lz, nx, ny, nz):
    """A direction given in the frame around unit n (z along n) in world space."""
    t, b = basis(nx, ny, nz)
    return (lx * t[0] + ly * b[0] + lz * nx, lx * t[1] + ly * b[1] + lz * ny, lx * t[2] + ly * b[2] + lz * nz)


@compiled(inline="always")
def cosine_direction(u1, u2, nx, ny, nz):
    """A cosine-distributed direction around unit n (pdf cos / pi), by the polar map of sampling.cosine_hemisphere."""
    r = math.sqrt(u1)
    phi = 2.0 * math.pi * u2
    x, y = r * math.cos(phi), r * math.sin(phi)
    return to_world(x, y, math.sqrt(max(0.0, 1.0 - x * x - y * y)), nx, ny, nz)


# --- the surface at a hit ------------------------------------------------------------------

@compiled(inline="always")
def hit_point(g, prim, u, v):
    """The point of triangle prim at barycentrics u, v (weights of corners 1 and 2), kept inside the
    triangle's edges by its margins (Geometry.hit_points)."""
    if prim >= g.v0.shape[1]:
        return instanced_point(g, prim, u, v)
    return _world_point(g, prim, u, v)


@compiled(inline="always")
def _world_point(g, prim, u, v):
    v0, e1, e2, margin = g.v0, g.e1, g.e2, g.edge_margin
    b1 = max(u, margin[1, prim])
    b2 = max(v, margin[2, prim])
    b0 = max(1.0 - u - v, margin[0, prim])
    scale = 1.0 / (b0 + b1 + b2)
    b1 *= scale
    b2 *= scale
    return (v0[0, prim] + b1 * e1[0, prim] + b2 * e2[0, prim], v0[1, prim] + b1 * e1[1, prim] + b2 * e2[1, prim],
            v0[2, prim] + b1 * e1[2, prim] + b2 * e2[2, prim])


@compiled(inline="always")
def surface_at(g, prim, u, v, dx, dy, dz):
    """The hit point, geometric and shading normals on the side the ray (along d) came from, and whether it
    met the triangle's front: (px, py, pz, gx, gy, gz, sx, sy, sz, front), as Geometry.surface."""
    normals, corner_normals = g.normals, g.corner_normals
    px, py, pz = hit_point(g, prim, u, v)
    if prim < normals.shape[1]:
        gx, gy, gz = normals[0, prim], normals[1, prim], normals[2, prim]
        w = 1.0 - u - v
        sx = w * corner_normals[0, 0, prim] + u * corner_normals[1, 0, prim] + v * corner_normals[2, 0, prim]
        sy = w * corner_normals[0, 1, prim] + u * corner_normals[1, 1, prim] + v * corner_normals[2, 1, prim]
        sz = w * corner_normals[0, 2, prim] + u * corner_normals[1, 2, prim] + v * corner_normals[2, 2, prim]
    else:
        n = instanced_frame(g, prim)[3]
        gx, gy, gz = np.float32(n[0]), np.float32(n[1]), np.float32(n[2])
        sx, sy, sz = instanced_shading_normal(g, prim, u, v)
    front = _dot(gx, gy, gz, dx, dy, dz) < 0.0
    if not front:
        gx, gy, gz = -gx, -gy, -gz
    length = math.sqrt(sx * sx + sy * sy + sz * sz)
    if length > 1e-6:
        s = (-1.0 if _dot(sx, sy, sz, gx, gy, gz) < 0.0 else 1.0) / length
        sx, sy, sz = sx * s, sy * s, sz * s
    else:
        sx, sy, sz = gx, gy, gz
    return px, py, pz, gx, gy, gz, sx, sy, sz, front


@compiled(inline="always")
def offset_origin(g, prim, px, py, pz, tx, ty, tz):
    """A ray origin just off triangle prim at p, on the side of direction t (Geometry.offset_origins)."""
    normals, magnitude = g.normals, g.magnitude
    if prim < normals.shape[1]:
        nx, ny, nz = normals[0, prim], normals[1, prim], normals[2, prim]
        m = max(magnitude[prim], max(abs(px), max(abs(py), abs(pz))))
    else:
        _, _, _, n, mag, _ = instanced_frame(g, prim)
        nx, ny, nz = np.float32(n[0]), np.float32(n[1]), np.float32(n[2])
        m = max(np.float32(mag), max(abs(px), max(abs(py), abs(pz))))
    step = (OFFSET_SCALE if _dot(nx, ny, nz, tx, ty, tz) >= 0.0 else -OFFSET_SCALE) * m
    return px + nx * step, py + ny * step, pz + nz * step


# --- materials ----------------------------------------------------------------------------

@compiled(inline="always")
def fresnel(cos_i, eta):
    """Unpolarised dielectric Fresnel reflectance (materials.fresnel_dielectric); 1 beyond the critical angle."""
    cos_i = min(max(cos_i, 0.0), 1.0)
    sin2_t = (1.0 - cos_i * cos_i) / (eta * eta)
    if sin2_t >= 1.0:
        return 1.0
    cos_t = math.sqrt(max(0.0, 1.0 - sin2_t))
    rs = (cos_i - eta * cos_t) / max(cos_i + eta * cos_t, 1e-30)
    rp = (eta * cos_i - cos_t) / max(eta * cos_i + cos_t, 1e-30)
    return 0.5 * (rs * rs + rp * rp)


@compiled(inline="always")
def coat_share(tables, m, cos_o, alpha, which):
    """Entry `which` of material m's coat table (materials.coat_table: 0 the albedo E, 1 the Fresnel share F)
    at cos(theta_o) and GGX alpha, bilinear."""
    x = min(max(cos_o, 0.0), 1.0) * (COAT_COSINES - 1)
    y = min(max(alpha, 0.0), 1.0) * (COAT_ALPHAS - 1)
    i = min(int(x), COAT_COSINES - 2)
    j = min(int(y), COAT_ALPHAS - 2)
    fx, fy = x - i, y - j
    return ((1.0 - fx) * (1.0 - fy) * tables[m, which, i, j] + fx * (1.0 - fy) * tables[m, which, i + 1, j]
            + (1.0 - fx) * fy * tables[m, which, i, j + 1] + fx * fy * tables[m, which, i + 1, j + 1])


@compiled(inline="always")
def multiscatter_share(tables, m, cos_o, alpha):
    """1 - E of a GGX lobe of unit reflectance at cos(theta_o) and alpha (E: the coat tables' entry 2,
    materials.ggx_albedo), what its single scattering loses: a lobe of colour s reflects 1 / (1 - s (1 - E))
    times its single scattering (materials.multiscatter_gain)."""
    return min(max(1.0 - coat_share(tables, m, cos_o, alpha, 2), 0.0), 0.999)


@compiled(inline="always")
def coated(mt, m, cos_o, rough, d, s, t):
    """d, s of material m under its coat, seen at cos(theta_o) with specular roughness `rough`
    (materials.coefficients: the base keeps 1 - E of the light, the coat's lobe takes the Fresnel share F,
    and d + s + t stays within 1)."""
    c = mt.material[m].coat
    if c > 0.0:
        alpha = rough * rough
        e = coat_share(mt.coats, m, cos_o, alpha, 0)
        f = coat_share(mt.coats, m, cos_o, alpha, 1)
        s = (s[0] + c * f, s[1] + c * f, s[2] + c * f)
        d = (min(d[0] * (1.0 - e), max(1.0 - s[0] - t[0], 0.0)), min(d[1] * (1.0 - e), max(1.0 - s[1] - t[1], 0.0)),
             min(d[2] * (1.0 - e), max(1.0 - s[2] - t[2], 0.0)))
    return d, s


@compiled(inline="always")
def _g1(cos_theta, alpha):
    """Smith's masking for GGX (materials.ggx_g1)."""
    cos2 = min(max(cos_theta * cos_theta, 1e-12), 1.0)
    tan2 = (1.0 - cos2) / cos2
    return 1.0 / (1.0 + 0.5 * (math.sqrt(1.0 + alpha * alpha * tan2) - 1.0))


@compiled(inline="always")
def _g2(cos_o, cos_i, alpha):
    """Smith's height-correlated masking and shadowing for GGX, 1 / (1 + Lambda_o + Lambda_i)
    (materials.ggx_g2), as Cycles has it."""
    return 1.0 / (1.0 / _g1(cos_o, alpha) + 1.0 / _g1(cos_i, alpha) - 1.0)


@compiled(inline="always")
def _visible_normal(wx, wy, wz, alpha, u1, u2):
    """A GGX microfacet normal in the local frame, drawn from the normals wo sees (Heitz 2018)."""
    vx, vy, vz = _unit(alpha * wx, alpha * wy, wz)
    lensq = vx * vx + vy * vy
    if lensq > 0.0:
        inv = 1.0 / math.sqrt(lensq)
        t1x, t1y, t1z = -vy * inv, vx * inv, 0.0
    else:
        t1x, t1y, t1z = 1.0, 0.0, 0.0
    t2x, t2y, t2z = vy * t1z - vz * t1y, vz * t1x - vx * t1z, vx * t1y - vy * t1x
    r = math.sqrt(u1)
    phi = 2.0 * math.pi * u2
    p1, p2 = r * math.cos(phi), r * math.sin(phi)
    s = 0.5 * (1.0 + vz)
    p2 = (1.0 - s) * math.sqrt(max(0.0, 1.0 - p1 * p1)) + s * p2
    p3 = math.sqrt(max(0.0, 1.0 - p1 * p1 - p2 * p2))
    nx = p1 * t1x + p2 * t2x + p3 * vx
    ny = p1 * t1y + p2 * t2y + p3 * vy
    nz = p1 * t1z + p2 * t2z + p3 * vz
    return _unit(alpha * nx, alpha * ny, max(nz, 1e-7))


@compiled(inline="always")
def _microfacet(wox, woy, woz, nx, ny, nz, alpha, u1, u2):
    """A visible GGX microfacet normal around n for wo, in world space."""
    t, b = basis(nx, ny, nz)
    lx, ly, lz = _visible_normal(_dot(wox, woy, woz, t[0], t[1], t[2]), _dot(wox, woy, woz, b[0], b[1], b[2]),
                                 _dot(wox, woy, woz, nx, ny, nz), alpha, u1, u2)
    return (lx * t[0] + ly * b[0] + lz * nx, lx * t[1] + ly * b[1] + lz * ny, lx * t[2] + ly * b[2] + lz * nz)


@compiled(inline="always")
def _reflect(wox, woy, woz, nx, ny, nz):
    c = 2.0 * _dot(wox, woy, woz, nx, ny, nz)
    return c * nx - wox, c * ny - woy, c * nz - woz


@compiled(inline="always")
def reflection_normal(gx, gy, gz, wox, woy, woz, nx, ny, nz):
    """The shading normal a camera path reflects about: n, raised towards g just far enough that the mirror
    of wo rises min(0.9 cos_g, 0.01) above the face (materials.valid_reflection_normal states the rule)."""
    cos_g = _dot(wox, woy, woz, gx, gy, gz)
    rx, ry, rz = _reflect(wox, woy, woz, nx, ny, nz)
    threshold = min(0.9 * cos_g, 0.01)
    if _dot(rx, ry, rz, gx, gy, gz) >= threshold:
        return nx, ny, nz
    c = _dot(nx, ny, nz, gx, gy, gz)
    tx, ty, tz = nx - c * gx, ny - c * gy, nz - c * gz
    length = math.sqrt(tx * tx + ty * ty + tz * tz)
    if length <= 1e-7:
        return gx, gy, gz
    tx, ty, tz = tx / length, ty / length, tz / length
    wx = _dot(wox, woy, woz, tx, ty, tz)
    wz = max(cos_g, 0.0)
    a = math.sqrt(wx * wx + wz * wz)
    phi = 0.5 * (math.atan2(wx, wz) + math.acos(min(max(threshold / max(a, 1e-30), -1.0), 1.0)))
    sp, cp = math.sin(phi), math.cos(phi)
    return _unit(sp * tx + cp * gx, sp * ty + cp * gy, sp * tz + cp * gz)


@compiled(inline="always")
def _photon_reflection_weight(wox, woy, woz, wix, wiy, wiz, gx, gy, gz, nx, ny, nz):
    """The factor a photon's power takes on a reflection about a shading normal (materials.photon_reflection_weight)."""
    cos_og = _dot(wox, woy, woz, gx, gy, gz)
    cos_ig = _dot(wix, wiy, wiz, gx, gy, gz)
    cos_os = abs(_dot(wox, woy, woz, nx, ny, nz))
    cos_is = abs(_dot(wix, wiy, wiz, nx, ny, nz))
    if cos_ig > 0.0 and cos_og > 0.0 and cos_og >= min(0.9 * cos_ig, 0.01) and cos_is > 0.0:
        return cos_os * cos_ig / (cos_og * cos_is)
    return 0.0


@compiled(inline="always")
def ggx_reflection(wox, woy, woz, wix, wiy, wiz, nx, ny, nz, alpha):
    """f cos(theta_i) of a GGX reflection lobe of unit reflectance (materials.ggx_reflection)."""
    cos_o = _dot(wox, woy, woz, nx, ny, nz)
    cos_i = _dot(wix, wiy, wiz, nx, ny, nz)
    if cos_o <= 0.0 or cos_i <= 0.0:
        return 0.0
    hx, hy, hz = _unit(wox + wix, woy + wiy, woz + wiz)
    cos_m = _dot(hx, hy, hz, nx, ny, nz)
    if cos_m <= 0.0:
        return 0.0
    a2 = alpha * alpha
    denom = cos_m * cos_m * (a2 - 1.0) + 1.0
    d = a2 / (math.pi * denom * denom)
    return d * _g2(cos_o, cos_i, alpha) / (4.0 * max(cos_o, 1e-7))


@compiled(inline="always")
def scatter_at(mt, m, roughness, lobes, wo, ns, ng, entering, power, u, photons):
    """Russian roulette over lobes (d, s, t) weighted by the power's colour, and a direction from the chosen
    lobe (materials.scatter). wo, ns, ng are 3-tuples on wo's side; power the photon's power (or a camera
    path's throughput), u four numbers. Returns (lobe, (dx, dy, dz), (w0, w1, w2)): the weight multiplies
    the power; LOBE_NONE ends the path. Photons reflect about ns and take the photon reflection weight;
    camera paths reflect about reflection_normal and never into the face."""
    (d, s, t), (u0, u1, u2, u3) = lobes, u
    total = power[0] + power[1] + power[2]
    inv = 1.0 / total if total > 0.0 else 0.0
    pd = (d[0] * power[0] + d[1] * power[1] + d[2] * power[2]) * inv
    ps = (s[0] * power[0] + s[1] * power[1] + s[2] * power[2]) * inv
    pt = (t[0] * power[0] + t[1] * power[1] + t[2] * power[2]) * inv
    (wox, woy, woz), (nx, ny, nz), (gx, gy, gz) = wo, ns, ng
    cos_o = _dot(wox, woy, woz, nx, ny, nz)
    nothing = (LOBE_NONE, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    if u0 < pd:
        dx, dy, dz = cosine_direction(u1, u2, nx, ny, nz)
        w = (d[0] / pd, d[1] / pd, d[2] / pd)
        return LOBE_DIFFUSE, (dx, dy, dz), w
    alpha = roughness * roughness
    if u0 < pd + ps:
        if not photons:
            nx, ny, nz = reflection_normal(gx, gy, gz, wox, woy, woz, nx, ny, nz)
        if alpha < SMOOTH_ALPHA:
            dx, dy, dz = _reflect(wox, woy, woz, nx, ny, nz)
            gain = 1.0
        else:
            mx, my, mz = _microfacet(wox, woy, woz, nx, ny, nz, alpha, u1, u2)
            dx, dy, dz = _reflect(wox, woy, woz, mx, my, mz)
            cos_i = _dot(dx, dy, dz, nx, ny, nz)
            # f cos / pdf of visible normals: G2 / G1(o)
            cos_on = _dot(wox, woy, woz, nx, ny, nz)
            gain = _g2(cos_on, cos_i, alpha) / _g1(cos_on, alpha) if cos_i > 0.0 else 0.0
        if photons:
            gain *= _photon_reflection_weight(wox, woy, woz, dx, dy, dz, gx, gy, gz, nx, ny, nz)
        elif _dot(dx, dy, dz, gx, gy, gz) <= 0.0:
            gain = 0.0
        w = (s[0] / ps * gain, s[1] / ps * gain, s[2] / ps * gain)
        if alpha >= SMOOTH_ALPHA and mt.material[m].multiscatter != 0.0:
            # the light the lobe's single scattering loses, returned (materials.multiscatter_gain)
            k = multiscatter_share(mt.coats, m, cos_o, alpha)
            w = (w[0] / (1.0 - s[0] * k), w[1] / (1.0 - s[1] * k), w[2] / (1.0 - s[2] * k))
    elif u0 < pd + ps + pt:
        ior = mt.material[m].ior
        eta = ior if entering else 1.0 / ior
        smooth = alpha < SMOOTH_ALPHA
        if smooth:
            mx, my, mz = nx, ny, nz
        else:
            mx, my, mz = _microfacet(wox, woy, woz, nx, ny, nz, alpha, u1, u2)
        cos_om = max(_dot(wox, woy, woz, mx, my, mz), 0.0)
        through = u3 >= fresnel(cos_om, eta)
        if through:
            sin2_t = (1.0 - cos_om * cos_om) / (eta * eta)
            through = sin2_t < 1.0
        if through:
            cos_t = math.sqrt(max(0.0, 1.0 - sin2_t))
            c = cos_om / eta - cos_t
            dx, dy, dz = _unit(-wox / eta + c * mx, -woy / eta + c * my, -woz / eta + c * mz)
        else:
            dx, dy, dz = _reflect(wox, woy, woz, mx, my, mz)
        cos_i = _dot(dx, dy, dz, nx, ny, nz)
        ok = cos_i < 0.0 if through else cos_i > 0.0
        gain = 0.0
        if ok:
            if smooth:
                gain = 1.0
            else:
                cos_on = abs(_dot(wox, woy, woz, nx, ny, nz))
                gain = _g2(cos_on, abs(cos_i), alpha) / _g1(cos_on, alpha)
        w = (t[0] / pt * gain, t[1] / pt * gain, t[2] / pt * gain)
    else:
        return nothing
    if not (math.isfinite(w[0]) and math.isfinite(w[1]) and math.isfinite(w[2])):
        return nothing
    if max(w[0], max(w[1], w[2])) <= 0.0:
        return nothing
    lobe = LOBE_SPECULAR if u0 < pd + ps else LOBE_TRANSMISSION
    return lobe, (dx, dy, dz), w


@compiled(inline="always")
def material_hit(g, mt, material_index, prim, u, v, dx, dy, dz, ray):
    """surface_at a ray's hit on triangle prim, with the material that shades it (the triangle's, or its
    blend's other row), its d, s, t seen from the ray and its specular roughness there: a SurfaceHit. `ray`
    is the kind of ray (programs.RAY_*), which shader programs may read."""
    px, py, pz, gx, gy, gz, sx, sy, sz, front = surface_at(g, prim, u, v, dx, dy, dz)
    m = material_index[split(prim, material_index.shape[0])[1]]
    # All texture work is one call out of line behind one branch: more branches or calls here (this
    # function is inlined into every batch kernel) made every hit's shading about twice as slow, textured
    # or not.
    row = mt.material[m]
    if row.reads_textures:
        m, (sx, sy, sz), cd, cs, ct, rough = textured_hit(g, mt, m, prim, u, v, (gx, gy, gz), (sx, sy, sz), front,
                                                          (px, py, pz), (-dx, -dy, -dz), ray)
    else:
        cd, cs, ct = _colours(row)
        rough = row.roughness
    # the coat over what the texture coloured: a dielectric's reflection takes no base colour
    cd, cs = coated(mt, m, -_dot(dx, dy, dz, sx, sy, sz), rough, cd, cs, ct)
    return SurfaceHit((px, py, pz), (gx, gy, gz), (sx, sy, sz), front, m, cd, cs, ct, rough)


@compiled(inline="always")
def _colours(row):
    """A material row's d, s, t as 3-tuples."""
    d, s, t = row.diffuse, row.specular, row.transmission
    return (d[0], d[1], d[2]), (s[0], s[1], s[2]), (t[0], t[1], t[2])


@compiled(inline="always")
def hit_hash(prim, u, v, salt):
    """A number in [0, 1) that a hit's triangle and barycentrics give, uniform and uncorrelated from hit
    to hit (a 64-bit mix of their bits) and between salts, which picks a blend's row or a hole of alpha:
    no stream's numbers are spent on it, and every ray that meets the point makes the same choice."""
    x = ((np.uint64(prim) * _GOLDEN) ^ (np.uint64(int(u * 16777216.0)) << np.uint64(24))
         ^ np.uint64(int(v * 16777216.0)) ^ salt)
    x = (x ^ (x >> np.uint64(30))) * _MIX1
    x = (x ^ (x >> np.uint64(27))) * _MIX2
    x = x ^ (x >> np.uint64(31))
    return np.float64(x >> np.uint64(11)) * (1.0 / 9007199254740992.0)


_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_BLEND = np.uint64(0x5851F42D4C957F2D)
_ALPHA = np.uint64(0x14057B7EF767814F)


def _textures_examples(*out):
    g, mt, index, hits = _hit_examples()
    return [(g, mt, index, hits.prim, hits.u, hits.v) + out]


@compiled(inline="always")
def program_hit(g, mt, prim, u, v, dx, dy, dz, ray):
    """The HitContext a program sees at barycentrics u, v of triangle prim, met along direction d."""
    px, py, pz, gx, gy, gz, sx, sy, sz, front = surface_at(g, prim, u, v, dx, dy, dz)
    return programs.hit_context(prim, u, v, (px, py, pz), (gx, gy, gz), (sx, sy, sz), (-dx, -dy, -dz), front, ray)


@compiled(examples=lambda: _textures_examples(np.zeros((3, 1), np.float32), np.zeros(1, np.int64),
                                              np.zeros((3, 1), np.float32)))
def emission_factors(g, mt, material, prim, u, v, d, rays, out):
    """out (3, k) = the colour of each hit's material's emission texture (1 without one) at barycentrics
    u, v of triangles prim (k,), met along directions d (3, k) by rays of kinds rays (k,) (programs.RAY_*
    + 8 x the bounces before): what multiplies the material's emission there (a shader program's as it
    computes it, negative too, as Cycles shows it)."""
    for i in range(prim.shape[0]):
        m = material[i]
        image = mt.material[m].emission_texture
        if image >= 0 and mt.info[image, 5] == PROGRAM:
            hit = program_hit(g, mt, prim[i], u[i], v[i], d[0, i], d[1, i], d[2, i], rays[i])
            r, gr, b = programs.run(mt, mt.info[image, 0], hit)
            out[0, i], out[1, i], out[2, i] = r, gr, b
        elif image >= 0:
            r, gr, b = texture_sample(mt, m, image, UV_EMISSION, prim[i], u[i], v[i])
            out[0, i], out[1, i], out[2, i] = r, gr, b
        else:
            out[0, i], out[1, i], out[2, i] = 1.0, 1.0, 1.0


@compiled(examples=lambda: _textures_examples(np.empty(1, bool)))
def passes_through(g, mt, material_index, prim, u, v, through):
    """through[i] = whether a ray that met triangle prim[i] at barycentrics u[i], v[i] goes straight on:
    the material's alpha (times its alpha texture's luminance there, or its shader program's) is the chance
    the point is opaque (a program sees the point as from its front, along its normal: the ray's own
    direction is not known here)."""
    for i in range(prim.shape[0]):
        m = material_index[split(prim[i], material_index.shape[0])[1]]
        alpha = mt.material[m].alpha
        image = mt.material[m].alpha_texture
        if image >= 0 and alpha > 0.0:
            if mt.info[image, 5] == PROGRAM:
                p = prim[i]
                nx, ny, nz = normal_at(g, p)
                hit = program_hit(g, mt, p, u[i], v[i], -nx, -ny, -nz, RAY_SHADOW)
                r, gr, b = programs.run(mt, mt.info[image, 0], hit)
            else:
                r, gr, b = texture_sample(mt, m, image, UV_ALPHA, prim[i], u[i], v[i])
            alpha *= min(max(0.2126 * r + 0.7152 * gr + 0.0722 * b, 0.0), 1.0)
        through[i] = hit_hash(prim[i], u[i], v[i], _ALPHA) >= alpha


@compiled()
def textured_hit(g, mt, m, prim, u, v, ng, ns, front, p, wo, ray):
    """material_hit's reading of textures at barycentrics u, v of triangle prim on material m: the row a
    blend picks (its other row with probability the blend texture's luminance), its shading normal (normal
    or bump map), roughness (a texture's luminance) and d, s, t (coloured by its texture where the row
    says), before the coat: (material, shading normal, d, s, t, roughness); ng, ns the normals on the side
    the ray came from, p the point, wo the direction back along the ray, ray its kind (for programs)."""
    hit = programs.hit_context(prim, u, v, p, ng, ns, wo, front, ray)
    other = mt.material[m].mix_with
    if other >= 0:
        r, gr, b = slot_colour(mt, m, mt.material[m].mix_texture, UV_MIX, hit)
        if hit_hash(prim, u, v, _BLEND) < 0.2126 * r + 0.7152 * gr + 0.0722 * b:
            m = other
    row = mt.material[m]
    # the material's own program, where its slots' programs share nodes: computed once for all three
    shared = row.program >= 0 and mt.info[row.program, 5] == PROGRAM
    o = programs.run_all(mt, mt.info[row.program, 0], hit) if shared else _NO_OUTPUTS
    if row.normal_texture >= 0:
        if mt.info[row.normal_texture, 5] == PROGRAM:
            ns = program_bumped(g, mt, m, hit, shared, _luminance((o[6], o[7], o[8])))
        else:
            ns = normal_mapped(g, mt, m, prim, u, v, ng, ns, front)
    rough = row.roughness
    if row.roughness_texture >= 0:
        if shared and mt.info[row.roughness_texture, 5] == PROGRAM:
            r, gr, b = _clamped(o[3], o[4], o[5])
        else:
            r, gr, b = slot_colour(mt, m, row.roughness_texture, UV_ROUGHNESS, hit)
        # a colour read as a number, as Blender converts it: its luminance
        rough = np.float32(min(max(0.2126 * r + 0.7152 * gr + 0.0722 * b, 0.0), 1.0))
    cd, cs, ct = _colours(row)
    image = row.texture
    if image >= 0:
        if shared and mt.info[image, 5] == PROGRAM:
            r, gr, b = _clamped(o[0], o[1], o[2])
        else:
            r, gr, b = slot_colour(mt, m, image, UV_COLOUR, hit)
        r, gr, b = np.float32(r), np.float32(gr), np.float32(b)
        use = row.texture_use
        if use & TEXTURE_DIFFUSE:
            cd = (cd[0] * r, cd[1] * gr, cd[2] * b)
        if use & TEXTURE_SPECULAR:
            cs = (cs[0] * r, cs[1] * gr, cs[2] * b)
        if use & TEXTURE_TRANSMISSION:
            ct = (ct[0] * r, ct[1] * gr, ct[2] * b)
    return m, ns, cd, cs, ct, rough


_NO_OUTPUTS = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@compiled(inline="always")
def _clamped(r, g, b):
    """A colour kept within [0, 1], as a reflectance, a weight or a roughness must be."""
    return min(max(r, 0.0), 1.0), min(max(g, 0.0), 1.0), min(max(b, 0.0), 1.0)


# How far apart (times the coordinates' magnitude at the triangle) a program's height is taken for its
# gradient: small against any pixel's footprint, large against float32's grid.
BUMP_STEP = 1e-4


@compiled()
def _stepped(g, hit, dx, dy, dz):
    """The hit moved by (dx, dy, dz) along the surface, its barycentrics with it (the step's part in the
    triangle's plane, by least squares on the two edges), so that what the height reads at the corners (UV
    maps, attributes) moves as its point does, as Cycles moves them by their derivatives for a bump."""
    prim, u, v, p, ng, ns, wo, front, ray = hit
    (ax, ay, az), (bx, by, bz) = edges_at(g, prim)
    aa, ab, bb = _dot(ax, ay, az, ax, ay, az), _dot(ax, ay, az, bx, by, bz), _dot(bx, by, bz, bx, by, bz)
    pa, pb = _dot(ax, ay, az, dx, dy, dz), _dot(bx, by, bz, dx, dy, dz)
    det = aa * bb - ab * ab
    du = dv = 0.0
    if det > 1e-12 * aa * bb:
        du, dv = (bb * pa - ab * pb) / det, (aa * pb - ab * pa) / det
    return programs.hit_context(prim, u + du, v + dv, (p[0] + dx, p[1] + dy, p[2] + dz), ng, ns, wo, front, ray)


@compiled()
def program_bumped(g, mt, m, hit, known, height):
    """The shading normal material m's bump gives where its height is a shader program (Blender's Bump
    node): the height's gradient along the surface from its values a small step along two tangents, and
    the normal tilted to n - distance grad h, blended in by the strength and kept a little above the face
    (Cycles takes the steps along the pixel's footprint; for a height smooth at that scale the two agree).
    `known`: the height at the hit is `height` already (the material's program computed it)."""
    prim, u, v, p, ng, ns, wo, front, ray = hit
    start = mt.info[mt.material[m].normal_texture, 0]
    sx, sy, sz = ns
    t, b = basis(sx, sy, sz)
    step = BUMP_STEP * max(magnitude_at(g, prim), 1e-6)
    h0 = height if known else _luminance(programs.run(mt, start, hit))
    ht = _luminance(programs.run(mt, start, _stepped(g, hit, step * t[0], step * t[1], step * t[2])))
    hb = _luminance(programs.run(mt, start, _stepped(g, hit, step * b[0], step * b[1], step * b[2])))
    dt, db = (ht - h0) / step, (hb - h0) / step
    distance = mt.material[m].bump_distance
    ox, oy, oz = _unit(sx - distance * (dt * t[0] + db * b[0]), sy - distance * (dt * t[1] + db * b[1]),
                       sz - distance * (dt * t[2] + db * b[2]))
    strength = mt.material[m].normal_strength
    if strength != 1.0:
        ox, oy, oz = _unit(sx + strength * (ox - sx), sy + strength * (oy - sy), sz + strength * (oz - sz))
    if ox == 0.0 and oy == 0.0 and oz == 0.0 or not (math.isfinite(ox) and math.isfinite(oy) and math.isfinite(oz)):
        return np.float32(sx), np.float32(sy), np.float32(sz)
    return _lifted(ox, oy, oz, ng[0], ng[1], ng[2])


@compiled(inline="always")
def _luminance(c):
    """A colour read as a number, as Blender converts one."""
    return 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]


@compiled()
def normal_mapped(g, mt, m, prim, u, v, ng, ns, front):
    """The shading normal (on the side of g, the side the ray came from) that material m's tangent-space
    normal map gives at barycentrics u, v of triangle prim: the texel c as 2 c - 1 along the tangent and
    bitangent that follow the UVs' u and v across the triangle and the interpolated normal, blended with it
    by the map's strength, and kept at least a little above the face."""
    if mt.material[m].bump_distance != 0.0:
        return bump_mapped(g, mt, m, prim, u, v, ng, ns)     # a height map instead
    gx, gy, gz = ng
    sx, sy, sz = ns
    uv = mt.uv
    (e1x, e1y, e1z), (e2x, e2y, e2z) = edges_at(g, prim)
    t = programs.triangle(mt, prim)
    # the normal as the face's front sees it: the map's z points out of the front
    flip = 1.0 if front else -1.0
    nx, ny, nz = sx * flip, sy * flip, sz * flip
    du1, dv1 = uv[t, 1, 0] - uv[t, 0, 0], uv[t, 1, 1] - uv[t, 0, 1]
    du2, dv2 = uv[t, 2, 0] - uv[t, 0, 0], uv[t, 2, 1] - uv[t, 0, 1]
    det = du1 * dv2 - du2 * dv1
    if det == 0.0 or not math.isfinite(det):
        return sx, sy, sz                  # UVs that do not span the triangle give no tangent frame
    inv = 1.0 / det
    tx = (e1x * dv2 - e2x * dv1) * inv
    ty = (e1y * dv2 - e2y * dv1) * inv
    tz = (e1z * dv2 - e2z * dv1) * inv
    bx = (e2x * du1 - e1x * du2) * inv
    by = (e2y * du1 - e1y * du2) * inv
    bz = (e2z * du1 - e1z * du2) * inv
    # the tangent made perpendicular to the normal, the bitangent across both with the UVs' handedness
    c = _dot(tx, ty, tz, nx, ny, nz)
    tx, ty, tz = _unit(tx - c * nx, ty - c * ny, tz - c * nz)
    cx, cy, cz = ny * tz - nz * ty, nz * tx - nx * tz, nx * ty - ny * tx
    sign = 1.0 if _dot(cx, cy, cz, bx, by, bz) >= 0.0 else -1.0
    cx, cy, cz = cx * sign, cy * sign, cz * sign
    r, gr, b = texture_sample(mt, m, mt.material[m].normal_texture, UV_NORMAL, prim, u, v)
    mx, my, mz = 2.0 * r - 1.0, 2.0 * gr - 1.0, 2.0 * b - 1.0
    ox, oy, oz = _unit(mx * tx + my * cx + mz * nx, mx * ty + my * cy + mz * ny, mx * tz + my * cz + mz * nz)
    strength = mt.material[m].normal_strength
    if strength != 1.0:
        ox, oy, oz = _unit(nx + strength * (ox - nx), ny + strength * (oy - ny), nz + strength * (oz - nz))
    ox, oy, oz = ox * flip, oy * flip, oz * flip
    if ox == 0.0 and oy == 0.0 and oz == 0.0:
        return sx, sy, sz
    # above the face on the ray's side (g), as a bent normal must stay for light to reach it
    return _lifted(ox, oy, oz, gx, gy, gz)


@compiled()
def bump_mapped(g, mt, m, prim, u, v, ng, ns):
    """The shading normal that material m's bump map gives at barycentrics u, v of triangle prim, as
    Blender's Bump node makes it: the height h (the texture's luminance at its coordinates) has the surface
    gradient grad h, from the texture's derivative along s and t (central differences half a texel
    apart) and the gradients of s and t across the triangle, and the normal tilts to n - distance grad h,
    blended in by the strength, kept a little above the face (on g's side, the side the ray came from)."""
    gx, gy, gz = ng
    sx, sy, sz = ns
    uv, uv_map = mt.uv, mt.material[m].uv_maps[UV_NORMAL]
    info, texels, bytes_ = mt.info, mt.texels, mt.bytes
    image = mt.material[m].normal_texture
    (ax, ay, az), (bx, by, bz) = edges_at(g, prim)
    prim = programs.triangle(mt, prim)
    # the texture coordinates at the corners, then their gradients on the triangle: grad s . e1 = ds1, ...
    s0 = uv_map[0] * uv[prim, 0, 0] + uv_map[1] * uv[prim, 0, 1] + uv_map[2]
    t0 = uv_map[3] * uv[prim, 0, 0] + uv_map[4] * uv[prim, 0, 1] + uv_map[5]
    s1 = uv_map[0] * uv[prim, 1, 0] + uv_map[1] * uv[prim, 1, 1] + uv_map[2]
    t1 = uv_map[3] * uv[prim, 1, 0] + uv_map[4] * uv[prim, 1, 1] + uv_map[5]
    s2 = uv_map[0] * uv[prim, 2, 0] + uv_map[1] * uv[prim, 2, 1] + uv_map[2]
    t2 = uv_map[3] * uv[prim, 2, 0] + uv_map[4] * uv[prim, 2, 1] + uv_map[5]
    aa, ab, bb = _dot(ax, ay, az, ax, ay, az), _dot(ax, ay, az, bx, by, bz), _dot(bx, by, bz, bx, by, bz)
    det = aa * bb - ab * ab
    if not det > 0.0:
        return sx, sy, sz
    ds1, ds2, dt1, dt2 = s1 - s0, s2 - s0, t1 - t0, t2 - t0
    ps, qs = (bb * ds1 - ab * ds2) / det, (aa * ds2 - ab * ds1) / det
    pt, qt = (bb * dt1 - ab * dt2) / det, (aa * dt2 - ab * dt1) / det
    w = 1.0 - u - v
    s = np.float64(w * s0 + u * s1 + v * s2)
    t = np.float64(w * t0 + u * t1 + v * t2)
    hs = 0.5 / max(info[image, 1], 1)
    ht = 0.5 / max(info[image, 2], 1)
    r, gr, b = sample(info, texels, bytes_, image, s + hs, t)
    right = 0.2126 * r + 0.7152 * gr + 0.0722 * b
    r, gr, b = sample(info, texels, bytes_, image, s - hs, t)
    left = 0.2126 * r + 0.7152 * gr + 0.0722 * b
    r, gr, b = sample(info, texels, bytes_, image, s, t + ht)
    up = 0.2126 * r + 0.7152 * gr + 0.0722 * b
    r, gr, b = sample(info, texels, bytes_, image, s, t - ht)
    down = 0.2126 * r + 0.7152 * gr + 0.0722 * b
    dh_ds = (right - left) / (2.0 * hs)
    dh_dt = (up - down) / (2.0 * ht)
    # grad h = dh/ds grad s + dh/dt grad t, grad s = ps e1 + qs e2 (and t alike)
    cs, ct = dh_ds * ps + dh_dt * pt, dh_ds * qs + dh_dt * qt
    hx, hy, hz = cs * ax + ct * bx, cs * ay + ct * by, cs * az + ct * bz
    # along the surface: the gradient's part across the shading normal
    along = _dot(hx, hy, hz, sx, sy, sz)
    hx, hy, hz = hx - along * sx, hy - along * sy, hz - along * sz
    distance = mt.material[m].bump_distance
    ox, oy, oz = _unit(sx - distance * hx, sy - distance * hy, sz - distance * hz)
    strength = mt.material[m].normal_strength
    if strength != 1.0:
        ox, oy, oz = _unit(sx + strength * (ox - sx), sy + strength * (oy - sy), sz + strength * (oz - sz))
    if ox == 0.0 and oy == 0.0 and oz == 0.0:
        return sx, sy, sz
    return _lifted(ox, oy, oz, gx, gy, gz)


@compiled(inline="always")
def _lifted(ox, oy, oz, gx, gy, gz):
    """A bent normal kept above the face on g's side, as it must stay for light to reach it."""
    lift = _dot(ox, oy, oz, gx, gy, gz)
    if lift < NORMAL_MAP_LIFT:
        ox, oy, oz = _unit(ox + (NORMAL_MAP_LIFT - lift) * gx, oy + (NORMAL_MAP_LIFT - lift) * gy,
                           oz + (NORMAL_MAP_LIFT - lift) * gz)
    return np.float32(ox), np.float32(oy), np.float32(oz)


@compiled()
def texture_sample(mt, m, image, which, prim, u, v):
    """The colour of texture `image` at barycentrics u, v of triangle prim, through material m's texture
    coordinate map `which` (UV_*)."""
    info, texels, bytes_, uv = mt.info, mt.texels, mt.bytes, mt.uv
    uv_map = mt.material[m].uv_maps[which]
    prim = programs.triangle(mt, prim)
    w = 1.0 - u - v
    a = w * uv[prim, 0, 0] + u * uv[prim, 1, 0] + v * uv[prim, 2, 0]
    b = w * uv[prim, 0, 1] + u * uv[prim, 1, 1] + v * uv[prim, 2, 1]
    s = uv_map[0] * a + uv_map[1] * b + uv_map[2]
    t = uv_map[3] * a + uv_map[4] * b + uv_map[5]
    return sample(info, texels, bytes_, image, np.float64(s), np.float64(t))


@compiled(inline="always")
def slot_colour(mt, m, image, which, hit):
    """The colour a material slot's texture gives at a hit (programs.hit_context): its image through the
    material's coordinate map `which` (UV_*), or its shader program's value, kept within [0, 1] as a
    reflectance, a weight or a roughness must be."""
    if mt.info[image, 5] == PROGRAM:
        r, g, b = programs.run(mt, mt.info[image, 0], hit)
        return _clamped(r, g, b)
    return texture_sample(mt, m, image, which, hit[0], hit[1], hit[2])


@compiled()
def texture_at(mt, m, image, prim, u, v):
    """The colour of material m's texture `image` at barycentrics u, v of triangle prim: the corners' UVs
    interpolated, through the material's mapping, looked up in the image."""
    r, g, b = texture_sample(mt, m, image, UV_COLOUR, prim, u, v)
    return np.float32(r), np.float32(g), np.float32(b)


# --- batch kernels ------------------------------------------------------------------------

def _hit_examples():
    """The arguments every batch kernel starts with: one triangle's tables, one material's, the triangle's
    material index and one ray's hit on it."""
    return example_geometry_tables(), example_material_table(), np.zeros(1, np.int32), example_hits()


def _columns(*dtypes):
    return tuple(np.zeros((3, 1), np.float32) if dtype is None else np.zeros(1, dtype) for dtype in dtypes)


def _photon_bounce_examples():
    rows = lambda: np.array([[0.0, 0.0, -1.0]], np.float32)
    photons = PhotonRays(rows(), rows(), np.ones((1, 3), np.float32), np.zeros(1, bool), np.zeros(1, np.int32))
    kept = StoredPhotons(*_columns(None, None, None, None, bool, np.int32))
    return [_hit_examples() + (photons, np.full((4, 1), 0.5, np.float32), True, False, False,
                               photons._replace(o=rows()), kept)]


@compiled(examples=_photon_bounce_examples)
def photon_bounce(g, mt, material_index, hits, photons, u, store, caustic, last, out, kept):
    """One bounce of a batch of photons (PhotonRays, rows) whose rays found hits (geometry.Hits; prim -1:
    none).

    A hit on a surface with a diffuse part stores the photon when `store` (its position, power, direction
    of travel, shading normal, whether some bounce was diffuse and its id, into the columns of kept,
    StoredPhotons); unless this is the `last` bounce, roulette then picks a lobe (u: four numbers per
    photon, (4, n)) and the photons that go on are written, in order, to the rows of out (PhotonRays), their
    origins just off the surface. A caustic path (`caustic`) ends at its first diffuse surface. Returns
    (photons going on, photons stored).
    """
    d, power = photons.d, photons.power
    alive = 0
    count = 0
    for i in range(hits.prim.shape[0]):
        prim = hits.prim[i]
        if prim < 0:
            continue
        dx, dy, dz = d[i, 0], d[i, 1], d[i, 2]
        h = material_hit(g, mt, material_index, prim, hits.u[i], hits.v[i], dx, dy, dz, RAY_DIFFUSE)
        p = (power[i, 0], power[i, 1], power[i, 2])
        if store and max(h.d[0], max(h.d[1], h.d[2])) > 0.0:
            kept.position[0, count], kept.position[1, count], kept.position[2, count] = h.p[0], h.p[1], h.p[2]
            kept.power[0, count], kept.power[1, count], kept.power[2, count] = p[0], p[1], p[2]
            kept.normal[0, count], kept.normal[1, count], kept.normal[2, count] = h.ns[0], h.ns[1], h.ns[2]
            kept.direction[0, count], kept.direction[1, count], kept.direction[2, count] = dx, dy, dz
            kept.bounced[count] = photons.bounced[i]
            kept.ids[count] = photons.ids[i]
            count += 1
        if last:
            continue
        lobe, w, weight = scatter_at(mt, h.material, h.roughness, (h.d, h.s, h.t), (-dx, -dy, -dz), h.ns, h.ng,
                                     h.front, p, (u[0, i], u[1, i], u[2, i], u[3, i]), True)
        if lobe == LOBE_NONE or (caustic and lobe == LOBE_DIFFUSE):
            continue
        ox, oy, oz = offset_origin(g, prim, h.p[0], h.p[1], h.p[2], w[0], w[1], w[2])
        out.o[alive, 0], out.o[alive, 1], out.o[alive, 2] = ox, oy, oz
        out.d[alive, 0], out.d[alive, 1], out.d[alive, 2] = w[0], w[1], w[2]
        out.power[alive, 0] = p[0] * weight[0]
        out.power[alive, 1] = p[1] * weight[1]
        out.power[alive, 2] = p[2] * weight[2]
        out.bounced[alive] = photons.bounced[i] or lobe == LOBE_DIFFUSE
        out.ids[alive] = photons.ids[i]
        alive += 1
    return alive, count


def _surfaces_examples():
    out = Surfaces(*_columns(None, None, None, bool, np.int32, None, None, None, np.float32))
    return [_hit_examples() + (np.array([[0.0], [0.0], [-1.0]], np.float32), np.zeros(1, np.int64),
                               np.zeros(1, np.int64), out)]


@compiled(examples=_surfaces_examples)
def surfaces(g, mt, material_index, hits, d, idx, rays, out):
    """The surface, the d / s / t and the roughness at the hits idx of rays with directions d (3, n) and
    kinds rays (n,) (programs.RAY_* + 8 x the bounces before: what shader programs' Light Path reads), into
    out's (3, k) and (k,) columns (Surfaces; the camera pass's shading at hits: Geometry.surface and
    materials.coefficients in one loop)."""
    for j in range(idx.shape[0]):
        i = idx[j]
        h = material_hit(g, mt, material_index, hits.prim[i], hits.u[i], hits.v[i], d[0, i], d[1, i], d[2, i],
                         rays[i])
        out.points[0, j], out.points[1, j], out.points[2, j] = h.p[0], h.p[1], h.p[2]
        out.ng[0, j], out.ng[1, j], out.ng[2, j] = h.ng[0], h.ng[1], h.ng[2]
        out.ns[0, j], out.ns[1, j], out.ns[2, j] = h.ns[0], h.ns[1], h.ns[2]
        for c in range(3):
            out.diffuse[c, j] = h.d[c]
            out.specular[c, j] = h.s[c]
            out.transmission[c, j] = h.t[c]
        out.front[j] = h.front
        out.material[j] = h.material
        out.roughness[j] = h.roughness


def _specular_examples():
    g, mt, _, hits = _hit_examples()
    at = _surfaces_examples()[0][-1]
    out = SpecularRays(np.empty(1, np.int64), np.empty(1, np.int8), *_columns(None, None, None))
    return [(g, mt, np.zeros(1, np.int64), hits.prim, at, np.zeros((3, 1), np.float32), np.ones((3, 1), np.float32),
             np.full((4, 1), 0.5, np.float32), out)]


@compiled(examples=_specular_examples)
def specular_scatter(g, mt, on, prim, at, wo, beta, u, out):
    """Roulette over the specular part (s, t) of the hits `on` of camera paths at surfaces `at` (Surfaces,
    on triangles prim) seen from wo (3, k), and their new rays.

    The paths that go on are written in order into out (SpecularRays): their hit, lobe, ray origin and
    direction and throughput = beta (3, k) x the lobe's weight. Returns how many go on.
    """
    count = 0
    zero = (0.0, 0.0, 0.0)
    for j in range(on.shape[0]):
        h = on[j]
        b = (beta[0, h], beta[1, h], beta[2, h])
        lobe, w, weight = scatter_at(mt, at.material[h], at.roughness[h],
                                     (zero, (at.specular[0, h], at.specular[1, h], at.specular[2, h]),
                                      (at.transmission[0, h], at.transmission[1, h], at.transmission[2, h])),
                                     (wo[0, h], wo[1, h], wo[2, h]), (at.ns[0, h], at.ns[1, h], at.ns[2, h]),
                                     (at.ng[0, h], at.ng[1, h], at.ng[2, h]), at.front[h], b,
                                     (u[0, j], u[1, j], u[2, j], u[3, j]), False)
        if lobe == LOBE_NONE:
            continue
        ox, oy, oz = offset_origin(g, prim[h], at.points[0, h], at.points[1, h], at.points[2, h], w[0], w[1], w[2])
        out.hit[count] = h
        out.lobe[count] = lobe
        out.origins[0, count], out.origins[1, count], out.origins[2, count] = ox, oy, oz
        out.directions[0, count], out.directions[1, count], out.directions[2, count] = w[0], w[1], w[2]
        for c in range(3):
            out.weights[c, count] = b[c] * weight[c]
        count += 1
    return count


def _gather_rays_examples():
    g, _, _, hits = _hit_examples()
    prim = hits.prim
    points, ns = _columns(None, None)
    return [(g, prim, points, ns, 2, np.full((2, 2), 0.5, np.float32), np.empty((2, 3), np.float32),
             np.empty((2, 3), np.float32))]


@compiled(examples=_gather_rays_examples)
def gather_rays(g, prim, points, ns, per_point, u, origins, directions):
    """per_point cosine-distributed rays from each of k surface points (3, k) into origins, directions
    (k x per_point, 3) rows (a point's rays one after another); u (2, k x per_point)."""
    for i in range(points.shape[1]):
        for j in range(per_point):
            r = i * per_point + j
            dx, dy, dz = cosine_direction(u[0, r], u[1, r], ns[0, i], ns[1, i], ns[2, i])
            ox, oy, oz = offset_origin(g, prim[i], points[0, i], points[1, i], points[2, i], dx, dy, dz)
            origins[r, 0], origins[r, 1], origins[r, 2] = ox, oy, oz
            directions[r, 0], directions[r, 1], directions[r, 2] = dx, dy, dz


def _gather_bounce_examples():
    rows = lambda: np.array([[0.0, 0.0, -1.0]], np.float32)
    rays = GatherRays(rows(), rows(), np.ones((1, 3), np.float32), np.zeros(1, np.int64))
    queries = IrradianceQueries(*_columns(None, None, None, np.int64, None, np.int64, np.float32))
    return [_hit_examples() + (rays, np.full((4, 1), 0.5, np.float32), False, rays._replace(o=rows()), queries)]


@compiled(examples=_gather_bounce_examples)
def gather_bounce(g, mt, material_index, hits, rays, u, last, out, queries):
    """One bounce of final-gather rays (GatherRays, rows; path: the gather ray each belongs to) whose rays
    found hits (geometry.Hits).

    At a hit on a surface with a diffuse part, a query for the precomputed irradiance is written (point,
    normals, triangle, weight = beta x albedo / pi, path, hit distance) to the columns of queries
    (IrradianceQueries); unless `last`, roulette over the specular part then sends the ray on, as a camera
    path goes on (the rows of out, in order). Returns (rays going on, queries).
    """
    d, beta = rays.d, rays.beta
    alive = 0
    q = 0
    zero = (0.0, 0.0, 0.0)
    for i in range(hits.prim.shape[0]):
        prim = hits.prim[i]
        if prim < 0:
            continue
        dx, dy, dz = d[i, 0], d[i, 1], d[i, 2]
        h = material_hit(g, mt, material_index, prim, hits.u[i], hits.v[i], dx, dy, dz, RAY_DIFFUSE + 8)
        b = (beta[i, 0], beta[i, 1], beta[i, 2])
        if max(h.d[0], max(h.d[1], h.d[2])) > 0.0:
            queries.points[0, q], queries.points[1, q], queries.points[2, q] = h.p[0], h.p[1], h.p[2]
            queries.ng[0, q], queries.ng[1, q], queries.ng[2, q] = h.ng[0], h.ng[1], h.ng[2]
            queries.ns[0, q], queries.ns[1, q], queries.ns[2, q] = h.ns[0], h.ns[1], h.ns[2]
            for c in range(3):
                queries.weight[c, q] = b[c] * h.d[c] * INV_PI
            queries.prim[q] = prim
            queries.path[q] = rays.path[i]
            queries.t[q] = hits.t[i]
            q += 1
        if last or max(h.s[0], max(h.s[1], h.s[2])) + max(h.t[0], max(h.t[1], h.t[2])) <= 0.0:
            continue
        lobe, w, weight = scatter_at(mt, h.material, h.roughness, (zero, h.s, h.t), (-dx, -dy, -dz), h.ns, h.ng,
                                     h.front, b, (u[0, i], u[1, i], u[2, i], u[3, i]), False)
        if lobe == LOBE_NONE:
            continue
        ox, oy, oz = offset_origin(g, prim, h.p[0], h.p[1], h.p[2], w[0], w[1], w[2])
        out.o[alive, 0], out.o[alive, 1], out.o[alive, 2] = ox, oy, oz
        out.d[alive, 0], out.d[alive, 1], out.d[alive, 2] = w[0], w[1], w[2]
        for c in range(3):
            out.beta[alive, c] = b[c] * weight[c]
        out.path[alive] = rays.path[i]
        alive += 1
    return alive, q


@compiled(examples=lambda: [_columns(None) + (np.zeros(1, np.int64),) + _columns(None, None)])
def add_columns(target, columns, values, scale):
    """target[:, columns[j]] += values[:, j] x scale[:, j] (columns may repeat)."""
    for j in range(columns.shape[0]):
        c = columns[j]
        for row in range(target.shape[0]):
            target[row, c] += values[row, j] * scale[row, j]
