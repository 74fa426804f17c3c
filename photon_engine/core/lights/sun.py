"""The sun: the irradiance [W/m^2] of a surface facing it, spread evenly over the sun's disk when it has an
angle (radiance E / (pi sin^2(angle / 2))); its photons cover the scene's bounding sphere in parallel beams."""

import numpy as np

from ..rays import sampling
from ..rays.sampling import column
from ..scene.records import SunLight
from .base import AtInfinity, Cone, register
from .direct import S_COS_MAX, S_LI, S_RADIANCE, S_TOWARD, SUN
from .emission import photons, sample_beams, whole


@register(SunLight)
class Sun(AtInfinity):

    def __init__(self, record: SunLight):
        self.name = record.name
        direction = np.asarray(record.direction, dtype=np.float64)
        self.toward = column(-direction / np.linalg.norm(direction))
        half = 0.5 * float(np.clip(record.angle, 0.0, np.pi))
        self.cos_max = float(np.cos(half))
        # Constant radiance over the disk, normalised so that a surface facing
        # the sun receives exactly `irradiance`: E = L pi sin^2(half), and the
        # uniform-cone estimate L * solid angle = E * 2 / (1 + cos(half)).
        scale = 2.0 / (1.0 + self.cos_max) if half > 0.0 else 1.0
        self.li = column(np.asarray(record.irradiance, dtype=np.float64) * scale)
        # A sun with an angle is a disk in the sky that mirrors and glass show (as in Cycles); the
        # camera sees it directly only when the record says (a Sky Texture's disc, which is the world's).
        self.has_shape = half > 0.0
        self.camera_visible = bool(record.camera_visible) and self.has_shape
        if self.has_shape:
            self.radiance = column(np.asarray(record.irradiance, np.float64) / (np.pi * np.sin(half) ** 2))
        self.solid_angle = 2.0 * np.pi * (1.0 - self.cos_max) if self.cos_max < 1.0 else 1.0

    def direct_row(self, row):
        row[S_TOWARD:S_TOWARD + 3] = self.toward[:, 0]
        row[S_COS_MAX] = self.cos_max
        row[S_LI:S_LI + 3] = self.li[:, 0]
        if self.has_shape:
            row[S_RADIANCE:S_RADIANCE + 3] = self.radiance[:, 0]
        return SUN

    def power(self):
        # the flux into the scene's bounding sphere: radiance x solid angle x pi R^2
        _, radius = self.scene_sphere
        return self.li[:, 0].astype(np.float64) * np.pi * radius ** 2

    def pilot_directions(self, n, rng):
        """Uniform in the sun's cone (along its direction for a sun without an angle)."""
        toward = np.broadcast_to(-self.toward.astype(np.float64), (3, n))
        if self.cos_max >= 1.0:
            return np.array(toward)
        local = sampling.uniform_cone(rng.random(n), rng.random(n), self.cos_max)
        return sampling.to_world(local, np.ascontiguousarray(toward))

    def emit(self, n, rng):
        return self.emit_toward(n, rng, whole(self.scene_sphere))

    def emit_toward(self, n, rng, targets):
        # Radiance is constant over the sun's cone and directions are drawn
        # uniformly in it, so a photon through area dA across its beam carries
        # E_cone dA with E_cone = L x solid angle.
        directions = self.pilot_directions(n, rng)
        origins, pdf = sample_beams(directions, targets, self.scene_sphere, rng)
        return photons(origins, directions, self.li.astype(np.float64) / (n * pdf))

    # --- photon aiming: one cone of directions

    @property
    def travel_cone(self):
        return Cone(-self.toward, self.cos_max, self.solid_angle)

    def direction_density(self, d):
        return np.full(d.shape[1], 1.0 / self.solid_angle)

    def radiance_along(self, d):
        return np.broadcast_to(self.li.astype(np.float64) / self.solid_angle, d.shape)
