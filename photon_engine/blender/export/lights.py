"""Blender lights -> the core's light records (point, spot, sun, area), in Blender's units."""

import math
from dataclasses import replace

import numpy as np

from ...core.scene.records import AreaLight, PointLight, SpotLight, SunLight


def convert_light(obj, matrix, warnings):
    """The core record of a Blender light, in Blender's units (see core/lights.py for what they mean)."""
    light = obj.data
    color = np.array(light.color[:3], dtype=np.float64)
    if getattr(light, "use_temperature", False):
        color = color * np.array(light.temperature_color[:3], dtype=np.float64)
    power = color * float(light.energy) * 2.0 ** float(getattr(light, "exposure", 0.0))
    normalize = bool(getattr(light, "normalize", True))
    visible = bool(getattr(obj, "visible_camera", False))
    position = matrix[:3, 3].copy()
    axis_z = matrix[:3, 2]
    down = -axis_z / max(np.linalg.norm(axis_z), 1e-300)
    if light.type in ("POINT", "SPOT"):
        radius = float(light.shadow_soft_size)
        soft = bool(getattr(light, "use_soft_falloff", True))
        if not normalize:
            # Unnormalised, Blender's power is the radiance x pi of the light's
            # surface (of a point: intensity x pi); express it as a power.
            power = power * (4.0 * np.pi * radius * radius if radius > 0.0 else 4.0)
        if light.type == "POINT":
            return PointLight(obj.name, position, power, radius, soft, visible)
        try:
            local_from_world = np.linalg.inv(matrix[:3, :3])
        except np.linalg.LinAlgError:
            warnings.append(f"Light '{obj.name}': the spot's object is scaled to zero; skipped")
            return None
        return SpotLight(obj.name, position, power, down, float(light.spot_size), float(light.spot_blend),
                         radius, soft, visible, local_from_world)
    if light.type == "SUN":
        angle = float(light.angle)
        if not normalize and angle > 0.0:
            # Unnormalised, the strength is the sun's radiance.
            power = power * np.pi * np.sin(0.5 * angle) ** 2
        return SunLight(obj.name, down, power, angle)
    if light.type == "AREA":
        shape = light.shape
        size_x = float(light.size)
        size_y = float(light.size_y) if shape in ("RECTANGLE", "ELLIPSE") else size_x
        record = AreaLight(obj.name, position, 0.5 * size_x * matrix[:3, 0], 0.5 * size_y * matrix[:3, 1], down,
                           power, "ELLIPSE" if shape in ("DISK", "ELLIPSE") else "RECTANGLE",
                           float(getattr(light, "spread", math.pi)), visible)
        if not normalize:
            # Unnormalised, the power is per square metre of light.
            record = replace(record, power=power * record.area)
        return record
    warnings.append(f"Light '{obj.name}': light type {light.type} is not supported; skipped")
    return None
