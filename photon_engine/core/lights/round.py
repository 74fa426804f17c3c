"""What point and spot lights share: intensity I from a point, a sphere or a disk, and their compiled row.

Of power P [W], a round light has radiant intensity I = P / (4 pi) [W/sr]. With a radius r and soft
falloff (Blender's default) it is a disk of radius r that turns to face each shading point; without it, a
sphere. Both have radiance I / (pi r^2), so far away both are a point of intensity I.
"""

import numpy as np

from ..rays.sampling import column
from .base import Light
from .direct import R_INTENSITY, R_POSITION, R_RADIANCE, R_RADIUS, R_SOFT


class RoundEmitter(Light):
    """A point or spot light's position, intensity and shape (the spot adds its cone)."""

    aimed_by_direction = True

    def __init__(self, position, power, radius, soft_falloff, camera_visible):
        self.position = column(position)
        self.intensity = column(np.asarray(power, dtype=np.float64) / (4.0 * np.pi))
        self.radius = float(radius)
        self.soft = bool(soft_falloff)
        self.has_shape = self.radius > 0.0   # a true point can never be hit by a ray
        self.camera_visible = bool(camera_visible) and self.has_shape
        self.radiance = self.intensity / np.float32(np.pi * self.radius ** 2) if self.has_shape else None

    def emission_center(self):
        return self.position

    def write_round_row(self, row):
        """The row's fields every round light has (direct.R_*)."""
        row[R_POSITION:R_POSITION + 3] = self.position[:, 0]
        row[R_INTENSITY:R_INTENSITY + 3] = self.intensity[:, 0]
        row[R_RADIUS] = self.radius
        row[R_SOFT] = self.soft
        if self.radiance is not None:
            row[R_RADIANCE:R_RADIANCE + 3] = self.radiance[:, 0]

    def photon_origins(self, d, rng):
        """From the light's centre, whatever its radius (a spot's photons leave from there)."""
        return np.broadcast_to(self.position.astype(np.float64), (3, d.shape[1])), 1.0
