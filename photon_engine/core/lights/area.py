"""Area lights: power P [W] over a rectangle or an ellipse of area A, one-sided radiance P / (pi A), Lambertian
unless its spread is narrower than 180 degrees (Blender's spread profile, which keeps that power)."""

import numpy as np

from ..rays import sampling
from ..rays.sampling import column
from ..scene.records import AreaLight
from .base import Light, register
from .direct import (A_AREA, A_CENTER, A_ELLIPSE, A_HALF_U, A_HALF_V, A_NORMAL, A_RADIANCE, A_SPREAD_NORM,
                     A_TAN_HALF, AREA)
from .emission import photons, sample_cones


def safe_inverse(x):
    return 1.0 / np.where(x > 0.0, x, np.inf)


@register(AreaLight)
class Area(Light):
    def __init__(self, record: AreaLight):
        self.name = record.name
        self.center = column(record.center)
        self.half_u = column(record.half_u)
        self.half_v = column(record.half_v)
        normal = np.asarray(record.normal, dtype=np.float64)
        self.normal = column(normal / np.linalg.norm(normal))
        self.shape = record.shape
        self.area = record.area
        self.radiance = column(np.asarray(record.power, dtype=np.float64) / (np.pi * self.area))
        self.has_shape = True
        self.camera_visible = bool(record.camera_visible)
        half = 0.5 * float(np.clip(record.spread, 0.0, np.pi))
        self.tan_half = float(np.tan(half)) if half < 0.5 * np.pi - 1e-6 else None
        self.spread_norm = 0.0
        if self.tan_half is not None:
            # Blender's spread: radiance x max(0, tan(half) - tan(theta)) x norm
            self.spread_norm = 1.0 / (self.tan_half - half) if half > 0.05 else 3.0 / max(half, 1e-6) ** 3

    def direct_row(self, row):
        row[A_CENTER:A_CENTER + 3] = self.center[:, 0]
        row[A_HALF_U:A_HALF_U + 3] = self.half_u[:, 0]
        row[A_HALF_V:A_HALF_V + 3] = self.half_v[:, 0]
        row[A_NORMAL:A_NORMAL + 3] = self.normal[:, 0]
        row[A_ELLIPSE] = self.shape == "ELLIPSE"
        row[A_AREA] = self.area
        row[A_RADIANCE:A_RADIANCE + 3] = self.radiance[:, 0]
        row[A_TAN_HALF] = -1.0 if self.tan_half is None else self.tan_half
        row[A_SPREAD_NORM] = self.spread_norm
        return AREA

    def spread_factor(self, cos_l):
        """Radiance factor (n,) at angle acos(cos_l) from the normal: 1 on the front of a Lambertian light."""
        front = cos_l > 0.0
        if self.tan_half is None:
            return front.astype(cos_l.dtype)
        tan_t = np.sqrt(np.maximum(0.0, 1.0 - cos_l * cos_l)) * safe_inverse(cos_l)
        return np.where(front, np.maximum(0.0, self.tan_half - tan_t) * self.spread_norm, 0.0).astype(cos_l.dtype)

    def _points(self, u):
        xy = sampling.uniform_disk(u[0], u[1]) if self.shape == "ELLIPSE" else 2.0 * u - 1.0
        return self.center + xy[0] * self.half_u + xy[1] * self.half_v

    def power(self):
        # Lambertian: L pi A; Blender's spread profile keeps that total
        return self.radiance[:, 0].astype(np.float64) * np.pi * self.area

    def emit(self, n, rng):
        origins = self._points(rng.random((2, n)))
        normal = np.broadcast_to(self.normal.astype(np.float64), (3, n))
        local = sampling.cosine_hemisphere(rng.random(n), rng.random(n))
        directions = sampling.to_world(local, np.ascontiguousarray(normal))
        weight = self.spread_factor(local[2]) / n
        return photons(origins, directions, self.power()[:, None] * weight)

    def emit_toward(self, n, rng, targets):
        origins = self._points(rng.random((2, n)))
        directions, pdf = sample_cones(origins, targets, rng)
        cos = np.einsum("ij,ij->j", np.broadcast_to(self.normal.astype(np.float64), (3, n)), directions)
        weight = np.maximum(cos, 0.0) * self.spread_factor(cos) * self.area / (n * pdf)
        return photons(origins, directions, self.radiance.astype(np.float64) * weight)
