"""The Rendered viewport: the engine's view_update and view_draw, over a core ViewSession.

view_update runs when the depsgraph changes: an edit of what the render
reads (geometry, transforms, materials, lights, the world, the settings)
exports the scene again and starts a new session, so its photon passes go
too. view_draw runs whenever Blender redraws the view: it gives the session
the view's camera (a view that moved restarts the camera's passes and keeps
the photon passes) and draws the image so far, which the session's thread
asks to be redrawn after each pass. The view renders at most VIEW_PIXELS
pixels, scaled up to the region.
"""

import numpy as np

# The most pixels a view renders (the region's size scaled down to it, keeping its shape): at one sample a
# pixel a pass of the sample scenes then takes well under a second on two cores.
VIEW_PIXELS = 160_000

# Updates of these kinds of data change what the view shows (anything else, a selection, does not).
_RENDERED_TYPES = ("Mesh", "Curve", "Material", "Light", "World", "Image", "NodeTree", "Scene",
                   "Camera", "Collection", "Texture")


def view_size(width, height):
    """The size (w, h) a region of width x height pixels renders at."""
    scale = min(1.0, (VIEW_PIXELS / max(1, width * height)) ** 0.5)
    return max(1, round(width * scale)), max(1, round(height * scale))


def view_camera(view_matrix, window_matrix, width, height, perspective, origin):
    """The core Camera of a 3D view: its view matrix (world to view) and window matrix (the projection, as
    Blender's calc_matrix_camera gives a camera's) at width x height pixels, moved into the exported scene's
    coordinates (origin: the scene's Scene.origin)."""
    from ..core import Camera
    from ..core.scene.records import shifted
    to_world = np.linalg.inv(np.array(view_matrix, dtype=np.float64))
    return shifted(Camera(to_world=to_world, projection=np.array(window_matrix, dtype=np.float64), width=width,
                          height=height, orthographic=not perspective), origin)


def changes_render(depsgraph):
    """Whether the depsgraph's updates touch anything the view renders."""
    for update in depsgraph.updates:
        if update.is_updated_geometry or update.is_updated_transform or update.is_updated_shading:
            return True
        if type(update.id).__name__ in _RENDERED_TYPES:
            return True
    return False


def update(engine, depsgraph):
    """view_update: a new session when there is none or the scene changed."""
    from ..core.rendering.viewport import ViewSession
    from . import export, properties
    session = getattr(engine, "session", None)
    if session is not None and not changes_render(depsgraph):
        return
    close(engine)
    engine.error = None
    try:
        scene, warnings = export.scene_from_depsgraph(depsgraph, bake=False)
        settings = properties.to_settings(depsgraph.scene)
    except Exception as error:   # the view shows nothing and says why; Blender goes on
        engine.error = f"Photon Map cannot render the view: {error}"
        engine.session = None
        return
    engine.session = ViewSession(scene, settings, on_image=engine.tag_redraw, alive=lambda: _alive(engine))


def _alive(engine):
    """Whether Blender still has the engine (a freed one's data raises ReferenceError), so that a session
    whose viewport closed ends its thread and lets go of its scene and maps."""
    try:
        engine.is_animation
    except ReferenceError:
        return False
    return True


def close(engine):
    session = getattr(engine, "session", None)
    if session is not None:
        session.close()
    engine.session = None


def draw(engine, context, depsgraph):
    """view_draw: ask for the view as it is now, and draw what its passes have made."""
    session = getattr(engine, "session", None)
    error = getattr(engine, "error", None) or (session.error if session is not None else None)
    if error:
        engine.update_stats("", error)
    if session is None:
        return
    region, view = context.region, context.region_data
    width, height = view_size(region.width, region.height)
    session.show(view_camera(view.view_matrix, view.window_matrix, width, height, view.is_perspective,
                             session.scene.origin))
    shown = session.image()
    if shown is None:
        if not error:
            engine.update_stats("", "Rendering the first pass")
        return
    passes, count, seconds = shown
    try:
        _draw_image(engine, depsgraph.scene, passes["Combined"], region.width, region.height)
    except Exception as failure:   # no GPU context to draw in (a background Blender), a texture the GPU refuses
        engine.update_stats("", f"Photon Map cannot draw the view: {type(failure).__name__}: {failure}")
        return
    if not error:
        engine.update_stats("", f"Pass {count}, {seconds:.1f} s")


def _draw_image(engine, scene, rgba, width, height):
    """Draw rgba (h, w, 4), row 0 at the top, over the region, through Blender's display transform."""
    import gpu
    from gpu_extras.batch import batch_for_shader
    h, w = rgba.shape[:2]
    pixels = texture_pixels(rgba)
    texture = gpu.types.GPUTexture((w, h), format="RGBA16F", data=gpu.types.Buffer("FLOAT", len(pixels), pixels))
    shader = gpu.shader.from_builtin("IMAGE")
    batch = batch_for_shader(shader, "TRI_STRIP", {"pos": ((0, 0), (width, 0), (0, height), (width, height)),
                                                   "texCoord": ((0, 0), (1, 0), (0, 1), (1, 1))})
    gpu.state.blend_set("ALPHA_PREMULT")
    engine.bind_display_space_shader(scene)
    try:
        shader.uniform_sampler("image", texture)
        batch.draw(shader)
    finally:
        # the region's next drawing (Blender's overlays) starts from the state it expects
        engine.unbind_display_space_shader()
        gpu.state.blend_set("NONE")


def texture_pixels(rgba):
    """The texels (h * w * 4,) float32 of the view's texture: rgba (h, w, 4), row 0 at the top, turned so
    that row 0 is the bottom, as a GPU texture's is."""
    return np.ascontiguousarray(rgba[::-1], np.float32).ravel()
