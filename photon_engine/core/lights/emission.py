"""Photon emission's shared pieces: the photons a light emits, the spheres caustic photons are aimed at, cones
and parallel beams through those spheres, and the split of a photon count among the lights.

Every light's `emit(n, rng)` returns n photons whose powers sum to its power; `emit_toward(n, rng, targets)`
aims n photons at a set of bounding spheres (the caustic map's specular objects), each photon weighted by
1 / pdf so that every path through the targets carries its true power (lights/base.py).
"""

from dataclasses import dataclass

import numpy as np

from ..rays import sampling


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


def photons(origins, directions, power):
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


def whole(scene_sphere):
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
