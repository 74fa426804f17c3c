"""Lights at render time: per type, the radiometric quantities and direct-light sampling.

Units follow Blender and Cycles (ALGORITHM.md):
- point and spot of power P [W]: radiant intensity I = P / (4 pi) [W/sr]; a spot
  has that intensity inside its cone, faded at the edge by its blend;
  with a radius r the light has radiance I / (pi r^2) over a sphere, or over a
  disk facing the shading point (soft falloff, Blender's default);
- area light of power P over area A: one-sided radiance P / (pi A), Lambertian
  unless its spread is narrower than 180 degrees;
- sun: the irradiance [W/m^2] of a surface facing it, spread evenly over the
  sun's disk when it has an angle (radiance E / (pi sin^2(angle / 2)));
- emissive triangles: the material's radiance, on both sides;
- world: constant background radiance from every direction.

`sample_li(points, normals, rng)` draws one direction towards the light per
point (points, normals (3, n) float32) and returns a LightSample: the unit
direction `wi`, the free distance a shadow ray must travel (`tmax`), and
`li` = incident radiance / pdf (per unit solid angle), so that a BSDF f gives
the estimate f * li * cos(theta). Light constants are float32 like the
points they meet, so that no batch is promoted to float64.
"""

from dataclasses import dataclass

import numpy as np

from . import sampling
from .geometry import FAR, OFFSET_SCALE
from .sampling import column, dot, uniform
from .scene import AreaLight, PointLight, SpotLight, SunLight


@dataclass
class LightSample:
    wi: np.ndarray    # (3, n) unit, from the point towards the light
    tmax: np.ndarray  # (n,) distance that must be unoccluded
    li: np.ndarray    # (3, n) radiance / pdf; zero for samples that carry nothing


def _safe_inverse(x):
    return 1.0 / np.where(x > 0.0, x, np.inf)


class _RoundEmitter:
    """Shared by point and spot lights: intensity I from a point, a sphere, or a disk.

    With a radius r and soft falloff (Blender's default) the light is a disk of
    radius r that turns to face each shading point; without it, a sphere. Both
    have radiance I / (pi r^2), so far away both are a point of intensity I.
    """

    def __init__(self, position, power, radius, soft_falloff, camera_visible):
        self.position = column(position)
        self.intensity = column(np.asarray(power, dtype=np.float64) / (4.0 * np.pi))
        self.radius = float(radius)
        self.soft = bool(soft_falloff)
        self.camera_visible = bool(camera_visible) and self.radius > 0.0
        self.radiance = self.intensity / np.float32(np.pi * self.radius ** 2) if self.radius > 0.0 else None

    def _sample(self, p, rng):
        """(wi, tmax, li before any cone) for points p."""
        to_light = self.position - p
        d2 = dot(to_light, to_light)
        d = np.sqrt(d2)
        r = self.radius
        if r <= 0.0:
            inv = _safe_inverse(d)
            return to_light * inv, d, self.intensity * (inv * inv)
        axis = to_light * _safe_inverse(d)
        u = uniform(rng, 2, p.shape[1])
        if self.soft:
            # a uniform point on the facing disk: li = L cos_l A / dist^2
            xy = np.float32(r) * sampling.concentric_disk(u[0], u[1])
            t, b = sampling.orthonormal_basis(axis)
            to_q = to_light + xy[0] * t + xy[1] * b
            dist2 = dot(to_q, to_q)
            dist = np.sqrt(dist2)
            wi = to_q * _safe_inverse(dist)
            cos_l = dot(wi, axis)
            return wi, dist, self.radiance * (cos_l * np.float32(np.pi * r * r) * _safe_inverse(dist2))
        # a sphere: uniform in the cone it subtends; li = L x solid angle, with
        # 1 - cos_max written as sin^2 / (1 + cos_max) to keep small spheres precise
        inside = d <= r
        sin2 = np.where(inside, np.float32(1.0), np.float32(r * r) * _safe_inverse(d2))
        cos_max = np.sqrt(np.maximum(0.0, 1.0 - sin2))
        local = sampling.uniform_cone(u[0], u[1], cos_max)
        wi = sampling.to_world(local, axis)
        cos_t = local[2]
        dist = d * cos_t - np.sqrt(np.maximum(0.0, r * r - d2 * (1.0 - cos_t * cos_t)))
        li = self.radiance * ((2.0 * np.pi) * sin2 / (1.0 + cos_max))
        # a point inside the sphere sees the light as a point at its centre
        li = np.where(inside, self.intensity * _safe_inverse(d2), li)
        return np.where(inside, axis, wi), np.where(inside, d, np.maximum(dist, 0.0)), li

    def visible(self, origins, directions, tmax):
        """Where camera rays see the light before tmax: (mask (n,), radiance (3, 1) or (3, n))."""
        oc = self.position - origins
        along = dot(oc, directions)
        oc2 = dot(oc, oc)
        miss2 = oc2 - along * along  # squared distance of the centre from the ray
        if self.soft:
            # the disk faces the ray's origin and passes through the centre
            t = oc2 * _safe_inverse(along)
        else:
            t = along - np.sqrt(np.maximum(self.radius ** 2 - miss2, 0.0))
        return (miss2 <= self.radius ** 2) & (along > 0.0) & (t < tmax), self.radiance


class Point(_RoundEmitter):
    def __init__(self, record: PointLight):
        self.name = record.name
        super().__init__(record.position, record.power, record.radius, record.soft_falloff, record.camera_visible)

    def sample_li(self, p, normals, rng):
        return LightSample(*self._sample(p, rng))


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


class Spot(_RoundEmitter):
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

    def cone(self, points):
        """The cone's attenuation (n,) at points, judged from the light's centre in its local frame."""
        local = sampling.normalize(sampling.transform(self.local_from_world, points - self.position))
        return spot_attenuation(-local[2], self.spot_size, self.spot_blend)

    def sample_li(self, p, normals, rng):
        wi, dist, li = self._sample(p, rng)
        return LightSample(wi, dist, li * self.cone(p))


class Sun:
    camera_visible = False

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

    def sample_li(self, p, normals, rng):
        n = p.shape[1]
        toward = np.broadcast_to(self.toward, (3, n))
        if self.cos_max < 1.0:
            u = uniform(rng, 2, n)
            wi = sampling.to_world(sampling.uniform_cone(u[0], u[1], np.float32(self.cos_max)), toward)
        else:
            wi = toward
        return LightSample(wi, np.full(n, FAR, np.float32), np.broadcast_to(self.li, (3, n)))


class Area:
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
        self.camera_visible = bool(record.camera_visible)
        half = 0.5 * float(np.clip(record.spread, 0.0, np.pi))
        self.tan_half = float(np.tan(half)) if half < 0.5 * np.pi - 1e-6 else None
        if self.tan_half is not None:
            # Blender's spread: radiance x max(0, tan(half) - tan(theta)) x norm
            self.spread_norm = 1.0 / (self.tan_half - half) if half > 0.05 else 3.0 / max(half, 1e-6) ** 3

    def spread_factor(self, cos_l):
        """Radiance factor (n,) at angle acos(cos_l) from the normal: 1 on the front of a Lambertian light."""
        front = cos_l > 0.0
        if self.tan_half is None:
            return front.astype(cos_l.dtype)
        tan_t = np.sqrt(np.maximum(0.0, 1.0 - cos_l * cos_l)) * _safe_inverse(cos_l)
        return np.where(front, np.maximum(0.0, self.tan_half - tan_t) * self.spread_norm, 0.0).astype(cos_l.dtype)

    def _points(self, u):
        xy = sampling.concentric_disk(u[0], u[1]) if self.shape == "ELLIPSE" else 2.0 * u - 1.0
        return self.center + xy[0] * self.half_u + xy[1] * self.half_v

    def sample_li(self, p, normals, rng):
        to_light = self._points(uniform(rng, 2, p.shape[1])) - p
        d2 = dot(to_light, to_light)
        d = np.sqrt(d2)
        wi = to_light * _safe_inverse(d)
        cos_l = -dot(wi, self.normal)
        g = self.spread_factor(cos_l) * (cos_l * np.float32(self.area)) * _safe_inverse(d2)
        return LightSample(wi, d, self.radiance * g)

    def visible(self, origins, directions, tmax):
        denom = dot(directions, self.normal)
        # only the emitting side is seen: the ray runs against the normal
        front = denom < 0.0
        t = dot(origins - self.center, self.normal) * _safe_inverse(-denom)
        q = origins + t * directions - self.center
        x = dot(q, self.half_u) / float((self.half_u ** 2).sum())
        y = dot(q, self.half_v) / float((self.half_v ** 2).sum())
        inside = (x * x + y * y <= 1.0) if self.shape == "ELLIPSE" else (np.abs(x) <= 1.0) & (np.abs(y) <= 1.0)
        seen = front & inside & (t > 0.0) & (t < tmax)
        return seen, self.radiance * self.spread_factor(-denom)


class EmissiveTriangles:
    """Every emissive triangle as one light, a triangle chosen in proportion to area x radiance."""

    name = "emissive meshes"
    camera_visible = False  # the camera sees emissive surfaces through their material

    def __init__(self, geometry, prims, radiance):
        self.geometry = geometry
        self.prims = np.asarray(prims, dtype=np.int64)
        radiance = np.asarray(radiance, dtype=np.float64).reshape(-1, 3)   # per triangle
        self.radiance = np.ascontiguousarray(radiance.T, dtype=np.float32)  # (3, k)
        weight = geometry.areas[self.prims] * radiance.mean(axis=1)
        self.cdf = np.cumsum(weight)
        self.total = float(self.cdf[-1])
        # 1 / pdf per unit area of a point on each triangle: area / P(triangle)
        self.inv_pdf = (geometry.areas[self.prims] * self.total / weight).astype(np.float32)

    def sample_li(self, p, normals, rng):
        u = uniform(rng, 3, p.shape[1])
        pick = np.minimum(np.searchsorted(self.cdf, u[0] * self.total, side="right"), len(self.prims) - 1)
        prim = self.prims[pick]
        b1, b2 = sampling.uniform_triangle(u[1], u[2])
        q = self.geometry.hit_points(prim, b1, b2)
        to_light = q - p
        d2 = dot(to_light, to_light)
        d = np.sqrt(d2)
        wi = to_light * _safe_inverse(d)
        cos_l = np.abs(dot(wi, np.take(self.geometry.normals, prim, axis=1)))
        g = cos_l * self.inv_pdf[pick] * _safe_inverse(d2)
        # Stop the shadow ray short of the emitter itself, by more than the
        # offset a surface there would get.
        margin = np.float32(4.0 * OFFSET_SCALE) * np.maximum(sampling.abs_max(q), self.geometry.magnitude[prim])
        return LightSample(wi, np.maximum(d - margin, 0.0), np.take(self.radiance, pick, axis=1) * g)


class World:
    """Constant background radiance, sampled cosine-weighted around the shading normal."""

    name = "world"
    camera_visible = False  # the camera sees the world where its rays miss everything

    def __init__(self, radiance):
        self.radiance = column(radiance)

    def sample_li(self, p, normals, rng):
        n = p.shape[1]
        u = uniform(rng, 2, n)
        local = sampling.cosine_hemisphere(u[0], u[1])
        # li = L / pdf = L pi / cos; the cos cancels against the receiver's
        scale = np.where(local[2] > 1e-7, np.float32(np.pi) * _safe_inverse(local[2]), 0.0).astype(np.float32)
        return LightSample(sampling.to_world(local, normals), np.full(n, FAR, np.float32), self.radiance * scale)


_RUNTIME = {PointLight: Point, SpotLight: Spot, SunLight: Sun, AreaLight: Area}


def build_lights(scene, geometry):
    """The runtime lights of a validated scene: its light records, emissive triangles, the world."""
    lights = [_RUNTIME[type(record)](record) for record in scene.lights]
    prims = scene.emissive_triangles()
    if len(prims):
        lights.append(EmissiveTriangles(geometry, prims, scene.materials.emission[scene.material_index[prims]]))
    if np.any(np.asarray(scene.world) > 0.0):
        lights.append(World(scene.world))
    return lights
