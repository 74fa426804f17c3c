"""The engine as a Blender user meets it: panels, presets, pass toggles, photon maps reused across frames."""

import os
import types

import numpy as np
import pytest

from conftest import sample_path
from photon_engine.core.rendering import film
import blend

pytestmark = pytest.mark.blender

SAMPLE = sample_path("cornell_box")  # a file this Blender can read


class Recorder:
    """Stands in for a panel's layout: records which properties it draws."""

    def __init__(self):
        self.drawn = []

    def prop(self, data, name, **kwargs):
        assert hasattr(data, name), f"the panel draws {name}, which {data} lacks"
        self.drawn.append(name)

    def column(self, **kwargs):
        return self

    def label(self, **kwargs):
        pass

    def __setattr__(self, name, value):
        object.__setattr__(self, name, value)


def drawn_by(panel, context):
    layout = Recorder()
    panel.draw(types.SimpleNamespace(layout=layout, props=getattr(panel, "props", ()),
                                     bl_context=panel.bl_context), context)
    return layout.drawn


def test_the_panels_draw_every_setting_of_scene_photon_map_and_nothing_else(bpy, empty_blend):
    from photon_engine.blender import properties, ui
    context = types.SimpleNamespace(scene=empty_blend, view_layer=empty_blend.view_layers[0], engine="PHOTON_MAP")
    drawn = [name for panel in ui.SETTINGS_PANELS for name in drawn_by(panel, context)]
    settings = [p.identifier for p in empty_blend.photon_map.bl_rna.properties if p.identifier not in ("rna_type", "name")]
    assert sorted(drawn) == sorted(settings)
    assert set(properties.SETTING_NAMES) <= set(settings)
    # each setting says what it is in a tooltip
    for p in empty_blend.photon_map.bl_rna.properties:
        if p.identifier not in ("rna_type", "name"):
            assert len(p.description) > 20, p.identifier
    # the pass toggles: one per optional pass, on the view layer
    passes = drawn_by(ui.VIEWLAYER_PT_photon_map_passes, context)
    assert passes == [properties.pass_property(name) for name, _ in film.PASSES if name != "Combined"]


def test_the_film_panel_draws_the_render_settings_the_engine_reads(bpy, empty_blend):
    from photon_engine.blender import ui
    context = types.SimpleNamespace(scene=empty_blend, view_layer=empty_blend.view_layers[0], engine="PHOTON_MAP")
    assert drawn_by(ui.RENDER_PT_photon_map_film, context) == ["filter_size", "film_transparent"]


def test_opening_another_file_forgets_the_last_ones_maps(bpy, tmp_path):
    from photon_engine.blender import engine
    scene = animated_box(bpy, tmp_path)
    assert maps_sources(bpy, scene, (1, 1)) == ["traced"]
    assert len(engine.map_cache()) == 1 and engine.LAST_RENDER
    bpy.ops.wm.open_mainfile(filepath=SAMPLE)
    assert len(engine.map_cache()) == 0 and not engine.LAST_RENDER


def test_blenders_own_panels_show_and_other_engines_settings_do_not(bpy):
    engine = "PHOTON_MAP"
    for name in ("RENDER_PT_format", "RENDER_PT_output", "RENDER_PT_color_management", "DATA_PT_EEVEE_light",
                 "EEVEE_MATERIAL_PT_surface", "EEVEE_MATERIAL_PT_context_material", "EEVEE_WORLD_PT_surface",
                 "DATA_PT_camera", "DATA_PT_lens", "RENDER_PT_frame_range"):
        assert engine in getattr(bpy.types, name).COMPAT_ENGINES, name
    for name in ("CYCLES_RENDER_PT_sampling", "CYCLES_RENDER_PT_light_paths", "RENDER_PT_eevee_sampling",
                 "CYCLES_RENDER_PT_passes", "DATA_PT_light"):
        panel = getattr(bpy.types, name, None)
        if panel is not None:
            assert engine not in panel.COMPAT_ENGINES, name
    from photon_engine.blender.engine import PhotonMapEngine
    assert PhotonMapEngine.bl_use_preview and PhotonMapEngine.bl_use_eevee_viewport


def test_presets_set_valid_values_and_preview_renders_faster(bpy, empty_blend):
    from photon_engine.blender import properties
    scene = empty_blend
    rna = scene.photon_map.bl_rna.properties
    for key, (_, _, values) in properties.PRESETS.items():
        bpy.ops.render.photon_map_preset(preset=key)
        for name, value in values.items():
            assert getattr(scene.photon_map, name) == value, (key, name)
            assert rna[name].hard_min <= value <= rna[name].hard_max
    cost = lambda v: v["samples"] * (1 + v["final_gather_rays"]) * v["passes"]
    assert cost(properties.PRESETS["PREVIEW"][2]) < cost(properties.PRESETS["PRODUCTION"][2]) < cost(
        properties.PRESETS["HIGH"][2])


def test_pass_toggles_on_a_view_layer_leave_those_passes_out(bpy, tmp_path):
    from photon_engine.blender import properties
    bpy.ops.wm.open_mainfile(filepath=SAMPLE)
    scene = bpy.context.scene
    blend.small_render(scene, 24, 24, samples=1)
    layer = scene.view_layers[0]
    setattr(layer.photon_map, properties.pass_property("Photon Map"), False)
    setattr(layer.photon_map, properties.pass_property("Normal"), False)
    passes = blend.render_passes(bpy, scene, tmp_path / "some.exr")
    assert "Photon Map" not in passes and "Normal" not in passes
    assert {"Combined", "Direct", "Caustics", "Indirect", "Depth", "Albedo"} <= set(passes)
    assert np.all(np.isfinite(passes["Combined"])) and passes["Combined"].mean() > 0.01


def maps_sources(bpy, scene, frames):
    """Render `frames` of `scene` as an animation; the photon maps' source ('traced', 'memory', 'file') per frame."""
    from photon_engine.blender.engine import LAST_RENDER
    sources = []

    def after_frame(*args):
        sources.append(LAST_RENDER[(scene.name, scene.view_layers[0].name)]["stats"].get("maps_source"))

    bpy.app.handlers.render_post.append(after_frame)
    try:
        scene.frame_start, scene.frame_end = frames
        bpy.ops.render.render(animation=True, scene=scene.name)
    finally:
        bpy.app.handlers.render_post.remove(after_frame)
    return sources


def animated_box(bpy, tmp_path):
    from photon_engine.blender import engine
    engine.map_cache().clear()
    bpy.ops.wm.open_mainfile(filepath=SAMPLE)
    scene = bpy.context.scene
    blend.small_render(scene, 16, 16, samples=1)
    scene.photon_map.global_photons = 5000
    scene.photon_map.final_gather_rays = 1
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = str(tmp_path / "frame_")
    return scene


def test_a_camera_only_animation_traces_photons_once(bpy, tmp_path):
    scene = animated_box(bpy, tmp_path)
    cam = scene.camera
    cam.keyframe_insert("location", frame=1)
    cam.location.x += 0.3
    cam.keyframe_insert("location", frame=3)
    assert maps_sources(bpy, scene, (1, 3)) == ["traced", "memory", "memory"]
    frames = sorted(os.listdir(tmp_path))
    assert len(frames) == 3


@pytest.mark.parametrize("change", ["light", "material"])
def test_moving_a_light_or_changing_a_colour_traces_again(bpy, tmp_path, change):
    scene = animated_box(bpy, tmp_path)
    if change == "light":
        light = next(o for o in scene.objects if o.type == "LIGHT" or (o.type == "MESH" and "Light" in o.name))
        light.keyframe_insert("location", frame=1)
        light.location.x += 0.05
        light.keyframe_insert("location", frame=2)
        assert maps_sources(bpy, scene, (1, 2)) == ["traced", "traced"]
    else:
        assert maps_sources(bpy, scene, (1, 1)) == ["traced"]
        node = next(n for m in bpy.data.materials if m.node_tree for n in m.node_tree.nodes
                    if n.bl_idname == "ShaderNodeBsdfDiffuse")
        node.inputs["Color"].default_value = (0.9, 0.1, 0.1, 1.0)
        assert maps_sources(bpy, scene, (1, 1)) == ["traced"]
        assert maps_sources(bpy, scene, (1, 1)) == ["memory"]


def test_saved_maps_serve_another_session_and_a_stale_file_is_not_used(bpy, tmp_path):
    from photon_engine.blender import engine
    scene = animated_box(bpy, tmp_path)
    scene.photon_map.cache_maps = True
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "farm.blend"), copy=True)
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "farm.blend"))
    scene = bpy.context.scene
    assert maps_sources(bpy, scene, (1, 1)) == ["traced"]
    saved = os.listdir(tmp_path / "photon_maps")
    assert len(saved) == 1 and saved[0].endswith(".npz")
    engine.map_cache().clear()   # as a fresh Blender on another machine of the farm
    assert maps_sources(bpy, scene, (1, 1)) == ["file"]
    engine.map_cache().clear()
    light = next(o for o in scene.objects if o.type == "LIGHT" or (o.type == "MESH" and "Light" in o.name))
    light.location.z -= 0.05
    assert maps_sources(bpy, scene, (1, 1)) == ["traced"]
    assert len(os.listdir(tmp_path / "photon_maps")) == 2


def test_saving_maps_without_a_folder_warns_and_keeps_them_in_memory(bpy, empty_blend, tmp_path):
    from photon_engine.blender import properties
    from photon_engine.blender.engine import LAST_RENDER
    empty_blend.photon_map.cache_maps = True
    directory, warning = properties.map_directory(empty_blend)     # a new file: // has no folder yet
    assert directory is None and "has not been saved" in warning
    scene = animated_box(bpy, tmp_path)
    scene.photon_map.cache_maps = True
    scene.photon_map.cache_directory = " "
    assert maps_sources(bpy, scene, (1, 1)) == ["traced"]
    record = LAST_RENDER[(scene.name, scene.view_layers[0].name)]
    assert any("kept in memory only" in w for w in record["warnings"])
    assert not os.path.exists(os.path.join(os.path.dirname(SAMPLE), "photon_maps"))


class PreviewEngine:
    """Stands in for the RenderEngine Blender makes for a material preview: records what the render did."""

    is_preview = True

    def __init__(self, names):
        self.reports, self.written = [], {}
        written = self.written

        class Rect:
            def __init__(self, name):
                self.name = name

            def foreach_set(self, values):
                written[self.name] = np.asarray(values)

        passes = [types.SimpleNamespace(name=n, rect=Rect(n)) for n in names]
        self.result = types.SimpleNamespace(layers=[types.SimpleNamespace(passes=passes)])

    def begin_result(self, *args, **kwargs):
        return self.result

    def end_result(self, result, cancel=False):
        self.ended = True

    def report(self, kind, message):
        self.reports.append((kind, message))

    def update_stats(self, *args):
        pass

    def update_progress(self, fraction):
        pass

    def test_break(self):
        return False


def test_a_preview_render_uses_preview_settings_and_leaves_the_scenes_maps_alone(bpy, tmp_path, monkeypatch):
    from photon_engine import core
    from photon_engine.blender import engine, export, properties
    bpy.ops.wm.open_mainfile(filepath=SAMPLE)
    scene = bpy.context.scene
    blend.small_render(scene, 16, 16, samples=64)
    scene.photon_map.global_photons = 3_000_000
    engine.map_cache().clear()
    engine.LAST_RENDER.clear()
    used = []
    real = core.render
    monkeypatch.setattr(core, "render", lambda s, settings, *a, **k: used.append((settings, k)) or real(
        s, settings, *a, **k))
    # a warning the export would report in a final render; a preview keeps quiet
    real_export = export.scene_from_depsgraph
    bakes = []
    monkeypatch.setattr(export, "scene_from_depsgraph",
                        lambda depsgraph, bake=True, **options: bakes.append(bake) or (
                            real_export(depsgraph, bake, **options)[0], ["Texture: not supported, a constant is used"]))
    stand_in = PreviewEngine(["Combined", "Direct"])
    engine.render_frame(stand_in, bpy.context.evaluated_depsgraph_get())
    settings, options = used[0]
    for name, value in properties.PREVIEW_SETTINGS.items():
        assert getattr(settings, name) == value
    assert options["map_cache"] is None and len(engine.map_cache()) == 0 and not engine.LAST_RENDER
    assert not stand_in.reports and stand_in.ended
    assert bakes == [False]          # a preview bakes nothing
    combined = stand_in.written["Combined"].reshape(16, 16, 4)
    assert np.all(np.isfinite(combined)) and combined[..., :3].mean() > 0.01
