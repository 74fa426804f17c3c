"""Lights at render time: per type, the radiometric quantities and direct-light sampling.

Units follow Blender and Cycles, so that a scene is as bright in both:
- point and spot of power P [W]: radiant intensity I = P / (4 pi) [W/sr]; a spot
  has that intensity inside its cone, faded at the edge by its blend;
  with a radius r the light has radiance I / (pi r^2) over a sphere, or over a
  disk facing the shading point (soft falloff, Blender's default);
- area light of power P over area A: one-sided radiance P / (pi A), Lambertian
  unless its spread is narrower than 180 degrees;
- sun: the irradiance [W/m^2] of a surface facing it, spread evenly over the
  sun's disk when it has an angle (radiance E / (pi sin^2(angle / 2)));
- emissive triangles: the material's radiance, on both sides;
- world: a constant background radiance from every direction, or an equirectangular image times its
  strength (environment.py).

Renders sample lights and test what rays see of them through the compiled forms of `sample_li` and
`visible` (core/direct.py, tested against these); photon emission runs here.

`sample_li(points, normals, rng)` draws one direction towards the light per
point (points, normals (3, n) float32) and returns a LightSample: the unit
direction `wi`, the free distance a shadow ray must travel (`tmax`), and
`li` = incident radiance / pdf (per unit solid angle), so that a BSDF f gives
the estimate f * li * cos(theta). Light constants are float32 like the
points they meet, so that no batch is promoted to float64.

Photon emission: `power()` is the light's emitted power (3,) [W]; `emit(n, rng)`
returns n photons whose powers sum to it (exactly, for every light but a
non-uniformly scaled spot and multi-coloured emissive meshes, where the sum is
exact in expectation); `emit_toward(n, rng, targets)` aims n photons at a set of
bounding spheres (the caustic map's specular objects), each photon weighted by
1 / pdf so that every path through the targets carries its true power.
"""

from dataclasses import dataclass

import numpy as np

from . import environment
from ..rays import sampling
from .environment import W_COLUMNS, W_FRAME, W_IMAGE, W_MAP, W_RADIANCE, W_ROWS, W_STRENGTH
from ..rays.geometry import FAR, OFFSET_SCALE
from ..rays.sampling import column, dot, take_columns, uniform
from ..scene.records import AreaLight, PointLight, SpotLight, SunLight
from ..surfaces.texels import lookup


@dataclass
class LightSample:
    wi: np.ndarray    # (3, n) unit, from the point towards the light
    tmax: np.ndarray  # (n,) distance that must be unoccluded
    li: np.ndarray    # (3, n) radiance / pdf; zero for samples that carry nothing


def _safe_inverse(x):
    return 1.0 / np.where(x > 0.0, x, np.inf)


def _stop_short(distance, q, magnitude=None):
    """Shadow-ray length (n,) to light points q (3, n) at `distance`, stopped short of them by more than
    a surface offset there: a wall the light touches (a lamp set into the ceiling), or an emissive
    surface itself, must not shadow it. magnitude (n,): coordinates' magnitude there, if larger than q's."""
    m = sampling.abs_max(q) if magnitude is None else np.maximum(sampling.abs_max(q), magnitude)
    return np.maximum(distance - np.float32(4.0 * OFFSET_SCALE) * m, 0.0)


# --- photon emission: shared pieces -------------------------------------------------

@dataclass
class Photons:
    """Emitted photons: (3, n) float32 origins, directions (unit) and powers [W]."""

    origins: np.ndarray
    directions: np.ndarray
    power: np.ndarray


@dataclass
class Targets:
    """Bounding spheres that caustic photons are aimed at: centres (3, J), radii (J,), float64."""

    centers: np.ndarray
    radii: np.ndarray


def _photons(origins, directions, power):
    return Photons(np.array(origins, np.float32), np.array(directions, np.float32), np.array(power, np.float32))


def _pick(weights, u):
    """Index (n,) into the rows of weights (J, n) drawn with probability weights / their column sums."""
    cdf = np.cumsum(weights, axis=0)
    cdf = cdf / cdf[-1]
    return np.minimum((u[None, :] > cdf).sum(axis=0), weights.shape[0] - 1)


def sample_cones(q, targets, rng):
    """Directions (3, n) from points q (3, n) towards the target spheres, and their pdf (n,) per steradian.

    A mixture of the cones the spheres subtend, each chosen in proportion to
    its solid angle; a point inside a sphere uses the whole sphere of
    directions. The pdf sums over every cone a direction lies in.
    """
    q = np.asarray(q, np.float64)
    n = q.shape[1]
    to_c = targets.centers[:, :, None] - q[:, None, :]                      # (3, J, n)
    d2 = np.einsum("ijk,ijk->jk", to_c, to_c)
    r2 = (targets.radii ** 2)[:, None]
    inside = d2 <= r2
    sin2 = np.where(inside, 1.0, r2 / np.maximum(d2, 1e-300))
    cos_max = np.where(inside, -1.0, np.sqrt(np.maximum(0.0, 1.0 - sin2)))
    omega = np.where(inside, 4.0 * np.pi, 2.0 * np.pi * sin2 / (1.0 + np.maximum(cos_max, 0.0)))
    weights = omega / omega.sum(axis=0)
    u = rng.random((3, n))
    j = _pick(weights, u[0])
    cols = np.arange(n)
    axis = to_c[:, j, cols] / np.sqrt(np.maximum(d2[j, cols], 1e-300))
    local = sampling.uniform_cone(u[1], u[2], cos_max[j, cols])
    directions = sampling.to_world(local, np.where(inside[j, cols], np.array([[0.0], [0.0], [1.0]]), axis))
    # every cone that contains the direction adds to the pdf
    cos_to = np.einsum("ijk,ik->jk", to_c, directions) / np.sqrt(np.maximum(d2, 1e-300))
    contains = inside | (cos_to >= cos_max)
    pdf = (weights * contains / omega).sum(axis=0)
    return directions, pdf


def sample_beams(directions, targets, scene_sphere, rng):
    """Origins (3, n) of parallel photons travelling along `directions` (3, n) through the target spheres.

    Each photon starts in the plane perpendicular to its direction, on the
    disk one target sphere casts there (chosen in proportion to the disk's
    area), moved upstream out of the scene's bounding sphere. Returns
    (origins, pdf per unit perpendicular area).
    """
    n = directions.shape[1]
    radii = targets.radii
    weights = np.broadcast_to((radii ** 2 / (radii ** 2).sum())[:, None], (len(radii), n))
    u = rng.random((3, n))
    j = _pick(weights, u[0])
    xy = sampling.uniform_disk(u[1], u[2]) * radii[j]
    t, b = sampling.orthonormal_basis(directions)
    points = targets.centers[:, j] + xy[0] * t + xy[1] * b
    # which disks contain the point (distance to each centre across the beam)
    rel = points[:, None, :] - targets.centers[:, :, None]                   # (3, J, n)
    along = np.einsum("ijk,ik->jk", rel, directions)
    across2 = np.einsum("ijk,ijk->jk", rel, rel) - along ** 2
    contains = across2 <= (radii ** 2)[:, None] * (1.0 + 1e-9)
    pdf = (weights * contains / (np.pi * radii ** 2)[:, None]).sum(axis=0)
    center, radius = scene_sphere
    back = np.einsum("ij,ij->j", points - center[:, None], directions) + 1.01 * radius
    return points - back * directions, pdf


def _whole(scene_sphere):
    """The scene's bounding sphere as the one target: parallel photons that cover the scene."""
    center, radius = scene_sphere
    return Targets(np.asarray(center, np.float64)[:, None], np.array([radius]))


def allocate(total, weights):
    """Split `total` photons in proportion to weights (largest remainders); every positive weight gets one."""
    weights = np.asarray(weights, dtype=np.float64)
    if total <= 0 or not np.any(weights > 0):
        return np.zeros(len(weights), np.int64)
    share = total * weights / weights.sum()
    counts = np.floor(share).astype(np.int64)
    order = np.argsort(-(share - counts), kind="stable")
    counts[order[:int(total - counts.sum())]] += 1
    counts[(weights > 0) & (counts == 0)] = 1
    return counts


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


class Light:
    """What every light at render time offers the two stages; the types below fill it in.

    power()                     emitted power (3,) [W]
    emit(n, rng)                n photons whose powers sum to it (Photons)
    emit_toward(n, rng, targets) n photons aimed at the target spheres, weighted by 1 / pdf
    sample_li(points, normals, rng)  one direction towards the light per point (LightSample)
    visible(origins, directions, tmax)  where rays see the light before tmax: (mask (n,), radiance)
    preprocess(scene_sphere)    told the scene's bounding sphere (centre (3,), radius) before any of these
    emission_center()           (3, 1) where a small light's photons leave from, or None (area, at infinity)

    has_shape: a ray can meet the light (visible() is then defined); camera_visible: the camera sees it.
    """

    name = "light"
    has_shape = False
    camera_visible = False

    def preprocess(self, scene_sphere):
        """Nothing to do by default: only lights at infinity need the scene's size."""

    def emission_center(self):
        return None

    def power(self):
        raise NotImplementedError

    def emit(self, n, rng):
        raise NotImplementedError

    def emit_toward(self, n, rng, targets):
        raise NotImplementedError

    def sample_li(self, points, normals, rng):
        raise NotImplementedError

    def visible(self, origins, directions, tmax):
        raise NotImplementedError(f"{type(self).__name__} cannot be met by a ray (has_shape is False)")


class _AtInfinity(Light):
    """A light beyond the scene (sun, world): its photons cover the scene's bounding sphere."""

    scene_sphere = None     # (centre (3,), radius), given by preprocess

    def preprocess(self, scene_sphere):
        self.scene_sphere = scene_sphere


class _RoundEmitter(Light):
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
        self.has_shape = self.radius > 0.0   # a true point can never be hit by a ray
        self.camera_visible = bool(camera_visible) and self.has_shape
        self.radiance = self.intensity / np.float32(np.pi * self.radius ** 2) if self.has_shape else None

    def emission_center(self):
        return self.position

    def _sample(self, p, rng):
        """(wi, tmax, li before any cone) for points p."""
        to_light = self.position - p
        d2 = dot(to_light, to_light)
        d = np.sqrt(d2)
        r = self.radius
        if r <= 0.0:
            inv = _safe_inverse(d)
            return to_light * inv, _stop_short(d, self.position), self.intensity * (inv * inv)
        axis = to_light * _safe_inverse(d)
        u = uniform(rng, 2, p.shape[1])
        if self.soft:
            # a uniform point on the facing disk: li = L cos_l A / dist^2
            xy = np.float32(r) * sampling.uniform_disk(u[0], u[1])
            t, b = sampling.orthonormal_basis(axis)
            to_q = to_light + xy[0] * t + xy[1] * b
            dist2 = dot(to_q, to_q)
            dist = np.sqrt(dist2)
            wi = to_q * _safe_inverse(dist)
            cos_l = dot(wi, axis)
            return (wi, _stop_short(dist, p + to_q),
                    self.radiance * (cos_l * np.float32(np.pi * r * r) * _safe_inverse(dist2)))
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
        dist = np.where(inside, d, np.maximum(dist, 0.0))
        wi = np.where(inside, axis, wi)
        return wi, _stop_short(dist, p + wi * dist), li

    # photon emission (the direction profile is overridden by Spot)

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
        # The article's point light: rejection sampling of the sphere; a light
        # with a radius emits from its surface, cosine-distributed (Lambertian).
        origins, normal = self._emit_from(n, rng)
        if normal is None:
            directions = sampling.sphere_by_rejection(rng, n)
        else:
            directions = sampling.to_world(sampling.cosine_hemisphere(rng.random(n), rng.random(n)), normal)
        return _photons(origins, directions, np.broadcast_to(self.power()[:, None] / n, (3, n)))

    def emit_toward(self, n, rng, targets):
        origins, normal = self._emit_from(n, rng)
        directions, pdf = sample_cones(origins, targets, rng)
        if normal is None:
            weight = 1.0 / (n * pdf)                       # intensity I per steradian
            return _photons(origins, directions, self.intensity.astype(np.float64) * weight)
        cos = np.maximum(0.0, np.einsum("ij,ij->j", normal, directions))
        area = 4.0 * np.pi * self.radius ** 2
        radiance = self.intensity.astype(np.float64) / (np.pi * self.radius ** 2)
        return _photons(origins, directions, radiance * (cos * area / (n * pdf)))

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

    def visible(self, origins, directions, tmax):
        # the emitter shines on the viewer only as far as the cone reaches it
        mask, radiance = super().visible(origins, directions, tmax)
        return mask, radiance * self.cone(origins)

    def _world_from_local(self):
        return np.linalg.inv(self.local_from_world.astype(np.float64))

    def power(self):
        # I x the solid angle the attenuation weighs: 2 pi (1 - cos_half - smooth / 2)
        # in the light's own (unscaled) frame
        cos_half = np.cos(0.5 * self.spot_size)
        smooth = (1.0 - cos_half) * self.spot_blend
        return 2.0 * np.pi * (1.0 - cos_half - 0.5 * smooth) * self.intensity[:, 0].astype(np.float64)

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
        return _photons(origins, world / stretch, self.power()[:, None] * (jacobian / n))

    def emit_toward(self, n, rng, targets):
        origins = np.broadcast_to(self.position.astype(np.float64), (3, n))
        directions, pdf = sample_cones(origins, targets, rng)
        cone = self.cone(directions.astype(np.float32) + self.position).astype(np.float64)
        return _photons(origins, directions, self.intensity.astype(np.float64) * (cone / (n * pdf)))


class Sun(_AtInfinity):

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
        self.camera_visible = bool(getattr(record, "camera_visible", False)) and self.has_shape
        if self.has_shape:
            self.radiance = column(np.asarray(record.irradiance, np.float64) / (np.pi * np.sin(half) ** 2))

    def visible(self, origins, directions, tmax):
        """Rays that leave the scene (nothing hit before FAR) within the sun's disk see its radiance."""
        seen = (dot(directions, self.toward) >= np.float32(self.cos_max)) & (tmax >= np.float32(0.5 * FAR))
        return seen, self.radiance

    def power(self):
        # the flux into the scene's bounding sphere: radiance x solid angle x pi R^2
        _, radius = self.scene_sphere
        return self.li[:, 0].astype(np.float64) * np.pi * radius ** 2

    def _directions(self, n, rng):
        toward = np.broadcast_to(-self.toward.astype(np.float64), (3, n))
        if self.cos_max >= 1.0:
            return np.array(toward)
        local = sampling.uniform_cone(rng.random(n), rng.random(n), self.cos_max)
        return sampling.to_world(local, np.ascontiguousarray(toward))

    def emit(self, n, rng):
        return self.emit_toward(n, rng, _whole(self.scene_sphere))

    def emit_toward(self, n, rng, targets):
        # Radiance is constant over the sun's cone and directions are drawn
        # uniformly in it, so a photon through area dA across its beam carries
        # E_cone dA with E_cone = L x solid angle.
        directions = self._directions(n, rng)
        origins, pdf = sample_beams(directions, targets, self.scene_sphere, rng)
        return _photons(origins, directions, self.li.astype(np.float64) / (n * pdf))

    def sample_li(self, p, normals, rng):
        n = p.shape[1]
        toward = np.broadcast_to(self.toward, (3, n))
        if self.cos_max < 1.0:
            u = uniform(rng, 2, n)
            wi = sampling.to_world(sampling.uniform_cone(u[0], u[1], np.float32(self.cos_max)), toward)
        else:
            wi = toward
        return LightSample(wi, np.full(n, FAR, np.float32), np.broadcast_to(self.li, (3, n)))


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
        return _photons(origins, directions, self.power()[:, None] * weight)

    def emit_toward(self, n, rng, targets):
        origins = self._points(rng.random((2, n)))
        directions, pdf = sample_cones(origins, targets, rng)
        cos = np.einsum("ij,ij->j", np.broadcast_to(self.normal.astype(np.float64), (3, n)), directions)
        weight = np.maximum(cos, 0.0) * self.spread_factor(cos) * self.area / (n * pdf)
        return _photons(origins, directions, self.radiance.astype(np.float64) * weight)

    def sample_li(self, p, normals, rng):
        to_light = self._points(uniform(rng, 2, p.shape[1])) - p
        d2 = dot(to_light, to_light)
        d = np.sqrt(d2)
        wi = to_light * _safe_inverse(d)
        cos_l = -dot(wi, self.normal)
        g = self.spread_factor(cos_l) * (cos_l * np.float32(self.area)) * _safe_inverse(d2)
        return LightSample(wi, _stop_short(d, p + to_light), self.radiance * g)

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
        return _photons(points, directions, 2.0 * np.pi * radiance * (self._inv_pdf[pick] / n))

    def emit_toward(self, n, rng, targets):
        pick, points, normal, radiance = self._emission_points(n, rng)
        directions, pdf = sample_cones(points, targets, rng)
        cos = np.abs(np.einsum("ij,ij->j", normal, directions))
        return _photons(points, directions, radiance * (cos * self._inv_pdf[pick] / (n * pdf)))

    def sample_li(self, p, normals, rng):
        pick, prim, q, b1, b2 = self._points(uniform(rng, 3, p.shape[1]))
        to_light = q - p
        d2 = dot(to_light, to_light)
        d = np.sqrt(d2)
        wi = to_light * _safe_inverse(d)
        cos_l = np.abs(dot(wi, np.take(self.geometry.normals, prim, axis=1)))
        g = cos_l * self.inv_pdf[pick] * _safe_inverse(d2)
        radiance = np.take(self.radiance, pick, axis=1)
        if self.textured:
            radiance = radiance * self._factors(pick, b1.astype(np.float64), b2.astype(np.float64)).astype(np.float32)
        return LightSample(wi, _stop_short(d, q, self.geometry.magnitude[prim]), radiance * g)


class World(_AtInfinity):
    """The world's light: a constant background radiance, sampled cosine-weighted around the shading
    normal, or an equirectangular image (scene.Environment), sampled half by its table and half by the
    cosine (environment.py, direct.sample_light)."""

    name = "world"
    camera_visible = False  # the camera sees the world where its rays miss everything

    def __init__(self, radiance, env=None, textures=None):
        self.radiance = column(radiance)
        self.row = np.zeros(24)
        self.row[W_RADIANCE:W_RADIANCE + 3] = self.radiance[:, 0]
        self.tables = None
        if env is None:
            self.flux_density = self.radiance[:, 0].astype(np.float64) * 4.0 * np.pi
            return
        pixels = textures.linear_pixels(env.image)
        strength = np.asarray(env.strength, np.float64)
        interpolated = textures.info[env.image, 3] != 0          # not CLOSEST
        marginal, conditional = environment.importance(pixels, strength, interpolated)
        rows, columns = conditional.shape[0], conditional.shape[1] - 1
        self.row[W_MAP], self.row[W_IMAGE] = 1.0, env.image
        self.row[W_STRENGTH:W_STRENGTH + 3] = strength
        self.row[W_FRAME:W_FRAME + 9] = np.asarray(env.frame, np.float64).reshape(9)
        self.row[W_COLUMNS], self.row[W_ROWS] = columns, rows
        self.tables = (np.ascontiguousarray(textures.info, np.int64), np.ascontiguousarray(textures.texels),
                       np.ascontiguousarray(textures.bytes), marginal, conditional)
        # the radiance integrated over all directions
        self.flux_density = environment.integral(pixels, strength)

    def radiance_from(self, directions):
        """(3, n) float64: the radiance arriving from directions (3, n)."""
        directions = np.ascontiguousarray(directions, np.float64)
        if self.tables is None:
            return np.broadcast_to(self.radiance.astype(np.float64), directions.shape).copy()
        out = np.empty_like(directions)
        environment.radiance_of(self.row, self.tables, directions, out)
        return out

    def power(self):
        # the flux into the scene's bounding sphere from every direction: (integral of L over directions) pi R^2
        _, radius = self.scene_sphere
        return self.flux_density * np.pi * radius ** 2

    def emit(self, n, rng):
        return self.emit_toward(n, rng, _whole(self.scene_sphere))

    def emit_toward(self, n, rng, targets):
        if self.tables is None:
            directions = sampling.uniform_sphere(rng.random(n), rng.random(n))
            origins, pdf = sample_beams(directions, targets, self.scene_sphere, rng)
            return _photons(origins, directions, self.radiance.astype(np.float64) * (4.0 * np.pi / (n * pdf)))
        # towards the bright parts of the image: a direction to the world by the table, the photon travels
        # the other way, weighted by L / (pdf of the direction x pdf across the beam)
        toward, p_direction = np.empty((3, n)), np.empty(n)
        environment.draw_many(self.row, self.tables, rng.random((2, n)), toward, p_direction)
        origins, p_beam = sample_beams(-toward, targets, self.scene_sphere, rng)
        weight = np.where(p_direction > 0.0, 1.0 / (n * np.maximum(p_direction, 1e-300) * p_beam), 0.0)
        return _photons(origins, -toward, self.radiance_from(toward) * weight)

    def sample_li(self, p, normals, rng):
        n = p.shape[1]
        u = uniform(rng, 2, n)
        if self.tables is None:
            local = sampling.cosine_hemisphere(u[0], u[1])
            # li = L / pdf = L pi / cos; the cos cancels against the receiver's
            scale = np.where(local[2] > 1e-7, np.float32(np.pi) * _safe_inverse(local[2]), 0.0).astype(np.float32)
            return LightSample(sampling.to_world(local, normals), np.full(n, FAR, np.float32), self.radiance * scale)
        raise NotImplementedError("the world's image is sampled by the compiled direct.sample_light alone")


_RUNTIME = {PointLight: Point, SpotLight: Spot, SunLight: Sun, AreaLight: Area}


def scene_sphere(scene):
    """(centre (3,), radius) of a sphere around the scene's geometry; a unit sphere for an empty scene."""
    lo, hi = scene.bounds()
    center = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    return center, (radius if radius > 0.0 else 1.0)


def build_lights(scene, geometry):
    """The runtime lights of a validated scene: its light records, emissive triangles, the world."""
    lights = [_RUNTIME[type(record)](record) for record in scene.lights]
    prims = scene.emissive_triangles()
    if len(prims):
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
            there[m] *= float(np.clip(mean @ environment.LUMINANCE, 0.0, 1.0))
        radiance = mats.emission[material] * there[material, None]
        glowing = np.flatnonzero(radiance.max(axis=1) > 0.0)
        if len(glowing):
            lights.append(EmissiveTriangles(geometry, prims[glowing], radiance[glowing], scene.textures,
                                            images[glowing], None if corners is None else corners[glowing]))
    if scene.environment is not None:
        lights.append(World(scene.world, scene.environment, scene.textures))
    elif np.any(np.asarray(scene.world) > 0.0):
        lights.append(World(scene.world))
    sphere = scene_sphere(scene)
    for light in lights:
        light.preprocess(sphere)
    return lights
