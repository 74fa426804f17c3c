"""scene.photon_map: the render settings as a PropertyGroup, and to_settings() for the core.

Defaults come from the core's Settings dataclass, so there is one place that
says what a fresh scene renders with.
"""

import bpy
from bpy.props import FloatProperty, IntProperty, PointerProperty

from ..core.scene import Settings

_D = Settings()


class PhotonMapSettings(bpy.types.PropertyGroup):
    global_photons: IntProperty(
        name="Global Photons", default=_D.global_photons, min=0, soft_max=10_000_000,
        description="Photons emitted from the lights for the global photon map (indirect light)")
    caustic_photons: IntProperty(
        name="Caustic Photons", default=_D.caustic_photons, min=0, soft_max=10_000_000,
        description="Photons emitted towards specular surfaces for the caustic map "
                    "(not traced when nothing in the scene can focus light)")
    global_gather: IntProperty(
        name="Global Gather", default=_D.global_gather, min=1, soft_max=1000,
        description="Nearest photons per radiance estimate in the global map")
    caustic_gather: IntProperty(
        name="Caustic Gather", default=_D.caustic_gather, min=1, soft_max=1000,
        description="Nearest photons per radiance estimate in the caustic map")
    max_radius: FloatProperty(
        name="Max Radius", default=_D.max_radius, min=0.0, soft_max=10.0, subtype="DISTANCE", unit="LENGTH",
        description="Largest photon search radius in scene units (metres); 0 chooses it from the scene's size")
    final_gather_rays: IntProperty(
        name="Final Gather Rays", default=_D.final_gather_rays, min=0, soft_max=1024,
        description="Rays per shading point gathering indirect light; 0 reads the global map directly")
    samples: IntProperty(
        name="Samples", default=_D.samples, min=1, soft_max=4096,
        description="Camera samples per pixel")
    max_depth: IntProperty(
        name="Max Depth", default=_D.max_depth, min=1, soft_max=64,
        description="Longest photon path, and longest chain of specular bounces from the camera (bounces)")
    seed: IntProperty(
        name="Seed", default=_D.seed, min=0,
        description="Random seed: the same seed gives the same image, whatever the number of threads")


SETTING_NAMES = tuple(PhotonMapSettings.__annotations__)


def to_settings(scene):
    """The core Settings for a Blender scene."""
    pm = scene.photon_map
    values = {name: getattr(pm, name) for name in SETTING_NAMES}
    return Settings(filter_width=float(scene.render.filter_size), **values)


def register():
    bpy.utils.register_class(PhotonMapSettings)
    bpy.types.Scene.photon_map = PointerProperty(type=PhotonMapSettings, name="Photon Map")


def unregister():
    del bpy.types.Scene.photon_map
    bpy.utils.unregister_class(PhotonMapSettings)
