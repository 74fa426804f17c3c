"""The Light interface: what every light at render time answers, and the registry from scene records to lights.

Every light answers the same calls, whatever its type (one module each: point.py, spot.py, sun.py, area.py,
emissive.py, world.py):

    power()                      emitted power (3,) [W]
    emit(n, rng)                 n photons whose powers sum to it (emission.Photons): exactly, for every
                                 light but a non-uniformly scaled spot and multi-coloured emissive meshes,
                                 where the sum is exact in expectation
    emit_toward(n, rng, targets) n photons aimed at the target spheres (emission.Targets), weighted by 1 / pdf
    preprocess(scene_sphere)     told the scene's bounding sphere (centre (3,), radius) before any of these
    direct_row(row)              writes its row of the compiled direct-light table, returns its kind
    direct_tables()              the tables beyond its row that the compiled sampling reads (DirectTables)
    emission_center()            (3, 1) where a small light's photons leave from, or None

and has these properties: `name`; `has_shape` (a ray can meet it: the compiled light_seen answers what the
ray sees), `camera_visible` (the camera sees it), `background` (rays that leave the scene see its
`radiance_from(directions)`: the world). Photon aiming (photons/aiming.py) asks further, with defaults here
for lights it does not aim: `at_infinity` (then `scene_sphere`, `travel_cone`, `radiance_along`),
`aimed_by_direction` (then `intensity`, `profile`, `photon_origins`), and of both `pilot_directions` and
`direction_density`.

Direct light is sampled, and what rays see of a light is judged, in compiled code (lights/direct.py) that
dispatches on the light's kind and reads its row: a new light type whose sampling is one of the existing
kinds' (a point light in other units, a disk built from the area kind) needs only its own module, which
subclasses Light, writes that kind's row and registers itself (`register`) for its record type (a
scene.records.LightRecord, which validates and moves itself), and is imported where the scene's lights are
built (build.py; tests/core/test_light_types.py shows one). A light with a sampling of its own needs a
compiled sampler for a new kind in direct.py (sample_light, light_seen and their dispatch). Its numpy statement, the brute-force reference the compiled code is tested against,
lives in tests/core/light_reference.py.

Units follow Blender and Cycles, so that a scene is as bright in both; each type's module says its own.
Light constants are float32 like the points they meet, so that no batch is promoted to float64.
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

# record type -> the runtime light type built from it (each light module adds its own)
RUNTIME = {}


def register(record_type):
    """Class decorator: the light type that scene records of `record_type` become (Light(record))."""
    def add(light_type):
        if record_type in RUNTIME:
            raise ValueError(f"{record_type.__name__} already becomes {RUNTIME[record_type].__name__}")
        RUNTIME[record_type] = light_type
        return light_type
    return add


def runtime(record):
    """The runtime light of a scene's light record."""
    light_type = RUNTIME.get(type(record))
    if light_type is None:
        raise TypeError(f"no light type is registered for {type(record).__name__} records")
    return light_type(record)


@dataclass(frozen=True)
class DirectTables:
    """What the compiled direct light reads of a light beyond its row (None: nothing): the emissive triangles'
    pick table (cdf, prims, inv_pdf, radiance, images, corners), the world image's tables, the scene's
    textures an emission texture reads."""

    emissive: tuple = None
    environment: tuple = None
    textures: object = None


class Cone(NamedTuple):
    """The cone a sun's photons travel in: its axis (3, 1), cos of its half angle, its solid angle (1 for a
    single direction)."""

    axis: np.ndarray
    cos_max: float
    solid_angle: float


class Light:
    """What every light offers the stages; the types fill it in (the module's docstring lists the calls)."""

    name = "light"
    has_shape = False
    camera_visible = False
    background = False
    at_infinity = False
    aimed_by_direction = False
    intensity = None        # (3, 1) [W/sr]: a small light's radiant intensity (aimed_by_direction)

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

    def direct_row(self, row):
        """Write the light's constants into its row (direct.ROW,) float64 of the compiled table (the layout of
        its kind, direct.R_* and the like); return its kind (direct.POINT, ...)."""
        raise TypeError(f"no compiled sampling for lights of type {type(self).__name__}")

    def direct_tables(self):
        return None

    def radiance_from(self, directions):
        """(3, n) float64: the radiance a ray leaving the scene along directions (3, n) sees (background)."""
        raise NotImplementedError(f"{type(self).__name__} is no background")

    # --- photon aiming (photons/aiming.py)

    @property
    def travel_cone(self):
        """For a light at infinity: the Cone its photons travel in (a sun's), or None when they come from every
        direction (the world)."""
        return None

    def pilot_directions(self, n, rng):
        """Directions (3, n) float64 that photons travel along, drawn as the light draws them."""
        raise NotImplementedError(f"{type(self).__name__} is not aimed")

    def direction_density(self, d):
        """(n,) float64: the density per steradian with which pilot_directions draws directions d (3, n)."""
        raise NotImplementedError(f"{type(self).__name__} is not aimed")

    def radiance_along(self, d):
        """(3, n) float64: for a light at infinity, the radiance photons travelling along d (3, n) carry (per
        unit of direction_density's measure)."""
        raise NotImplementedError(f"{type(self).__name__} is not at infinity")

    def profile(self, d):
        """(n,) float64: a small light's intensity along directions d (3, n), as a factor of its intensity."""
        raise NotImplementedError(f"{type(self).__name__} is not aimed by direction")

    def photon_origins(self, d, rng):
        """(origins (3, n) float64, weight factor) of photons leaving a small light along directions d (3, n)."""
        raise NotImplementedError(f"{type(self).__name__} is not aimed by direction")


class AtInfinity(Light):
    """A light beyond the scene (sun, world): its photons cover the scene's bounding sphere."""

    at_infinity = True
    scene_sphere = None     # (centre (3,), radius), given by preprocess

    def preprocess(self, scene_sphere):
        self.scene_sphere = scene_sphere
