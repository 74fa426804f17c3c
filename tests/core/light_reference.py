"""Each light type's direct-light rules in numpy: the brute-force reference the compiled direct light
(core/lights/direct.py: sample_light, light_seen) is tested against.

`sample_li(light, points, normals, rng)` draws one direction towards the light per point (points, normals
(3, n) float32) and returns a LightSample: the unit direction `wi`, the free distance a shadow ray must
travel (`tmax`), and `li` = incident radiance / pdf (per unit solid angle), so that a BSDF f gives the
estimate f * li * cos(theta). `visible(light, origins, directions, tmax)` is where rays see a light with a
shape before tmax: (mask (n,), radiance (3, 1) or (3, n)).
"""

from dataclasses import dataclass

import numpy as np

from photon_engine.core.lights.area import Area, safe_inverse
from photon_engine.core.lights.emissive import EmissiveTriangles
from photon_engine.core.lights.point import Point
from photon_engine.core.lights.spot import Spot
from photon_engine.core.lights.sun import Sun
from photon_engine.core.lights.world import World
from photon_engine.core.rays import sampling
from photon_engine.core.rays.geometry import FAR, OFFSET_SCALE
from photon_engine.core.rays.sampling import dot, uniform


@dataclass
class LightSample:
    wi: np.ndarray    # (3, n) unit, from the point towards the light
    tmax: np.ndarray  # (n,) distance that must be unoccluded
    li: np.ndarray    # (3, n) radiance / pdf; zero for samples that carry nothing


def stop_short(distance, q, magnitude=None):
    """Shadow-ray length (n,) to light points q (3, n) at `distance`, stopped short of them by more than
    a surface offset there: a wall the light touches (a lamp set into the ceiling), or an emissive
    surface itself, must not shadow it. magnitude (n,): coordinates' magnitude there, if larger than q's."""
    m = sampling.abs_max(q) if magnitude is None else np.maximum(sampling.abs_max(q), magnitude)
    return np.maximum(distance - np.float32(4.0 * OFFSET_SCALE) * m, 0.0)


def _round(light, p, rng):
    """A point or spot light's (wi, tmax, li before any cone) for points p."""
    to_light = light.position - p
    d2 = dot(to_light, to_light)
    d = np.sqrt(d2)
    r = light.radius
    if r <= 0.0:
        inv = safe_inverse(d)
        return to_light * inv, stop_short(d, light.position), light.intensity * (inv * inv)
    axis = to_light * safe_inverse(d)
    u = uniform(rng, 2, p.shape[1])
    if light.soft:
        # a uniform point on the facing disk: li = L cos_l A / dist^2
        xy = np.float32(r) * sampling.uniform_disk(u[0], u[1])
        t, b = sampling.orthonormal_basis(axis)
        to_q = to_light + xy[0] * t + xy[1] * b
        dist2 = dot(to_q, to_q)
        dist = np.sqrt(dist2)
        wi = to_q * safe_inverse(dist)
        cos_l = dot(wi, axis)
        return (wi, stop_short(dist, p + to_q),
                light.radiance * (cos_l * np.float32(np.pi * r * r) * safe_inverse(dist2)))
    # a sphere: uniform in the cone it subtends; li = L x solid angle, with
    # 1 - cos_max written as sin^2 / (1 + cos_max) to keep small spheres precise
    inside = d <= r
    sin2 = np.where(inside, np.float32(1.0), np.float32(r * r) * safe_inverse(d2))
    cos_max = np.sqrt(np.maximum(0.0, 1.0 - sin2))
    local = sampling.uniform_cone(u[0], u[1], cos_max)
    wi = sampling.to_world(local, axis)
    cos_t = local[2]
    dist = d * cos_t - np.sqrt(np.maximum(0.0, r * r - d2 * (1.0 - cos_t * cos_t)))
    li = light.radiance * ((2.0 * np.pi) * sin2 / (1.0 + cos_max))
    # a point inside the sphere sees the light as a point at its centre
    li = np.where(inside, light.intensity * safe_inverse(d2), li)
    dist = np.where(inside, d, np.maximum(dist, 0.0))
    wi = np.where(inside, axis, wi)
    return wi, stop_short(dist, p + wi * dist), li


def _point_li(light, p, normals, rng):
    return LightSample(*_round(light, p, rng))


def _spot_li(light, p, normals, rng):
    wi, dist, li = _round(light, p, rng)
    return LightSample(wi, dist, li * light.cone(p))


def _sun_li(light, p, normals, rng):
    n = p.shape[1]
    toward = np.broadcast_to(light.toward, (3, n))
    if light.cos_max < 1.0:
        u = uniform(rng, 2, n)
        wi = sampling.to_world(sampling.uniform_cone(u[0], u[1], np.float32(light.cos_max)), toward)
    else:
        wi = toward
    return LightSample(wi, np.full(n, FAR, np.float32), np.broadcast_to(light.li, (3, n)))


def _area_li(light, p, normals, rng):
    to_light = light._points(uniform(rng, 2, p.shape[1])) - p
    d2 = dot(to_light, to_light)
    d = np.sqrt(d2)
    wi = to_light * safe_inverse(d)
    cos_l = -dot(wi, light.normal)
    g = light.spread_factor(cos_l) * (cos_l * np.float32(light.area)) * safe_inverse(d2)
    return LightSample(wi, stop_short(d, p + to_light), light.radiance * g)


def _emissive_li(light, p, normals, rng):
    pick, prim, q, b1, b2 = light._points(uniform(rng, 3, p.shape[1]))
    to_light = q - p
    d2 = dot(to_light, to_light)
    d = np.sqrt(d2)
    wi = to_light * safe_inverse(d)
    cos_l = np.abs(dot(wi, np.take(light.geometry.normals, prim, axis=1)))
    g = cos_l * light.inv_pdf[pick] * safe_inverse(d2)
    radiance = np.take(light.radiance, pick, axis=1)
    if light.textured:
        radiance = radiance * light._factors(pick, b1.astype(np.float64), b2.astype(np.float64)).astype(np.float32)
    return LightSample(wi, stop_short(d, q, light.geometry.magnitude[prim]), radiance * g)


def _world_li(light, p, normals, rng):
    """The constant world, cosine-weighted about the shading normal (its image is sampled by the compiled
    direct light alone)."""
    n = p.shape[1]
    u = uniform(rng, 2, n)
    if light.tables is not None:
        raise NotImplementedError("the world's image is sampled by the compiled direct.sample_light alone")
    local = sampling.cosine_hemisphere(u[0], u[1])
    # li = L / pdf = L pi / cos; the cos cancels against the receiver's
    scale = np.where(local[2] > 1e-7, np.float32(np.pi) * safe_inverse(local[2]), 0.0).astype(np.float32)
    return LightSample(sampling.to_world(local, normals), np.full(n, FAR, np.float32), light.radiance * scale)


SAMPLE_LI = {Point: _point_li, Spot: _spot_li, Sun: _sun_li, Area: _area_li, EmissiveTriangles: _emissive_li,
             World: _world_li}


def sample_li(light, points, normals, rng):
    return SAMPLE_LI[type(light)](light, points, normals, rng)


def _round_seen(light, origins, directions, tmax):
    oc = light.position - origins
    along = dot(oc, directions)
    oc2 = dot(oc, oc)
    miss2 = oc2 - along * along  # squared distance of the centre from the ray
    if light.soft:
        # the disk faces the ray's origin and passes through the centre
        t = oc2 * safe_inverse(along)
    else:
        t = along - np.sqrt(np.maximum(light.radius ** 2 - miss2, 0.0))
    return (miss2 <= light.radius ** 2) & (along > 0.0) & (t < tmax), light.radiance


def _spot_seen(light, origins, directions, tmax):
    # the emitter shines on the viewer only as far as the cone reaches it
    mask, radiance = _round_seen(light, origins, directions, tmax)
    return mask, radiance * light.cone(origins)


def _sun_seen(light, origins, directions, tmax):
    """Rays that leave the scene (nothing hit before FAR) within the sun's disk see its radiance."""
    seen = (dot(directions, light.toward) >= np.float32(light.cos_max)) & (tmax >= np.float32(0.5 * FAR))
    return seen, light.radiance


def _area_seen(light, origins, directions, tmax):
    denom = dot(directions, light.normal)
    # only the emitting side is seen: the ray runs against the normal
    front = denom < 0.0
    t = dot(origins - light.center, light.normal) * safe_inverse(-denom)
    q = origins + t * directions - light.center
    x = dot(q, light.half_u) / float((light.half_u ** 2).sum())
    y = dot(q, light.half_v) / float((light.half_v ** 2).sum())
    inside = (x * x + y * y <= 1.0) if light.shape == "ELLIPSE" else (np.abs(x) <= 1.0) & (np.abs(y) <= 1.0)
    seen = front & inside & (t > 0.0) & (t < tmax)
    return seen, light.radiance * light.spread_factor(-denom)


VISIBLE = {Point: _round_seen, Spot: _spot_seen, Sun: _sun_seen, Area: _area_seen}


def visible(light, origins, directions, tmax):
    return VISIBLE[type(light)](light, origins, directions, tmax)
