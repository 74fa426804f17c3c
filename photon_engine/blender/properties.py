"""scene.photon_map and view_layer.photon_map: the settings as PropertyGroups; to_settings() for the core.

Defaults come from the core's Settings dataclass, so there is one place that
says what a fresh scene renders with. PRESETS are data: a name, a tooltip and
the values it sets.
"""

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from ..core.rendering import film
from ..core.scene.records import Settings

_D = Settings()


class PhotonMapSettings(bpy.types.PropertyGroup):
    global_photons: IntProperty(
        name="Global Photons", default=_D.global_photons, min=0, soft_max=10_000_000,
        description="Photons emitted from the lights for the global photon map, which gives indirect light "
                    "(a count; the map stores 35 bytes per photon it keeps)")
    caustic_photons: IntProperty(
        name="Caustic Photons", default=_D.caustic_photons, min=0, soft_max=10_000_000,
        description="Photons emitted towards mirrors and glass for the caustic map (a count; not traced when "
                    "nothing in the scene can focus light)")
    global_gather: IntProperty(
        name="Global Gather", default=_D.global_gather, min=1, soft_max=1000,
        description="Nearest photons per estimate of irradiance from the global map (a count: more is smoother "
                    "and blurrier)")
    caustic_gather: IntProperty(
        name="Caustic Gather", default=_D.caustic_gather, min=1, soft_max=1000,
        description="Nearest photons per estimate from the caustic map (a count: more is smoother, fewer is "
                    "sharper)")
    importance: BoolProperty(
        name="Photons Where Seen", default=_D.importance,
        description="Find first, by paths from the camera, the surfaces it sees and those its final gather "
                    "reaches: lights aim their photons there, and photons that land elsewhere are mostly not "
                    "kept. Animations place them for every frame's camera. Off: photons cover the whole scene")
    max_radius: FloatProperty(
        name="Max Radius", default=_D.max_radius, min=0.0, soft_max=10.0, subtype="DISTANCE", unit="LENGTH",
        description="Largest photon search radius, in scene units; 0 chooses a tenth of the radius of what "
                    "the camera sees (with Photons Where Seen; else of the whole scene)")
    final_gather_rays: IntProperty(
        name="Final Gather Rays", default=_D.final_gather_rays, min=0, soft_max=1024,
        description="Rays per camera sample gathering indirect light from other surfaces (a count); 0 reads "
                    "the global map directly, fast but blotchy")
    passes: IntProperty(
        name="Passes", default=_D.passes, min=0, soft_max=256, max=4096,
        description="Photon passes (a count): each traces fresh photons, reads them with a smaller gathering "
                    "radius and adds Samples per pixel, so that the image converges as passes grow; 1 is the "
                    "classic method, 0 renders until the time limit")
    time_limit: FloatProperty(
        name="Time Limit", default=_D.time_limit, min=0.0, soft_max=3600.0, subtype="TIME_ABSOLUTE", unit="TIME_ABSOLUTE",
        description="Longest time a render takes (seconds): no pass starts that would end after it; 0 sets "
                    "no limit")
    samples: IntProperty(
        name="Samples", default=_D.samples, min=1, soft_max=4096,
        description="Camera samples per pixel in each pass (a count)")
    max_depth: IntProperty(
        name="Max Depth", default=_D.max_depth, min=1, soft_max=64,
        description="Longest chain of mirror and glass bounces from the camera (bounces); photon paths end "
                    "by Russian roulette")
    seed: IntProperty(
        name="Seed", default=_D.seed, min=0,
        description="Random seed (an integer): the same seed gives the same image, whatever the number of "
                    "threads")
    world_resolution: IntProperty(
        name="World Resolution", default=1024, min=64, soft_max=4096, max=16384,
        description="Width in pixels of the equirectangular image into which Cycles renders a world that "
                    "Photon Map does not read node by node (a Sky Texture, a procedural background); its "
                    "height is half of it")
    bake_resolution: IntProperty(
        name="Bake Resolution", default=512, min=0, soft_max=2048, max=8192,
        description="Width and height in pixels of the image into which Cycles bakes an input a material "
                    "drives by nodes Photon Map does not read (a procedural texture), on each object's active "
                    "UV map; 0 renders such inputs with the socket's own value")
    cache_maps: BoolProperty(
        name="Save Photon Maps", default=False,
        description="Save the photon maps to files in the cache directory and read them back while nothing "
                    "they depend on changes (geometry, materials, lights, world, photon settings), so that "
                    "frames rendered one by one, on one machine or many, trace photons once")
    cache_directory: StringProperty(
        name="Cache Directory", default="//photon_maps", subtype="DIR_PATH",
        description="Where photon maps are saved (// is the .blend file's folder); one file per set of maps, "
                    "named by a hash of what they depend on")


# Names shared with the core's Settings (the rest are the Blender side's own).
SETTING_NAMES = tuple(name for name in PhotonMapSettings.__annotations__ if hasattr(_D, name))

# name -> (label, tooltip, values). Times and errors are measured in docs/measurements.md (Presets).
PRESETS = {
    "PREVIEW": ("Preview", "Quick look: few photons, one gather ray, 4 samples",
                dict(global_photons=50_000, caustic_photons=25_000, global_gather=50, caustic_gather=40,
                     final_gather_rays=1, samples=4, passes=1, time_limit=0.0)),
    "PRODUCTION": ("Production", "The defaults: a clean image of a small scene in seconds",
                   {name: getattr(_D, name) for name in ("global_photons", "caustic_photons", "global_gather",
                                                        "caustic_gather", "final_gather_rays", "samples",
                                                        "passes", "time_limit")}),
    "HIGH": ("High", "Final frames: the defaults' photons and samples in 16 progressive passes",
             dict({name: getattr(_D, name) for name in ("global_photons", "caustic_photons", "global_gather",
                                                         "caustic_gather", "final_gather_rays", "samples")},
                  passes=16, time_limit=0.0)),
}


class PHOTON_MAP_OT_apply_preset(bpy.types.Operator):
    """Set the photon, gathering and sampling settings to a preset"""

    bl_idname = "render.photon_map_preset"
    bl_label = "Photon Map Preset"
    bl_options = {"REGISTER", "UNDO"}

    preset: EnumProperty(name="Preset", items=[(key, label, tip) for key, (label, tip, _) in PRESETS.items()])

    def execute(self, context):
        for name, value in PRESETS[self.preset][2].items():
            setattr(context.scene.photon_map, name, value)
        return {"FINISHED"}


# The optional passes: Combined is always written.
OPTIONAL_PASSES = tuple(name for name, _ in film.PASSES if name != "Combined")


def pass_property(name):
    return "use_pass_" + name.lower().replace(" ", "_")


def _update_passes(self, context):
    for view_layer in self.id_data.view_layers:
        view_layer.update_render_passes()


class PhotonMapViewLayerSettings(bpy.types.PropertyGroup):
    __annotations__ = {
        pass_property(name): BoolProperty(name=name, default=True, update=_update_passes,
                                          description=f"Write the {name} pass of this view layer")
        for name in OPTIONAL_PASSES
    }


def enabled_passes(view_layer):
    """Names of the passes a view layer writes."""
    settings = getattr(view_layer, "photon_map", None)
    return ["Combined"] + [name for name in OPTIONAL_PASSES
                           if settings is None or getattr(settings, pass_property(name))]


def to_settings(scene):
    """The core Settings for a Blender scene."""
    pm = scene.photon_map
    values = {name: getattr(pm, name) for name in SETTING_NAMES}
    return Settings(filter_width=float(scene.render.filter_size), **values)


# Material and light previews: a few photons and samples, whatever the scene's settings.
PREVIEW_SETTINGS = dict(global_photons=20_000, caustic_photons=20_000, global_gather=40, caustic_gather=30,
                        final_gather_rays=1, samples=4, max_depth=8, passes=1, time_limit=0.0, importance=False)


def preview_settings(scene):
    from dataclasses import replace
    return replace(to_settings(scene), **PREVIEW_SETTINGS)


def map_directory(scene):
    """(directory or None, warning or None): where this scene's photon maps are saved, if they are."""
    pm = scene.photon_map
    if not pm.cache_maps:
        return None, None
    path = pm.cache_directory.strip()
    if not path:
        return None, "Save Photon Maps is on but the cache directory is empty: the maps are kept in memory only"
    if path.startswith("//") and not bpy.data.filepath:
        return None, ("Save Photon Maps is on but the .blend file has not been saved, so // has no folder: "
                      "the maps are kept in memory only")
    return bpy.path.abspath(path), None


CLASSES = (PhotonMapSettings, PhotonMapViewLayerSettings, PHOTON_MAP_OT_apply_preset)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.photon_map = PointerProperty(type=PhotonMapSettings, name="Photon Map")
    bpy.types.ViewLayer.photon_map = PointerProperty(type=PhotonMapViewLayerSettings, name="Photon Map")


def unregister():
    del bpy.types.ViewLayer.photon_map
    del bpy.types.Scene.photon_map
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
