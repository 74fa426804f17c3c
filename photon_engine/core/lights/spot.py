"""Spot lights: a point light (round.py) whose intensity I = P / (4 pi) shines inside a cone, faded at its edge
by its blend, as Blender's; a non-uniformly scaled spot has an elliptical cone.

Photons leave from the light's centre, their directions drawn from the cone's own profile.
"""

import math

import numpy as np

from ..rays import sampling
from ..rays.sampling import column
from ..scene.records import SpotLight
from .base import register
from .direct import R_COS_HALF, R_FRAME, R_SMOOTH, SPOT
from .emission import photons, sample_cones
from .round import RoundEmitter


def spot_attenuation(cos_angle, spot_size, spot_blend):
    """Blender's spot cone: 1 well inside, 0 outside, a smoothstep over the blend band.

    cos_angle is the cosine of the angle between the spot axis and the direction
    from the light to the point. The band runs from the cone's edge inwards
    over spot_blend x (1 - cos(spot_size / 2)) in cosine; there is no further
    cosine falloff inside the cone.
    """
    cos_half = float(np.cos(0.5 * spot_size))
    smooth = (1.0 - cos_half) * float(spot_blend)
    if smooth <= 0.0:
        return (cos_angle > cos_half).astype(np.asarray(cos_angle).dtype)
    x = np.clip((cos_angle - cos_half) / smooth, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _spot_cosines(u, cos_half, smooth):
    """cos(angle to the axis) (n,) drawn with density proportional to Blender's spot attenuation.

    The attenuation is 1 on cos in [cos_half + smooth, 1] and smoothstep
    x^2 (3 - 2x), x = (cos - cos_half) / smooth, below: the two parts hold
    (1 - cos_half - smooth) and smooth / 2 of the mass. Inside the band the
    CDF x^3 - x^4 / 2 is inverted by bisection.
    """
    flat = 1.0 - cos_half - smooth
    band = 0.5 * smooth
    v = u * (flat + band)
    in_band = v < band
    target = v / max(band, 1e-300)  # in [0, 1): CDF value within the band, times 2 -> compare with 2 F(x)
    lo = np.zeros_like(u)
    hi = np.ones_like(u)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        f = 2.0 * (mid ** 3 - 0.5 * mid ** 4)
        below = f < target
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    x = 0.5 * (lo + hi)
    return np.where(in_band, cos_half + smooth * x, cos_half + smooth + (v - band))


@register(SpotLight)
class Spot(RoundEmitter):
    def __init__(self, record: SpotLight):
        self.name = record.name
        super().__init__(record.position, record.power, record.radius, record.soft_falloff, record.camera_visible)
        direction = np.asarray(record.direction, dtype=np.float64)
        direction = direction / np.linalg.norm(direction)
        if record.local_from_world is not None:
            frame = np.asarray(record.local_from_world, dtype=np.float64)
        else:
            t, b = sampling.orthonormal_basis(-direction.reshape(3, 1))
            frame = np.stack([t[:, 0], b[:, 0], -direction])  # rows: local X, Y, Z (the light shines along -Z)
        self.direction = column(direction)
        self.local_from_world = np.asarray(frame, dtype=np.float32)
        self.spot_size = float(record.spot_size)
        self.spot_blend = float(np.clip(record.spot_blend, 0.0, 1.0))

    def direct_row(self, row):
        self.write_round_row(row)
        row[R_FRAME:R_FRAME + 9] = self.local_from_world.reshape(9)
        cos_half = math.cos(0.5 * self.spot_size)
        row[R_COS_HALF] = cos_half
        row[R_SMOOTH] = (1.0 - cos_half) * self.spot_blend
        return SPOT

    def cone(self, points):
        """The cone's attenuation (n,) at points, judged from the light's centre in its local frame."""
        local = sampling.normalize(sampling.transform(self.local_from_world, points - self.position))
        return spot_attenuation(-local[2], self.spot_size, self.spot_blend)

    def _world_from_local(self):
        return np.linalg.inv(self.local_from_world.astype(np.float64))

    def solid_angle(self):
        """The solid angle the cone's attenuation weighs, in the light's own (unscaled) frame: 2 pi (1 - cos_half
        - smooth / 2)."""
        cos_half = np.cos(0.5 * self.spot_size)
        smooth = (1.0 - cos_half) * self.spot_blend
        return 2.0 * np.pi * (1.0 - cos_half - 0.5 * smooth)

    def power(self):
        return self.solid_angle() * self.intensity[:, 0].astype(np.float64)

    def emit(self, n, rng):
        # Directions drawn from the cone's own profile, so photons are equal;
        # a non-uniformly scaled spot stretches the solid angle by the
        # Jacobian |det M| / |M d|^3 of d -> M d / |M d|, which weights them.
        cos_half = float(np.cos(0.5 * self.spot_size))
        smooth = (1.0 - cos_half) * self.spot_blend
        c = _spot_cosines(rng.random(n), cos_half, smooth)
        sin = np.sqrt(np.maximum(0.0, 1.0 - c * c))
        phi = 2.0 * np.pi * rng.random(n)
        local = np.stack([sin * np.cos(phi), sin * np.sin(phi), -c])     # the spot shines along local -Z
        m = self._world_from_local()
        world = m @ local
        stretch = np.sqrt(np.einsum("ij,ij->j", world, world))
        jacobian = abs(np.linalg.det(m)) / stretch ** 3
        origins = np.broadcast_to(self.position.astype(np.float64), (3, n))
        return photons(origins, world / stretch, self.power()[:, None] * (jacobian / n))

    def emit_toward(self, n, rng, targets):
        origins = np.broadcast_to(self.position.astype(np.float64), (3, n))
        directions, pdf = sample_cones(origins, targets, rng)
        cone = self.cone(directions.astype(np.float32) + self.position).astype(np.float64)
        return photons(origins, directions, self.intensity.astype(np.float64) * (cone / (n * pdf)))

    # --- photon aiming: directions by the cone's profile

    @property
    def aimed_by_direction(self):
        """When its frame is a rotation (a spot scaled unevenly has a stretched cone)."""
        m = self.local_from_world.astype(np.float64)
        return bool(np.allclose(m @ m.T, np.eye(3), atol=1e-4))

    def pilot_directions(self, n, rng):
        return self.emit(n, rng).directions.astype(np.float64)

    def profile(self, d):
        return self.cone(np.array(d, np.float32) + self.position).astype(np.float64)

    def direction_density(self, d):
        return self.profile(d) / self.solid_angle()
