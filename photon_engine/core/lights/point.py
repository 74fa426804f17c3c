"""Point lights: power P [W] from a point, or from a sphere or a facing disk of radius r (round.py).

Without a radius a point light emits as the article's: directions by rejection sampling of the sphere; with
one, from its surface, cosine-distributed (Lambertian).
"""

import numpy as np

from ..rays import sampling
from ..scene.records import PointLight
from .base import register
from .direct import POINT
from .emission import photons, sample_cones
from .round import RoundEmitter


@register(PointLight)
class Point(RoundEmitter):
    def __init__(self, record: PointLight):
        self.name = record.name
        super().__init__(record.position, record.power, record.radius, record.soft_falloff, record.camera_visible)

    def direct_row(self, row):
        self.write_round_row(row)
        return POINT

    def power(self):
        return 4.0 * np.pi * self.intensity[:, 0].astype(np.float64)

    def _emit_from(self, n, rng):
        """Origins (3, n) and outward normals (or None for a point) of emission points on the light."""
        center = self.position.astype(np.float64)
        if self.radius <= 0.0:
            return np.broadcast_to(center, (3, n)), None
        normal = sampling.uniform_sphere(rng.random(n), rng.random(n))
        return center + self.radius * normal, normal

    def emit(self, n, rng):
        origins, normal = self._emit_from(n, rng)
        if normal is None:
            directions = sampling.sphere_by_rejection(rng, n)
        else:
            directions = sampling.to_world(sampling.cosine_hemisphere(rng.random(n), rng.random(n)), normal)
        return photons(origins, directions, np.broadcast_to(self.power()[:, None] / n, (3, n)))

    def emit_toward(self, n, rng, targets):
        origins, normal = self._emit_from(n, rng)
        directions, pdf = sample_cones(origins, targets, rng)
        if normal is None:
            weight = 1.0 / (n * pdf)                       # intensity I per steradian
            return photons(origins, directions, self.intensity.astype(np.float64) * weight)
        cos = np.maximum(0.0, np.einsum("ij,ij->j", normal, directions))
        area = 4.0 * np.pi * self.radius ** 2
        radiance = self.intensity.astype(np.float64) / (np.pi * self.radius ** 2)
        return photons(origins, directions, radiance * (cos * area / (n * pdf)))

    # --- photon aiming: directions uniform on the sphere

    def pilot_directions(self, n, rng):
        return sampling.uniform_sphere(rng.random(n), rng.random(n))

    def direction_density(self, d):
        return np.full(d.shape[1], 1.0 / (4.0 * np.pi))

    def profile(self, d):
        return np.ones(d.shape[1])

    def photon_origins(self, d, rng):
        """From the light's surface when it has a radius (radiance I / (pi r^2), cosine directions): a point
        drawn uniformly on the half of the sphere facing the photon's way (density 1 / (2 pi r^2)) carries
        2 cos times what one from the centre would, since that half's projected area is pi r^2."""
        if not self.radius > 0.0:
            return super().photon_origins(d, rng)
        n = d.shape[1]
        normal = sampling.uniform_sphere(rng.random(n), rng.random(n))
        normal = np.where((normal * d).sum(axis=0) < 0.0, -normal, normal)
        return self.position.astype(np.float64) + self.radius * normal, 2.0 * (normal * d).sum(axis=0)
