"""The Rendered viewport: the view's camera, a session per scene, drawing the passes as they come."""

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import sample_path

pytestmark = pytest.mark.blender

SAMPLE = sample_path("cornell_box")


class Engine:
    """What viewport.py asks of a RenderEngine."""

    def __init__(self):
        self.redraws, self.stats, self.bound = 0, [], 0
        self.is_animation = False

    def tag_redraw(self):
        self.redraws += 1

    def update_stats(self, stats, info):
        self.stats.append(info)

    def bind_display_space_shader(self, scene):
        import gpu
        self.bound += 1
        gpu.shader.from_builtin("IMAGE").bind()

    def unbind_display_space_shader(self):
        pass


def camera_view(bpy, depsgraph, width, height):
    """The view matrix and window matrix of a 3D view looking through the scene camera at width x height."""
    cam = bpy.context.scene.camera.evaluated_get(depsgraph)
    window = cam.calc_matrix_camera(depsgraph, x=width, y=height)
    return cam.matrix_world.normalized().inverted(), window


def test_the_view_through_the_camera_renders_as_the_camera_does(bpy):
    from photon_engine.blender import export, viewport
    from photon_engine.core.rays.camera import RayGenerator
    bpy.ops.wm.open_mainfile(filepath=SAMPLE)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    scene, _ = export.scene_from_depsgraph(depsgraph, bake=False)
    width, height = export.render_size(bpy.context.scene)
    view, window = camera_view(bpy, depsgraph, width, height)
    camera = viewport.view_camera(view, window, width, height, True, scene.origin)
    x = np.array([0.5, width / 2.0, width - 0.5], np.float32)
    y = np.array([0.5, height / 2.0, height - 0.5], np.float32)
    ours, theirs = RayGenerator(camera).rays(x, y), RayGenerator(scene.camera).rays(x, y)
    np.testing.assert_allclose(ours.origins, theirs.origins, atol=1e-5)
    np.testing.assert_allclose(ours.directions, theirs.directions, atol=1e-5)
    # and as the lens gives it: the middle ray along the camera's -Z, a corner's at the lens's angle
    cam = bpy.context.scene.camera
    axis = -np.array(cam.matrix_world.to_3x3().col[2])
    assert np.dot(ours.directions[:, 1], axis) == pytest.approx(1.0, abs=1e-5)
    assert width >= height and cam.data.sensor_fit == "AUTO"   # the sensor's width spans the image's
    cos = float(np.dot(ours.directions[:, 0], axis))
    edge = cam.data.sensor_width / 2.0 / cam.data.lens      # tan of half the horizontal field of view
    # the first pixel's centre lies (w - 1) / w of the way to the edge across, (h - 1) / w of it up
    assert math.sqrt(1.0 - cos * cos) / cos == pytest.approx(edge * math.hypot(width - 1, height - 1) / width,
                                                              rel=1e-4)


def test_view_update_and_view_draw_show_passes_as_they_come(bpy, monkeypatch):
    from photon_engine.blender import viewport
    bpy.ops.wm.open_mainfile(filepath=SAMPLE)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    engine = Engine()
    viewport.update(engine, depsgraph)
    session = engine.session
    assert session is not None and engine.error is None
    # nothing the view renders changed: the session stays
    viewport.update(engine, depsgraph)
    assert engine.session is session

    drawn = []
    monkeypatch.setattr(viewport, "_draw_image", lambda engine, scene, rgba, w, h: drawn.append((rgba, w, h)))
    region_w, region_h = 800, 600
    view, window = camera_view(bpy, depsgraph, region_w, region_h)
    context = SimpleNamespace(region=SimpleNamespace(width=region_w, height=region_h),
                              region_data=SimpleNamespace(view_matrix=view, window_matrix=window,
                                                          is_perspective=True))
    viewport.draw(engine, context, depsgraph)
    deadline = time.perf_counter() + 300.0
    while session.image() is None or session.image()[1] < 2:
        assert time.perf_counter() < deadline and session.error is None, session.error
        time.sleep(0.05)
    assert engine.redraws >= 2          # the thread asks for a redraw after each pass
    viewport.draw(engine, context, depsgraph)
    rgba, w, h = drawn[-1]
    assert (w, h) == (region_w, region_h)
    assert rgba.shape[:2] == viewport.view_size(region_w, region_h)[::-1]
    assert rgba.shape[0] * rgba.shape[1] <= viewport.VIEW_PIXELS
    assert np.all(np.isfinite(rgba)) and rgba[..., :3].mean() > 0.01
    assert engine.stats[-1].startswith("Pass ")
    viewport.close(engine)
    assert engine.session is None
    # what was drawn is a render's Combined of the view, made here without the viewport's code: the exported
    # scene seen through the region's matrices (Blender's, for its camera) at the view's size, its settings as
    # the viewport's are documented (up to MAX_PASSES passes), stopped after the passes the drawing says it shows
    from dataclasses import replace
    from photon_engine.blender import export, properties
    from photon_engine.core import render
    from photon_engine.core.rendering.progressive import MAX_PASSES
    from conftest import as_the_viewport_renders
    shown = int(engine.stats[-1].split()[1].rstrip(","))
    scene, _ = export.scene_from_depsgraph(depsgraph, bake=False)
    to_world = np.linalg.inv(np.array(view, np.float64))       # the view matrix's camera, in the scene's frame
    to_world[:3, 3] -= scene.origin
    camera = replace(scene.camera, to_world=to_world, projection=np.array(window, np.float64), width=rgba.shape[1],
                     height=rgba.shape[0])
    settings = as_the_viewport_renders(properties.to_settings(depsgraph.scene), MAX_PASSES)
    expected = render(replace(scene, camera=camera), settings, on_pass=lambda passes, done, seconds: done < shown)
    assert expected.stats.passes == shown
    np.testing.assert_array_equal(rgba, expected.passes["Combined"])


def test_only_edits_of_what_is_rendered_restart_the_view():
    from photon_engine.blender import viewport

    def update(kind, geometry=False, transform=False, shading=False):
        ident = type(kind, (), {})()
        return SimpleNamespace(id=ident, is_updated_geometry=geometry, is_updated_transform=transform,
                               is_updated_shading=shading)

    changed = lambda *updates: viewport.changes_render(SimpleNamespace(updates=list(updates)))
    assert not changed()
    assert not changed(update("Object"))                  # a selection
    assert changed(update("Object", transform=True))
    assert changed(update("Mesh", geometry=True))
    assert changed(update("Material"))
    assert changed(update("World"))
    assert changed(update("Scene"))                       # the render settings


def test_the_image_is_drawn_over_the_region_right_way_up(bpy):
    import gpu
    from photon_engine.blender import viewport
    if not hasattr(gpu, "init"):
        pytest.skip("this Blender's bpy module cannot make a GPU context in the background (no gpu.init)")
    try:
        gpu.init()
    except SystemError as error:
        pytest.skip(f"no GPU context for drawing here: {error}")
    width, height = 32, 24
    rgba = np.zeros((6, 8, 4), np.float32)
    rgba[..., 3] = 1.0
    rgba[:3, :, 0] = 0.75      # the top half red
    rgba[3:, :, 2] = 0.25      # the bottom half blue
    offscreen = gpu.types.GPUOffScreen(width, height, format="RGBA16F")
    engine = Engine()
    with offscreen.bind():
        fb = gpu.state.active_framebuffer_get()
        fb.clear(color=(0.0, 0.0, 0.0, 0.0))
        with gpu.matrix.push_pop(), gpu.matrix.push_pop_projection():
            gpu.matrix.load_identity()
            # pixel coordinates of the region, as Blender sets them for view_draw
            projection = np.array([[2.0 / width, 0, 0, -1], [0, 2.0 / height, 0, -1], [0, 0, -1, 0], [0, 0, 0, 1]])
            from mathutils import Matrix
            gpu.matrix.load_projection_matrix(Matrix(projection.tolist()))
            viewport._draw_image(engine, bpy.context.scene, rgba, width, height)
        pixels = np.array(fb.read_color(0, 0, width, height, 4, 0, "FLOAT").to_list()).reshape(height, width, 4)
    offscreen.free()
    assert engine.bound == 1
    # read_color's row 0 is the bottom of the region
    assert pixels[-3, width // 2, :3] == pytest.approx((0.75, 0.0, 0.0), abs=2e-3)
    assert pixels[2, width // 2, :3] == pytest.approx((0.0, 0.0, 0.25), abs=2e-3)


def test_where_there_is_no_gpu_context_the_view_says_so_instead_of_raising(bpy, monkeypatch):
    import gpu
    from photon_engine.blender import viewport
    # the texture's texels: the image turned so that row 0 is its bottom row, as a GPU texture's is
    rgba = np.zeros((2, 3, 4), np.float32)
    rgba[0, :, 0], rgba[..., 3] = 0.75, 1.0         # the top row red
    texels = viewport.texture_pixels(rgba)
    assert texels.dtype == np.float32 and texels.shape == (2 * 3 * 4,)
    assert np.all(texels.reshape(2, 3, 4)[1, :, 0] == 0.75) and np.all(texels.reshape(2, 3, 4)[0, :, 0] == 0.0)
    try:
        gpu.types.GPUTexture((1, 1), format="RGBA16F")
        # a GPU context here (another test made one): stand for a Blender without one as it answers
        def no_context(*args, **kwargs):
            raise SystemError("GPU functions for drawing requires the gpu module to be initialized")
        monkeypatch.setattr(gpu.types, "GPUTexture", no_context)
    except SystemError:
        pass
    images = [None, ({"Combined": rgba}, 3, 1.5)]
    session = SimpleNamespace(error=None, scene=SimpleNamespace(origin=np.zeros(3)), show=lambda camera: None,
                              image=lambda: images[0])
    engine = Engine()
    engine.session, engine.error = session, None
    identity = [[float(i == j) for j in range(4)] for i in range(4)]
    context = SimpleNamespace(region=SimpleNamespace(width=30, height=20),
                              region_data=SimpleNamespace(view_matrix=identity, window_matrix=identity,
                                                          is_perspective=True))
    viewport.draw(engine, context, SimpleNamespace(scene=bpy.context.scene))    # no image yet: nothing to draw
    assert engine.stats[-1] == "Rendering the first pass"
    images.pop(0)
    viewport.draw(engine, context, SimpleNamespace(scene=bpy.context.scene))
    assert engine.stats[-1].startswith("Photon Map cannot draw the view: SystemError"), engine.stats
    assert engine.bound == 0
