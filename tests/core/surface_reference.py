"""Brute-force references of the compiled surface kernels: the article's d / s / t rules in plain numpy.

Renders run the compiled forms (photon_engine/core/surfaces/shading.py); the tests feed these the same hits
and random numbers and hold the kernels to them. They are written for clarity, one array operation at a
time, and are never called by the engine (photon_engine/core/surfaces/materials.py keeps what the engine
itself computes in numpy: the coat's and the multiscatter's tables, and the Coefficients record).
"""

from dataclasses import dataclass

import numpy as np

from photon_engine.core.rays import sampling
from photon_engine.core.rays.sampling import dot, take_columns
from photon_engine.core.surfaces.materials import (COAT_ALPHAS, COAT_COSINES, LOBE_DIFFUSE, LOBE_NONE, LOBE_SPECULAR,
                                                   LOBE_TRANSMISSION, SMOOTH_ROUGHNESS, Coefficients, coat_tables,
                                                   fresnel_dielectric, ggx_g1, ggx_g2, multiscatter_gain,
                                                   sample_ggx_visible_normal)


def reflect(wo, n):
    """Mirror of wo about n (both (3, k), wo pointing away)."""
    return 2.0 * dot(wo, n) * n - wo


def refract(wo, n, eta):
    """Refracted direction through the interface with normal n (wo's side), eta = n_t / n_i.

    Returns (direction, valid); invalid where total internal reflection happens.
    """
    cos_i = dot(wo, n)
    sin2_t = (1.0 - cos_i * cos_i) / (eta * eta)
    valid = sin2_t < 1.0
    cos_t = np.sqrt(np.maximum(0.0, 1.0 - sin2_t))
    return -wo / eta + (cos_i / eta - cos_t) * n, valid


def valid_reflection_normal(ng, wo, ns):
    """The shading normal of a reflection lobe seen from wo (3, k): ns, raised towards ng where needed.

    An interpolated normal can lean so far from the face (the corners of a
    smooth wall meeting a rim lean 45 degrees) that wo's mirror image about it
    points into the surface. Blender's renderer then turns the normal towards
    ng in the plane of ng and ns, just far enough that the mirror direction
    rises t = min(0.9 cos_g, 0.01) above the face (cos_g = wo . ng); so the
    reflection lobes here do too, and a camera sees the same image. ng, ns
    on wo's side.

    In the plane spanned by ng and x (the unit part of ns along the face),
    a normal at angle phi from ng mirrors wo to a direction whose height
    above the face is a cos(2 phi - b), with a = |(wo . x, wo . ng)| and
    b = atan2(wo . x, wo . ng); the first phi from ng reaching t is
    (b + acos(t / a)) / 2.
    """
    cos_g = dot(wo, ng)
    height = dot(2.0 * dot(wo, ns) * ns - wo, ng)
    threshold = np.minimum(0.9 * cos_g, 0.01)
    low = height < threshold
    if not np.any(low):
        return ns
    at = np.flatnonzero(low)
    g, w, n = take_columns(ng, at), take_columns(wo, at), take_columns(ns, at)
    tangent = n - dot(n, g) * g
    length = np.sqrt(dot(tangent, tangent))
    x = np.where(length > 1e-7, tangent / np.maximum(length, 1e-30), 0.0)
    wx, wz = dot(w, x), np.maximum(dot(w, g), 0.0)
    a = np.sqrt(wx * wx + wz * wz)
    phi = 0.5 * (np.arctan2(wx, wz) + np.arccos(np.clip(threshold[at] / np.maximum(a, 1e-30), -1.0, 1.0)))
    raised = sampling.normalize(np.sin(phi) * x + np.cos(phi) * g)
    out = np.array(ns, dtype=np.float32)
    out[:, at] = np.where(length > 1e-7, raised, g)
    return out


def photon_reflection_weight(wo, wi, ng, ns):
    """The factor (k,) a photon's power takes, beyond f cos / pdf, on a reflection about a shading normal.

    The camera's reflection carries radiance about the shading normal ns; a
    photon crossing the same patch carries power, which counts the patch's
    true area across its path, so light arriving from wo and leaving along wi
    keeps its radiance only if its power scales by
    |wo . ns| |wi . ng| / (|wo . ng| |wi . ns|) (1 for a flat face; for a
    mirror, whose cosines about ns are equal, |wi . ng| / |wo . ng|). A
    reflection that no camera ray can have is 0: one leaving into the
    surface, or one that valid_reflection_normal would have raised (wo lower
    above the face than min(0.9 cos, 0.01) of wi's cos).
    """
    cos_og, cos_ig = dot(wo, ng), dot(wi, ng)
    cos_os, cos_is = np.abs(dot(wo, ns)), np.abs(dot(wi, ns))
    valid = (cos_ig > 0.0) & (cos_og > 0.0) & (cos_og >= np.minimum(0.9 * cos_ig, 0.01)) & (cos_is > 0.0)
    factor = cos_os * cos_ig / np.where(valid, cos_og * cos_is, 1.0)
    return np.where(valid, factor, 0.0).astype(np.float32)


def ggx_d(cos_m, alpha):
    """The GGX normal distribution D(m) for cos(theta_m) = cos_m (per unit solid angle, projected area 1)."""
    a2 = alpha * alpha
    c2 = cos_m * cos_m
    denom = c2 * (a2 - 1.0) + 1.0
    return np.where(cos_m > 0.0, a2 / (np.pi * denom * denom), 0.0)


def ggx_reflection(wo, wi, n, alpha):
    """f cos(theta_i) (k,) of a GGX reflection lobe of unit reflectance, for light from wi seen from wo.

    With Smith's height-correlated masking, f = D(h) G2(wo, wi) / (4 cos_o cos_i); this is the lobe that
    _reflect_lobe samples, whose weight f cos / pdf (visible normals) is G2 / G1(wo).
    """
    cos_o = dot(wo, n)
    cos_i = dot(wi, n)
    h = sampling.normalize(wo + wi)
    value = ggx_d(dot(h, n), alpha) * ggx_g2(cos_o, cos_i, alpha) / (4.0 * np.maximum(cos_o, 1e-7))
    return np.where((cos_o > 0.0) & (cos_i > 0.0), value, 0.0).astype(np.float32)


def coat_lookup(tables, m, cos_o, alpha, which=1):
    """Entry `which` of coat_tables (0: E, 1: F, 2: ggx_albedo) for materials m (k,) at cos_o, alpha (k,),
    bilinear."""
    x = np.clip(np.asarray(cos_o, np.float64), 0.0, 1.0) * (COAT_COSINES - 1)
    y = np.clip(np.asarray(alpha, np.float64), 0.0, 1.0) * (COAT_ALPHAS - 1)
    i = np.minimum(np.floor(x).astype(np.int64), COAT_COSINES - 2)
    j = np.minimum(np.floor(y).astype(np.int64), COAT_ALPHAS - 2)
    fx, fy = x - i, y - j
    t = tables[m, which]
    k = np.arange(len(i))
    return ((1 - fx) * (1 - fy) * t[k, i, j] + fx * (1 - fy) * t[k, i + 1, j] + (1 - fx) * fy * t[k, i, j + 1]
            + fx * fy * t[k, i + 1, j + 1])


def coefficients(materials, m, cos_o, roughness=None):
    """d_eff, s_eff, t_eff for material indices m (k,) seen at cos(theta_o) = cos_o (k,), with the specular
    roughness (k,) at the hits (None: the materials' own)."""
    d = take_columns(materials.diffuse_t, m)
    s = take_columns(materials.specular_t, m)
    t = take_columns(materials.transmission_t, m)
    coat = np.take(materials.coat, m)
    if np.any(coat > 0.0):
        rough = np.take(materials.roughness, m) if roughness is None else np.asarray(roughness)
        tables, alpha = coat_tables(materials), rough.astype(np.float64) ** 2
        e = np.where(coat > 0.0, coat_lookup(tables, m, cos_o, alpha, 0), 0.0).astype(np.float32)
        f = np.where(coat > 0.0, coat_lookup(tables, m, cos_o, alpha, 1), 0.0).astype(np.float32)
        s = s + coat * f
        d = np.where(coat > 0.0, np.minimum(d * (1.0 - e), np.maximum(1.0 - s - t, 0.0)), d)
    return Coefficients(d, s, t)


@dataclass
class Bounce:
    """The outcome of Russian roulette and lobe sampling at k hits."""

    lobe: np.ndarray       # (k,) LOBE_*; LOBE_NONE: the path ends here
    direction: np.ndarray  # (3, k) the new direction (unit), where lobe != LOBE_NONE
    weight: np.ndarray     # (3, k) power (or throughput) multiplier, never above 1 in total for photons


def roulette_probabilities(c, power):
    """Probabilities (3 rows: d, s, t) of each lobe, the coefficients weighted by the power's colour.

    With p_x = sum_c x_c P_c / sum_c P_c, a surviving photon's power P_c x_c / p_x
    keeps its total sum_c P_c exactly, and the expected power leaving per
    channel is P_c (d_c + s_c + t_c).
    """
    total = power.sum(axis=0)
    inv = 1.0 / np.where(total > 0.0, total, np.inf)
    return np.stack([dot(c.diffuse, power), dot(c.specular, power), dot(c.transmission, power)]) * inv


def scatter(materials, m, c, wo, ns, entering, power, rng, ng=None, photons=False):
    """Russian roulette over d / s / t and a direction from the chosen lobe.

    materials, m: the table and material per hit; c: Coefficients at the hits;
    wo (3, k); ns (3, k) shading normal on wo's side; entering (k,) True where
    the path enters the object (hits the front of its geometry); power (3, k)
    the photon powers (for camera paths, the path throughput).

    ng (3, k), the geometric normal on wo's side, makes reflections respect the
    face: a reflection never leaves into it; camera paths reflect about
    valid_reflection_normal; photons (photons=True) reflect about ns and take
    photon_reflection_weight, so that both see the same surface.
    """
    k = wo.shape[1]
    u = sampling.uniform(rng, 4, k)
    p = roulette_probabilities(c, power)
    cum_d = p[0]
    cum_s = cum_d + p[1]
    cum_t = cum_s + p[2]
    lobe = np.where(u[0] < cum_d, LOBE_DIFFUSE,
                    np.where(u[0] < cum_s, LOBE_SPECULAR, np.where(u[0] < cum_t, LOBE_TRANSMISSION, LOBE_NONE)))
    coefficient = np.where(lobe == LOBE_DIFFUSE, c.diffuse,
                           np.where(lobe == LOBE_SPECULAR, c.specular, c.transmission))
    chosen_p = np.choose(np.clip(lobe - 1, 0, 2), p)
    weight = coefficient / np.where(lobe != LOBE_NONE, chosen_p, np.inf)

    direction = np.zeros((3, k), np.float32)
    alpha = np.square(np.take(materials.roughness, m)).astype(np.float32)

    # diffuse: cosine-distributed around the normal (f cos / pdf = d, already in the weight)
    sel = np.flatnonzero(lobe == LOBE_DIFFUSE)
    if len(sel):
        local = sampling.cosine_hemisphere(u[1, sel], u[2, sel])
        direction[:, sel] = sampling.to_world(local, ns[:, sel])

    # specular reflection: a mirror, or the microfacet normal of a GGX lobe (with the light its single
    # scattering loses returned, where the material asks)
    sel = np.flatnonzero(lobe == LOBE_SPECULAR)
    if len(sel):
        w, n = wo[:, sel], ns[:, sel]
        gain = np.ones((3, len(sel)))
        ms = (np.take(materials.multiscatter, m[sel]) > 0.0) & (alpha[sel] >= SMOOTH_ROUGHNESS ** 2)
        if np.any(ms):
            tables = coat_tables(materials)
            e = coat_lookup(tables, m[sel], dot(w, n), alpha[sel], which=2)
            gain = np.where(ms, multiscatter_gain(c.specular[:, sel], e), 1.0)
        if ng is not None and not photons:
            n = valid_reflection_normal(ng[:, sel], w, n)
        d, g = _reflect_lobe(w, n, alpha[sel], u[1, sel], u[2, sel])
        if ng is not None:
            if photons:
                g = g * photon_reflection_weight(w, d, ng[:, sel], n)
            else:
                g = np.where(dot(d, ng[:, sel]) > 0.0, g, 0.0)
        direction[:, sel] = d
        weight[:, sel] *= g * gain

    # transmission: a dielectric interface, Fresnel choosing reflection or refraction
    sel = np.flatnonzero(lobe == LOBE_TRANSMISSION)
    if len(sel):
        ior = np.take(materials.ior, m[sel])
        eta = np.where(entering[sel], ior, 1.0 / ior).astype(np.float32)
        d, g = _dielectric_lobe(wo[:, sel], ns[:, sel], alpha[sel], eta, u[1, sel], u[2, sel], u[3, sel])
        direction[:, sel] = d
        weight[:, sel] *= g

    dead = ~np.isfinite(weight).all(axis=0) | (weight.max(axis=0) <= 0.0)
    lobe = np.where(dead, LOBE_NONE, lobe)
    weight[:, dead] = 0.0
    return Bounce(lobe=lobe, direction=direction, weight=weight.astype(np.float32))


def _local(v, t, b, n):
    return np.stack([dot(v, t), dot(v, b), dot(v, n)])


def _reflect_lobe(wo, ns, alpha, u1, u2):
    """Directions and weights (G1 of the new direction; 0 below the surface) of mirror / GGX reflection."""
    smooth = alpha < SMOOTH_ROUGHNESS ** 2
    mirror = reflect(wo, ns)
    if np.all(smooth):
        return mirror, np.ones_like(alpha)
    t, b = sampling.orthonormal_basis(ns)
    wo_l = _local(wo, t, b, ns)
    a = np.maximum(alpha, SMOOTH_ROUGHNESS ** 2)
    m_l = sample_ggx_visible_normal(wo_l, a, u1, u2)
    m = m_l[0] * t + m_l[1] * b + m_l[2] * ns
    wi = reflect(wo, m)
    cos_i = dot(wi, ns)
    cos_o = dot(wo, ns)
    g = np.where(cos_i > 0.0, ggx_g2(cos_o, cos_i, a) / ggx_g1(cos_o, a), 0.0)
    return np.where(smooth, mirror, wi), np.where(smooth, 1.0, g).astype(np.float32)


def _dielectric_lobe(wo, ns, alpha, eta, u1, u2, u3):
    """A glass interface: (directions, weights) with Fresnel choosing reflection or refraction."""
    smooth = alpha < SMOOTH_ROUGHNESS ** 2
    a = np.maximum(alpha, SMOOTH_ROUGHNESS ** 2)
    if np.all(smooth):
        m = ns
    else:
        t, b = sampling.orthonormal_basis(ns)
        m_l = sample_ggx_visible_normal(_local(wo, t, b, ns), a, u1, u2)
        m = np.where(smooth, ns, m_l[0] * t + m_l[1] * b + m_l[2] * ns)
    cos_om = np.maximum(dot(wo, m), 0.0)
    f = fresnel_dielectric(cos_om, eta)
    through = u3 >= f
    refracted, valid = refract(wo, m, eta)
    through &= valid
    wi = np.where(through, sampling.normalize(refracted), reflect(wo, m))
    cos_i = dot(wi, ns)
    # a reflected direction must leave above the surface, a refracted one below
    ok = np.where(through, cos_i < 0.0, cos_i > 0.0)
    cos_o = np.abs(dot(wo, ns))
    g = np.where(smooth, 1.0, ggx_g2(cos_o, np.abs(cos_i), a) / ggx_g1(cos_o, a))
    return wi, np.where(ok, g, 0.0).astype(np.float32)
