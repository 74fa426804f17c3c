"""Panels: the engine's own settings, and Blender's panels that apply to it.

Render Properties get Photons (with Cache), Gathering, Sampling, Film
(Blender's filter size and transparency), Passes and Last Render panels, a
presets menu in the Photons header, and Blender's own Format, Output, Color
Management and Simplify panels. Every panel that
Blender marks as meaning the same for any engine ('BLENDER_RENDER' in its
COMPAT_ENGINES) shows, plus the EEVEE panels for materials, the world and
lights, which draw the node trees and light settings the engine reads.
Cycles' and EEVEE's render settings stay hidden: they do nothing here.
"""

import blf
import bpy

from . import properties
from .engine import LAST_RENDER, PhotonMapEngine

ENGINE = PhotonMapEngine.bl_idname


class PhotonMapPanel:
    """A Properties panel listing some of scene.photon_map's settings (`props`)."""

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
        layout.use_property_decorate = False
        for name in self.props:
            layout.prop(context.scene.photon_map, name)


class RENDER_MT_photon_map_presets(bpy.types.Menu):
    bl_label = "Photon Map Presets"

    def draw(self, context):
        for key, (label, tip, _) in properties.PRESETS.items():
            self.layout.operator(properties.PHOTON_MAP_OT_apply_preset.bl_idname, text=label).preset = key


class RENDER_PT_photon_map_photons(PhotonMapPanel, bpy.types.Panel):
    bl_label = "Photons"
    props = ("global_photons", "caustic_photons", "importance")

    def draw_header_preset(self, context):
        self.layout.menu(RENDER_MT_photon_map_presets.__name__, text="Presets", icon="PRESET")


class RENDER_PT_photon_map_cache(PhotonMapPanel, bpy.types.Panel):
    bl_label = "Cache"
    bl_parent_id = "RENDER_PT_photon_map_photons"
    bl_options = {"DEFAULT_CLOSED"}
    props = ("cache_maps", "cache_directory")


class RENDER_PT_photon_map_gathering(PhotonMapPanel, bpy.types.Panel):
    bl_label = "Gathering"
    props = ("global_gather", "caustic_gather", "max_radius", "final_gather_rays")


class RENDER_PT_photon_map_sampling(PhotonMapPanel, bpy.types.Panel):
    bl_label = "Sampling"
    props = ("passes", "time_limit", "samples", "max_depth", "seed", "world_resolution", "bake_resolution")


class RENDER_PT_photon_map_film(PhotonMapPanel, bpy.types.Panel):
    """Blender's film settings the engine reads (no panel for every engine draws them)."""

    bl_label = "Film"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.prop(context.scene.render, "filter_size", text="Filter Size")
        layout.prop(context.scene.render, "film_transparent", text="Transparent")


class PassesPanel(PhotonMapPanel):
    bl_label = "Passes"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = context.view_layer.photon_map
        if self.bl_context == "render":
            layout.label(text=f"View Layer: {context.view_layer.name}")
        column = layout.column(heading="Include")
        for name in properties.OPTIONAL_PASSES:
            column.prop(settings, properties.pass_property(name))


class RENDER_PT_photon_map_passes(PassesPanel, bpy.types.Panel):
    bl_options = {"DEFAULT_CLOSED"}


class VIEWLAYER_PT_photon_map_passes(PassesPanel, bpy.types.Panel):
    bl_context = "view_layer"


class RENDER_PT_photon_map_last_render(PhotonMapPanel, bpy.types.Panel):
    bl_label = "Last Render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        record = LAST_RENDER.get((context.scene.name, context.view_layer.name))
        if record is None:
            layout.label(text="Not rendered yet in this session")
            return
        width = label_width(context)
        if record["error"]:
            draw_wrapped(layout, record["error"], width, icon="ERROR")
        if record["summary"]:
            draw_wrapped(layout, record["summary"], width, icon="INFO")
        for line in record["notes"]:
            draw_wrapped(layout, line, width)
        warnings = record["warnings"]
        if not warnings:
            return
        # a long list folds away under its count (layout panels: Blender 4.1 and later)
        body = layout
        if hasattr(layout, "panel"):
            header, body = layout.panel("photon_map_last_render_warnings", default_closed=False)
            header.label(text=f"Warnings ({len(warnings)})", icon="ERROR")
        if body is not None:
            for line in warnings:
                draw_wrapped(body, line, width, icon="ERROR")


# Pixels of a Properties panel's width that its margins and a label's icon take, at interface scale 1.
_PANEL_MARGINS = 60.0


def label_width(context):
    """(pixels a label's text may take in the panel, the interface font's size in pixels): the region's
    width less its margins; 400 px where there is no region (a panel drawn outside a window)."""
    preferences = getattr(context, "preferences", None) or bpy.context.preferences
    # (0 without a window: Blender as a module)
    scale = float(preferences.system.ui_scale or 1.0)
    styles = preferences.ui_styles
    points = float(styles[0].widget.points) if len(styles) else 11.0
    region = getattr(context, "region", None)
    width = float(region.width) if region is not None else 400.0 * scale
    return max(width - _PANEL_MARGINS * scale, 100.0 * scale), points * scale


def wrapped(text, width):
    """Lines of `text` split at spaces so that each fits a label of `width` (label_width) in the interface
    font; a word longer than a line stays whole."""
    pixels, size = width
    blf.size(0, size)
    lines, line = [], ""
    for word in text.split(" "):
        trial = f"{line} {word}" if line else word
        if line and blf.dimensions(0, trial)[0] > pixels:
            lines.append(line)
            line = word
        else:
            line = trial
    return lines + [line]


def draw_wrapped(layout, text, width, icon="NONE"):
    """A label of `text` over as many lines as it takes, the icon on the first, the rest indented as far."""
    column = layout.column(align=True)
    for i, line in enumerate(wrapped(text, width)):
        column.label(text=line, icon=icon if i == 0 or icon == "NONE" else "BLANK1")


class DATA_PT_photon_map_light(bpy.types.Panel):
    """Light settings the engine reads beyond EEVEE's light panel."""

    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "data"
    bl_label = "Photon Map"
    COMPAT_ENGINES = {ENGINE}

    @classmethod
    def poll(cls, context):
        return context.light is not None and context.engine in cls.COMPAT_ENGINES

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        light = context.light
        if light.type == "AREA":
            layout.prop(light, "spread")
        obj = context.object
        if obj is not None and obj.data == light:   # not with the light data pinned to another object
            layout.prop(obj, "visible_camera", text="Visible to Camera")


CLASSES = (RENDER_MT_photon_map_presets, RENDER_PT_photon_map_photons, RENDER_PT_photon_map_cache,
           RENDER_PT_photon_map_gathering, RENDER_PT_photon_map_sampling, RENDER_PT_photon_map_film,
           RENDER_PT_photon_map_passes,
           VIEWLAYER_PT_photon_map_passes, RENDER_PT_photon_map_last_render, DATA_PT_photon_map_light)

# Settings each panel of ours shows: together, every setting on scene.photon_map.
SETTINGS_PANELS = (RENDER_PT_photon_map_photons, RENDER_PT_photon_map_cache, RENDER_PT_photon_map_gathering,
                   RENDER_PT_photon_map_sampling)

# Panels for every engine that do not apply here: DATA_PT_light duplicates EEVEE's light panel, shown instead.
EXCLUDED = {"DATA_PT_light"}

# Engine-specific panels that show what this engine reads.
EXTRA = ("EEVEE_MATERIAL_PT_context_material", "EEVEE_MATERIAL_PT_surface", "MATERIAL_PT_preview",
         "EEVEE_WORLD_PT_surface", "DATA_PT_EEVEE_light", "DATA_PT_spot", "DATA_PT_preview")


def blender_panels():
    """Blender's own panels that show with this engine."""
    # some panels share one COMPAT_ENGINES set (NODE_DATA_PT_light has DATA_PT_light's)
    excluded = {id(getattr(getattr(bpy.types, name, None), "COMPAT_ENGINES", None)) for name in EXCLUDED}
    for name in dir(bpy.types):
        panel = getattr(bpy.types, name, None)
        engines = getattr(panel, "COMPAT_ENGINES", None)
        if not isinstance(engines, set) or id(engines) in excluded:
            continue
        if "BLENDER_RENDER" in engines or name in EXTRA:
            yield panel


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    for panel in blender_panels():
        panel.COMPAT_ENGINES.add(ENGINE)


def unregister():
    for panel in blender_panels():
        panel.COMPAT_ENGINES.discard(ENGINE)
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
