"""The renderer itself: numpy and Embree, no Blender. `render(scene, settings)` returns every pass."""

from .integrator import Cancelled, RenderResult, render
from .scene import (AreaLight, Camera, Materials, PointLight, Scene, SceneBuilder, SceneError, Settings, SettingsError,
                    SpotLight, SunLight, default_material, empty_scene, validate)

__all__ = ["render", "RenderResult", "Cancelled", "Scene", "Settings", "Camera", "Materials", "PointLight",
           "SpotLight", "SunLight", "AreaLight", "SceneBuilder", "SceneError", "SettingsError", "default_material",
           "empty_scene", "validate"]
