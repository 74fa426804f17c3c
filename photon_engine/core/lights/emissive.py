"""Emissive triangles: every triangle whose material emits, as one light of the material's radiance on both
sides, a triangle chosen in proportion to area x radiance (times its emission texture's mean)."""

import numpy as np

from ..rays import sampling
from ..rays.sampling import take_columns, uniform
from ..surfaces.texels import lookup
from .base import DirectTables, Light
from .direct import EMISSIVE
from .emission import photons, sample_cones
from .environment import LUMINANCE
from ..scene.textures import PROGRAM


class EmissiveTriangles(Light):
    """Every emissive triangle as one light, a triangle chosen in proportion to area x radiance.

    An emission texture (images (k,), into `textures`, with the texture coordinates at each triangle's
    corners, corners (k, 3, 2)) multiplies the radiance point by point; a triangle is then chosen by its
    mean radiance (estimated from points spread over it, mixed with a tenth of the image's mean, so that no
    triangle that glows anywhere has no chance), and each sample or photon takes the radiance of its own
    point: unbiased whatever the estimate."""

    name = "emissive meshes"
    camera_visible = False  # the camera sees emissive surfaces through their material

    def __init__(self, geometry, prims, radiance, textures=None, images=None, corners=None):
        self.geometry = geometry
        self.prims = np.asarray(prims, dtype=np.int64)
        radiance = np.asarray(radiance, dtype=np.float64).reshape(-1, 3)   # per triangle
        self.radiance = np.ascontiguousarray(radiance.T, dtype=np.float32)  # (3, k)
        k = len(self.prims)
        self.textures = textures
        self.images = np.full(k, -1, np.int64) if images is None else np.asarray(images, np.int64)
        self.corners = np.zeros((k, 3, 2)) if corners is None else np.asarray(corners, np.float64).reshape(k, 3, 2)
        mean = radiance * self._mean_factors()                              # (k, 3)
        weight = geometry.areas[self.prims] * mean.mean(axis=1)
        self.cdf = np.cumsum(weight)
        self.total = float(self.cdf[-1])
        # 1 / pdf per unit area of a point on each triangle: area / P(triangle)
        with np.errstate(divide="ignore", invalid="ignore"):
            self._inv_pdf = np.where(weight > 0.0, geometry.areas[self.prims] * self.total / weight, 0.0)
        self.inv_pdf = self._inv_pdf.astype(np.float32)
        # both sides emit: each triangle's power is 2 pi A L (its mean L, under a texture)
        self.triangle_power = 2.0 * np.pi * geometry.areas[self.prims][:, None] * mean   # (k, 3)

    @classmethod
    def of_scene(cls, scene, geometry):
        """The scene's emissive triangles as one light, or None when none glows."""
        prims = scene.emissive_triangles()
        if not len(prims):
            return None
        material = scene.material_index[prims]
        images = scene.materials.emission_texture[material]
        corners = None
        if np.any(images >= 0):
            # the corners' texture coordinates through each material's emission mapping
            a, b, c, d, e, f = (scene.materials.emission_uv_map[material][:, i, None] for i in range(6))
            uv = np.asarray(scene.uv, np.float64)[prims]
            corners = np.stack([a * uv[..., 0] + b * uv[..., 1] + c, d * uv[..., 0] + e * uv[..., 1] + f], axis=-1)
        # an emitter with holes (alpha) sends light from what is there of it: alpha, or its alpha texture's
        # mean luminance
        mats = scene.materials
        there = mats.alpha.astype(np.float64)
        for m in np.flatnonzero(mats.alpha_texture >= 0):
            mean = scene.textures.linear_pixels(int(mats.alpha_texture[m])).reshape(-1, 3).mean(axis=0)
            there[m] *= float(np.clip(mean @ LUMINANCE, 0.0, 1.0))
        radiance = mats.emission[material] * there[material, None]
        programmed = np.flatnonzero((images >= 0) & (scene.textures.info[np.maximum(images, 0), 5] == PROGRAM)) \
            if len(scene.textures) else np.zeros(0, np.int64)
        if len(programmed):
            # a shader program's emission lights other surfaces with each triangle's mean of it (the camera
            # sees the program itself)
            radiance[programmed] *= program_means(scene, geometry, prims[programmed])
            images = images.copy()
            images[programmed] = -1
        glowing = np.flatnonzero(radiance.max(axis=1) > 0.0)
        if not len(glowing):
            return None
        return cls(geometry, prims[glowing], radiance[glowing], scene.textures, images[glowing],
                   None if corners is None else corners[glowing])

    def direct_row(self, row):
        return EMISSIVE     # its constants are its table's

    def direct_tables(self):
        emissive = (np.ascontiguousarray(self.cdf, np.float64), np.ascontiguousarray(self.prims, np.int64),
                    np.ascontiguousarray(self.inv_pdf, np.float32), np.ascontiguousarray(self.radiance, np.float32),
                    np.ascontiguousarray(self.images, np.int64), np.ascontiguousarray(self.corners, np.float64))
        return DirectTables(emissive=emissive, textures=self.textures if self.textured else None)

    @property
    def textured(self):
        return bool(np.any(self.images >= 0))

    def _mean_factors(self):
        """(k, 3): each triangle's mean emission texture colour (1 without one)."""
        factors = np.ones((len(self.prims), 3))
        on = np.flatnonzero(self.images >= 0)
        if len(on) == 0:
            return factors
        # a fixed spread of points over each triangle: fewer per triangle when there are many
        side = int(np.clip(np.sqrt(2 ** 20 / len(on)), 2, 16))
        grid = (np.arange(side) + 0.5) / side
        u1, u2 = (a.ravel() for a in np.meshgrid(grid, grid))
        b1, b2 = sampling.uniform_triangle(u1, u2)
        seen = self._factors(np.repeat(on, len(b1)), np.tile(b1, len(on)), np.tile(b2, len(on)))
        sampled = seen.reshape(3, len(on), len(b1)).mean(axis=2).T
        used = np.unique(self.images[on])
        whole = {int(i): self.textures.linear_pixels(int(i)).reshape(-1, 3).mean(axis=0) for i in used}
        factors[on] = 0.9 * sampled + 0.1 * np.array([whole[int(i)] for i in self.images[on]])
        return factors

    def _factors(self, pick, b1, b2):
        """(3, n): the emission texture's colour at barycentrics b1, b2 of emissive triangles pick (1 where
        there is no texture)."""
        out = np.ones((3, len(pick)))
        on = np.flatnonzero(self.images[pick] >= 0)
        if len(on):
            c = self.corners[pick[on]]
            w0 = 1.0 - b1[on] - b2[on]
            s = w0 * c[:, 0, 0] + b1[on] * c[:, 1, 0] + b2[on] * c[:, 2, 0]
            t = w0 * c[:, 0, 1] + b1[on] * c[:, 1, 1] + b2[on] * c[:, 2, 1]
            out[:, on] = lookup(self.textures, self.images[pick[on]], s, t)
        return out

    def power(self):
        return self.triangle_power.sum(axis=0)

    def _points(self, u):
        """(pick into the emissive list, triangle, point (3, n) float32, barycentrics b1, b2) for uniform
        numbers u (3, n)."""
        pick = np.minimum(np.searchsorted(self.cdf, u[0] * self.total, side="right"), len(self.prims) - 1)
        prim = self.prims[pick]
        b1, b2 = sampling.uniform_triangle(u[1], u[2])
        return pick, prim, self.geometry.hit_points(prim, b1, b2), b1, b2

    def _emission_points(self, n, rng):
        pick, prim, points, b1, b2 = self._points(uniform(rng, 3, n))
        radiance = self.radiance[:, pick].astype(np.float64)
        if self.textured:
            radiance = radiance * self._factors(pick, b1.astype(np.float64), b2.astype(np.float64))
        return pick, points.astype(np.float64), take_columns(self.geometry.normals, prim).astype(np.float64), radiance

    def emit(self, n, rng):
        # a triangle in proportion to its (mean-RGB) power, a uniform point, a cosine direction on a random
        # side: each photon carries 2 pi A L(point) / (n P(triangle)), the same mean-RGB power where the
        # radiance is the triangle's own colour
        pick, points, normal, radiance = self._emission_points(n, rng)
        side = np.where(rng.random(n) < 0.5, 1.0, -1.0)
        directions = sampling.to_world(sampling.cosine_hemisphere(rng.random(n), rng.random(n)), normal * side)
        return photons(points, directions, 2.0 * np.pi * radiance * (self._inv_pdf[pick] / n))

    def emit_toward(self, n, rng, targets):
        pick, points, normal, radiance = self._emission_points(n, rng)
        directions, pdf = sample_cones(points, targets, rng)
        cos = np.abs(np.einsum("ij,ij->j", normal, directions))
        return photons(points, directions, radiance * (cos * self._inv_pdf[pick] / (n * pdf)))


def program_means(scene, geometry, prims, side=4):
    """(k, 3): the mean of each triangle's emission program over side^2 points spread across it, seen
    from its front (surfaces.shading.emission_factors), never below 0."""
    from ..surfaces import shading
    from ..surfaces.programs import RAY_DIFFUSE
    from ..surfaces.tables import scene_material_table
    grid = (np.arange(side) + 0.5) / side
    u1, u2 = (a.ravel() for a in np.meshgrid(grid, grid))
    b1, b2 = sampling.uniform_triangle(u1, u2)
    n = len(b1)
    pick = np.repeat(np.asarray(prims, np.int64), n)
    normals = np.asarray(geometry.normals)[:, pick]
    out = np.empty((3, len(pick)), np.float32)
    shading.emission_factors(geometry.tables, scene_material_table(scene),
                             np.ascontiguousarray(scene.material_index[pick], np.int32),
                             np.ascontiguousarray(pick, np.int64), np.tile(b1, len(prims)).astype(np.float32),
                             np.tile(b2, len(prims)).astype(np.float32),
                             np.ascontiguousarray(-normals, np.float32),
                             # (the light a surface receives reaches it after a diffuse bounce, as
                             # Cycles' Light Path sees an emitter a light sample finds)
                             np.full(len(pick), RAY_DIFFUSE + 8, np.int64), out)
    return np.maximum(out.reshape(3, len(prims), n).mean(axis=2).T, 0.0)     # no light of negative power
