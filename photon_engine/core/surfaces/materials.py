"""The materials' model: the article's d / s / t, the lobes, and the Fresnel and GGX tables the shading reads.

Here: the lobes' constants, the Fresnel and GGX functions that build the coat's and the multiscatter's
tables at start-up, and the Coefficients record. Renders scatter in the compiled shading
(surfaces/shading.py); its numpy reference, which the tests hold it to, is tests/core/surface_reference.py.

A material is the article's triple of reflectances per RGB channel:
- d, diffuse: Lambertian reflection (under an optional dielectric coat);
- s, specular: mirror reflection, or a GGX lobe when rough (metals, Glossy);
- t, transmission: a dielectric interface (Glass): Fresnel splits it into
  reflection and refraction, which the colour t tints.
A coat (Principled's dielectric specular layer) lies over the whole diffuse
base of a material whose `coat` weight is above zero; a rough one (the
material's roughness) reflects the share E of the light arriving from wo
(its albedo), the rest reaching the base: at a hit d_eff = d (1 - E) and
s_eff = s + coat F, where F = E / A is the Fresnel reflectance averaged over
the GGX lobe that wo sees (A the lobe's albedo without Fresnel, which the
sampled lobe brings itself), as in coat_table. Both are the smooth Fresnel
F(cos_o) for a smooth coat and much less than it at grazing angles for a
rough one; light samples weigh the coat's lobe by the Fresnel of each
microfacet. d_eff is kept within 1 - s_eff - t, so the coefficients never
sum above one.

Directions are (3, n); `wo` points away from the surface towards where the
light or ray came from; normals are on the side of wo.
"""

import functools
from dataclasses import dataclass

import numpy as np

from ..rays import sampling
from ..rays.sampling import dot

LOBE_NONE = 0       # absorbed, or a sample that left below the surface
LOBE_DIFFUSE = 1
LOBE_SPECULAR = 2
LOBE_TRANSMISSION = 3

# Below this roughness a lobe is a perfect mirror or a smooth interface: GGX
# with alpha = roughness^2 < 1e-6 is a delta for every purpose in float32.
SMOOTH_ROUGHNESS = 1e-3


# --- Fresnel -----------------------------------------------------------------------

def fresnel_dielectric(cos_i, eta):
    """Unpolarised Fresnel reflectance for cos_i >= 0 from the side with relative IOR eta = n_t / n_i.

    Returns 1 beyond the critical angle (total internal reflection).
    """
    cos_i = np.clip(cos_i, 0.0, 1.0)
    sin2_t = (1.0 - cos_i * cos_i) / (eta * eta)
    tir = sin2_t >= 1.0
    cos_t = np.sqrt(np.maximum(0.0, 1.0 - sin2_t))
    rs = (cos_i - eta * cos_t) / np.maximum(cos_i + eta * cos_t, 1e-30)
    rp = (eta * cos_i - cos_t) / np.maximum(eta * cos_i + cos_t, 1e-30)
    return np.where(tir, 1.0, 0.5 * (rs * rs + rp * rp)).astype(np.result_type(cos_i, np.float32))


# --- shading normals ---------------------------------------------------------------


# --- GGX -----------------------------------------------------------------------------

def ggx_lambda(cos_theta, alpha):
    cos2 = np.clip(cos_theta * cos_theta, 1e-12, 1.0)
    tan2 = (1.0 - cos2) / cos2
    return 0.5 * (np.sqrt(1.0 + alpha * alpha * tan2) - 1.0)


def ggx_g1(cos_theta, alpha):
    """Smith's masking for GGX."""
    return 1.0 / (1.0 + ggx_lambda(cos_theta, alpha))


def ggx_g2(cos_o, cos_i, alpha):
    """Smith's height-correlated masking and shadowing for GGX, 1 / (1 + Lambda(o) + Lambda(i)), as Cycles
    has it (the separable G1(o) G1(i) is darker where both are grazing or the light is behind the view)."""
    return 1.0 / (1.0 + ggx_lambda(cos_o, alpha) + ggx_lambda(cos_i, alpha))


def sample_ggx_visible_normal(wo_local, alpha, u1, u2):
    """A microfacet normal (3, k) in the local frame, drawn from the normals wo sees (Heitz 2018)."""
    vh = sampling.normalize(np.stack([alpha * wo_local[0], alpha * wo_local[1], wo_local[2]]))
    lensq = vh[0] * vh[0] + vh[1] * vh[1]
    inv = 1.0 / np.sqrt(np.where(lensq > 0.0, lensq, 1.0))
    t1 = np.where(lensq > 0.0, np.stack([-vh[1] * inv, vh[0] * inv, np.zeros_like(inv)]),
                  np.stack([np.ones_like(inv), np.zeros_like(inv), np.zeros_like(inv)]))
    t2 = sampling.cross(vh, t1)
    r = np.sqrt(u1)
    phi = (2.0 * np.pi) * u2
    p1 = r * np.cos(phi)
    p2 = r * np.sin(phi)
    s = 0.5 * (1.0 + vh[2])
    p2 = (1.0 - s) * np.sqrt(np.maximum(0.0, 1.0 - p1 * p1)) + s * p2
    nh = p1 * t1 + p2 * t2 + np.sqrt(np.maximum(0.0, 1.0 - p1 * p1 - p2 * p2)) * vh
    return sampling.normalize(np.stack([alpha * nh[0], alpha * nh[1], np.maximum(nh[2], 1e-7)]))


# --- the coat ------------------------------------------------------------------------

# The coat table's nodes: cos(theta_o) and alpha, each from 0 to 1 in equal steps.
COAT_COSINES = 32
COAT_ALPHAS = 32


@functools.lru_cache(maxsize=64)
def coat_table(ior):
    """(2, COAT_COSINES, COAT_ALPHAS) float32: a rough dielectric layer of index `ior` seen at cos(theta_o)
    = i / (COAT_COSINES - 1) with GGX alpha = j / (COAT_ALPHAS - 1): [0] its albedo E, the integral of
    F(wo . h) D G / (4 cos_o) over the light's directions; [1] the Fresnel share F = E / A that s_eff and
    d_eff take, A the same lobe's albedo without Fresnel (the lobe the renderer samples reflects A, so a
    coat reflects coat x F x A = coat x E). Integrated over 48 x 48 stratified visible normals per node."""
    k = 48
    grid = (np.arange(k) + 0.5) / k
    u1, u2 = (x.ravel() for x in np.meshgrid(grid, grid, indexing="ij"))
    cos_o = np.maximum(np.linspace(0.0, 1.0, COAT_COSINES), 1e-3)
    table = np.empty((2, COAT_COSINES, COAT_ALPHAS), np.float64)
    for j, alpha in enumerate(np.linspace(0.0, 1.0, COAT_ALPHAS)):
        smooth = fresnel_dielectric(cos_o, np.float64(ior)).astype(np.float64)
        if alpha < SMOOTH_ROUGHNESS ** 2:
            table[0, :, j] = table[1, :, j] = smooth
            continue
        wo = np.repeat(np.stack([np.sqrt(1.0 - cos_o ** 2), np.zeros_like(cos_o), cos_o]), k * k, axis=1)
        a = np.full(wo.shape[1], alpha)
        h = sample_ggx_visible_normal(wo, a, np.tile(u1, COAT_COSINES), np.tile(u2, COAT_COSINES))
        cos_oh = np.maximum(dot(wo, h), 0.0)
        cos_i = (2.0 * cos_oh * h - wo)[2]
        g = np.where(cos_i > 0.0, ggx_g2(wo[2], cos_i, a) / ggx_g1(wo[2], a), 0.0)
        f = fresnel_dielectric(cos_oh, np.float64(ior)).astype(np.float64)
        albedo = (f * g).reshape(COAT_COSINES, -1).mean(axis=1)
        lobe = g.reshape(COAT_COSINES, -1).mean(axis=1)
        table[0, :, j] = albedo
        table[1, :, j] = np.where(lobe > 0.0, albedo / np.maximum(lobe, 1e-30), smooth)
    return table.astype(np.float32)


@functools.lru_cache(maxsize=1)
def ggx_albedo():
    """(COAT_COSINES, COAT_ALPHAS) float32: the directional albedo E(cos(theta_o), alpha) of a GGX lobe of
    unit reflectance (F = 1): the share of the light that leaves after one scattering off the microfacets,
    the rest being what a single-scattering lobe loses (1 for a mirror). Integrated as coat_table is."""
    k = 48
    grid = (np.arange(k) + 0.5) / k
    u1, u2 = (x.ravel() for x in np.meshgrid(grid, grid, indexing="ij"))
    cos_o = np.maximum(np.linspace(0.0, 1.0, COAT_COSINES), 1e-3)
    table = np.ones((COAT_COSINES, COAT_ALPHAS), np.float64)
    for j, alpha in enumerate(np.linspace(0.0, 1.0, COAT_ALPHAS)):
        if alpha < SMOOTH_ROUGHNESS ** 2:
            continue
        wo = np.repeat(np.stack([np.sqrt(1.0 - cos_o ** 2), np.zeros_like(cos_o), cos_o]), k * k, axis=1)
        a = np.full(wo.shape[1], alpha)
        h = sample_ggx_visible_normal(wo, a, np.tile(u1, COAT_COSINES), np.tile(u2, COAT_COSINES))
        cos_i = (2.0 * np.maximum(dot(wo, h), 0.0) * h - wo)[2]
        g = np.where(cos_i > 0.0, ggx_g2(wo[2], cos_i, a) / ggx_g1(wo[2], a), 0.0)
        table[:, j] = g.reshape(COAT_COSINES, -1).mean(axis=1)
    return table.astype(np.float32)


def coat_tables(materials):
    """(m, 3, COAT_COSINES, COAT_ALPHAS) float32: coat_table of each material's coat_ior (zeros without a
    coat) in [0] and [1], and ggx_albedo in [2] (the same for every material)."""
    out = np.zeros((max(len(materials.coat), 1), 3, COAT_COSINES, COAT_ALPHAS), np.float32)
    for i in np.flatnonzero(np.asarray(materials.coat) > 0.0):
        out[i, :2] = coat_table(float(materials.coat_ior[i]))
    out[:, 2] = ggx_albedo()
    return out


def multiscatter_gain(specular, albedo):
    """The factor (3, k) on a rough specular lobe's light that returns what its single scattering loses:
    light that scatters again among the microfacets is taken to leave with the same chance E = ggx_albedo
    (k,) each time, tinted by the lobe's colour s (3, k) at every scattering, which sums to
    1 / (1 - s (1 - E)): a white lobe then reflects all the light. Cycles' Multiscatter GGX, which walks
    the microfacets, agrees within a few per cent (tests/blender/test_principled_against_cycles.py)."""
    loss = np.clip(1.0 - np.asarray(albedo, np.float64), 0.0, 0.999)
    return 1.0 / (1.0 - np.asarray(specular, np.float64) * loss)


# --- coefficients at hits ----------------------------------------------------------------

@dataclass
class Coefficients:
    """The article's d, s, t (3, k) at a set of hits, for light arriving from wo."""

    diffuse: np.ndarray
    specular: np.ndarray
    transmission: np.ndarray


# --- scattering --------------------------------------------------------------------


