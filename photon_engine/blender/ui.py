"""Panels: the engine's own settings, and Blender's panels that apply to it."""

import bpy

from .engine import PhotonMapEngine

ENGINE = PhotonMapEngine.bl_idname


class PhotonMapPanel:
    """A Render Properties panel listing some of scene.photon_map's settings (`props`)."""

    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"
    COMPAT_ENGINES = {ENGINE}
    props = ()

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        for name in self.props:
            layout.prop(context.scene.photon_map, name)


class RENDER_PT_photon_map_sampling(PhotonMapPanel, bpy.types.Panel):
    bl_label = "Sampling"
    props = ("samples", "max_depth", "seed")


class RENDER_PT_photon_map_photons(PhotonMapPanel, bpy.types.Panel):
    bl_label = "Photons"
    props = ("global_photons", "caustic_photons")


class RENDER_PT_photon_map_gathering(PhotonMapPanel, bpy.types.Panel):
    bl_label = "Gathering"
    props = ("global_gather", "caustic_gather", "max_radius", "final_gather_rays")


CLASSES = (RENDER_PT_photon_map_sampling, RENDER_PT_photon_map_photons, RENDER_PT_photon_map_gathering)

# Blender's own panels that mean the same with this engine.
BLENDER_PANELS = ("RENDER_PT_format", "RENDER_PT_frame_range", "RENDER_PT_output", "RENDER_PT_color_management",
                  "RENDER_PT_film", "DATA_PT_light", "DATA_PT_EEVEE_light", "DATA_PT_area", "DATA_PT_spot",
                  "DATA_PT_camera", "DATA_PT_lens", "DATA_PT_camera_display", "MATERIAL_PT_preview",
                  "EEVEE_MATERIAL_PT_surface", "WORLD_PT_context_world", "EEVEE_WORLD_PT_surface")


def _blender_panels():
    for name in BLENDER_PANELS:
        panel = getattr(bpy.types, name, None)
        if panel is not None and hasattr(panel, "COMPAT_ENGINES"):
            yield panel


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    for panel in _blender_panels():
        panel.COMPAT_ENGINES.add(ENGINE)


def unregister():
    for panel in _blender_panels():
        panel.COMPAT_ENGINES.discard(ENGINE)
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
