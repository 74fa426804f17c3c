"""The scene's world -> the core's background: its constant radiance, or its image (read or baked by
materials.world_light) registered with the builder, and a baked sky's sun disc as a sun light."""

import numpy as np

from ...core.scene.records import Environment, SunLight
from ..materials import world_light


def convert(scene, builder, images, warnings):
    """(constant background radiance (3,), core Environment or None, the sun disc's SunLight or None)."""
    world, image = world_light(scene.world, warnings, images, scene.photon_map.world_resolution)
    if image is None:
        return world, None, None
    index = builder.texture(image.key, image.pixels, image.interpolation, "REPEAT", name=image.name,
                            encoding=image.encoding)
    environment = Environment(index, image.strength, image.frame)
    sun = None
    if image.sun is not None:
        toward, size, irradiance = image.sun
        sun = SunLight(f"{scene.world.name} (sun disc)", -np.asarray(toward, np.float64),
                       np.asarray(irradiance, np.float64), float(size), camera_visible=True)
    return world, environment, sun
