"""The renderer itself: compiled kernels and Embree, no Blender. `render(scene, settings)` returns every pass.

The names below load their modules when first used, so that importing a
light module of the core (rendering.film, scene) loads neither numba nor Embree.
"""

import importlib

_EXPORTS = {
    "render": "rendering.driver", "prepare_kernels": "rendering.driver",
    "RenderResult": "rendering.result", "Cancelled": "rendering.result",
    **{name: "scene.records" for name in ("Scene", "Settings", "Camera", "Materials", "MaterialRow", "PointLight",
                                          "SpotLight", "SunLight", "AreaLight", "Environment", "SceneBuilder",
                                          "SceneError", "SettingsError", "default_material", "empty_scene", "validate")},
}

__all__ = list(_EXPORTS)


def __getattr__(name):
    module = _EXPORTS.get(name)
    if module is None:   # a package of the core (core.rendering, ...)
        try:
            return importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as error:
            if error.name != f"{__name__}.{name}":
                raise                # the module exists but needs something missing
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value
