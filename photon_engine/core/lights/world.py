"""The world's light: a constant background radiance from every direction, or an equirectangular image times
its strength (environment.py); its photons cover the scene's bounding sphere in parallel beams."""

import numpy as np

from ..rays import sampling
from ..rays.sampling import column
from . import environment
from .base import AtInfinity, DirectTables
from .direct import ROW, WORLD
from .emission import photons, sample_beams, whole
from .environment import W_COLUMNS, W_FRAME, W_IMAGE, W_MAP, W_RADIANCE, W_ROWS, W_STRENGTH


class World(AtInfinity):
    """The world's light: a constant background radiance, sampled cosine-weighted around the shading
    normal, or an equirectangular image (scene.Environment), sampled half by its table and half by the
    cosine (environment.py, direct.sample_light)."""

    name = "world"
    camera_visible = False  # the camera sees the world where its rays miss everything
    background = True

    def __init__(self, radiance, env=None, textures=None):
        self.radiance = column(radiance)
        self.row = np.zeros(ROW)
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

    @classmethod
    def of_scene(cls, scene):
        """The scene's world as a light: its image, or its constant colour; None for a black world."""
        if scene.environment is not None:
            return cls(scene.world, scene.environment, scene.textures)
        if np.any(np.asarray(scene.world) > 0.0):
            return cls(scene.world)
        return None

    def direct_row(self, row):
        row[:] = self.row
        return WORLD

    def direct_tables(self):
        return DirectTables(environment=self.tables)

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
        return self.emit_toward(n, rng, whole(self.scene_sphere))

    def emit_toward(self, n, rng, targets):
        if self.tables is None:
            directions = sampling.uniform_sphere(rng.random(n), rng.random(n))
            origins, pdf = sample_beams(directions, targets, self.scene_sphere, rng)
            return photons(origins, directions, self.radiance.astype(np.float64) * (4.0 * np.pi / (n * pdf)))
        # towards the bright parts of the image: a direction to the world by the table, the photon travels
        # the other way, weighted by L / (pdf of the direction x pdf across the beam)
        toward, p_direction = np.empty((3, n)), np.empty(n)
        environment.draw_many(self.row, self.tables, rng.random((2, n)), toward, p_direction)
        origins, p_beam = sample_beams(-toward, targets, self.scene_sphere, rng)
        weight = np.where(p_direction > 0.0, 1.0 / (n * np.maximum(p_direction, 1e-300) * p_beam), 0.0)
        return photons(origins, -toward, self.radiance_from(toward) * weight)

    # --- photon aiming: directions by the image's table, or uniform on the sphere

    def pilot_directions(self, n, rng):
        if self.tables is None:
            return sampling.uniform_sphere(rng.random(n), rng.random(n))
        toward, p = np.empty((3, n)), np.empty(n)
        environment.draw_many(self.row, self.tables, rng.random((2, n)), toward, p)
        return -toward

    def direction_density(self, d):
        if self.tables is None:
            return np.full(d.shape[1], 1.0 / (4.0 * np.pi))
        out = np.empty(d.shape[1])
        environment.density_of(self.row, self.tables, np.ascontiguousarray(-d), out)
        return out

    def radiance_along(self, d):
        return self.radiance_from(-d)
