"""The render's lights from a validated scene: each light record as the type registered for it, the emissive
triangles, the world; each told the scene's bounding sphere.

Every light type's module is imported here, so that it registers itself for its record type (base.register).
"""

import numpy as np

from . import area, point, spot, sun  # noqa: F401  (each registers its record type)
from .base import runtime
from .emissive import EmissiveTriangles
from .world import World


def scene_sphere(scene):
    """(centre (3,), radius) of a sphere around the scene's geometry; a unit sphere for an empty scene."""
    lo, hi = scene.bounds()
    center = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    return center, (radius if radius > 0.0 else 1.0)


def build_lights(scene, geometry):
    """The runtime lights of a validated scene: its light records, emissive triangles, the world."""
    lights = [runtime(record) for record in scene.lights]
    lights += [light for light in (EmissiveTriangles.of_scene(scene, geometry), World.of_scene(scene))
               if light is not None]
    sphere = scene_sphere(scene)
    for light in lights:
        light.preprocess(sphere)
    return lights
