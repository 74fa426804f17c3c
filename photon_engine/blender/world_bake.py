"""A world that Photon Map does not read node by node (a Sky Texture, a procedural background), rendered by
Cycles into an equirectangular image at export: the image is then the world's radiance like any HDRI.

A scene of its own holds the world and a panoramic equirectangular camera turned so that the image has the
world's layout (environment.py: its centre looks along +X, its top row straight up); Cycles renders it at
the resolution asked for, with enough samples that a small sun's share of the pixels it covers settles,
into a float EXR that is read back and removed with the scene.

A Sky Texture's sun disc is too small and bright for a pixel of such an image to hold it well: its
irradiance, size and place are measured from two renders of a narrow view of it, with the disc and
without, and it becomes a sun light of its own, while the panorama is rendered without the disc.
"""

import math
import os
import tempfile

import bpy
import mathutils
import numpy as np

from ..core.rendering import film
from . import compat

# The camera's turn that puts the panorama's centre along +X with +Z up (Blender's cameras look along -Z).
CAMERA_ROTATION = (math.radians(90.0), 0.0, math.radians(-90.0))


# The last few bakes, by what they depend on: frames of an animation and viewport updates that leave the
# world alone render it once.
_BAKED = {}
_KEEP = 4


def remembered(world, what, make):
    """make()'s result for `world` as it is now (its nodes, their settings and links) and `what`, made once."""
    key = (signature(world), what)
    if key not in _BAKED:
        if len(_BAKED) >= _KEEP:
            _BAKED.pop(next(iter(_BAKED)))
        _BAKED[key] = make()
    return _BAKED[key]


def signature(world):
    """A hashable digest of a world's node tree: every node's type, settings and input values, and the links."""
    parts = [world.name_full]
    tree = world.node_tree
    for node in sorted(tree.nodes, key=lambda n: n.name):
        parts.append((node.name, node.bl_idname, node.mute))
        for prop in node.bl_rna.properties:
            if prop.identifier in _SKIP or prop.type in ("POINTER", "COLLECTION"):
                continue
            value = getattr(node, prop.identifier, None)
            parts.append((prop.identifier, tuple(value) if hasattr(value, "__len__") and not isinstance(value, str)
                          else value))
        for socket in node.inputs:
            value = getattr(socket, "default_value", None)
            parts.append((socket.identifier, tuple(value) if hasattr(value, "__len__") else value))
        ramp = getattr(node, "color_ramp", None)
        if ramp is not None:
            parts.append((ramp.interpolation, ramp.color_mode,
                          tuple((e.position, tuple(e.color)) for e in ramp.elements)))
        mapping = getattr(node, "mapping", None)      # curves
        if mapping is not None and hasattr(mapping, "curves"):
            parts.append(tuple(tuple((p.location[0], p.location[1]) for p in c.points) for c in mapping.curves))
        group = getattr(node, "node_tree", None)
        if group is not None:
            parts.append((group.name_full, _tree_signature(group)))
    # (sorted: a link taken out and put back moves to the end of the list)
    for link in sorted(tree.links, key=lambda l: (l.to_node.name, l.to_socket.identifier, l.from_node.name)):
        parts.append((link.from_node.name, link.from_socket.identifier, link.to_node.name, link.to_socket.identifier,
                      getattr(link, "is_muted", False)))
    for node in tree.nodes:
        image = getattr(node, "image", None)
        if image is not None:
            parts.append((image.name_full, image.filepath, tuple(image.size), image.is_dirty))
    return hash(tuple(parts))


def _tree_signature(tree):
    """A node group's nodes, values and links, as signature() reads a world's."""
    parts = []
    for node in sorted(tree.nodes, key=lambda n: n.name):
        parts.append((node.name, node.bl_idname, node.mute))
        for socket in node.inputs:
            value = getattr(socket, "default_value", None)
            parts.append((socket.identifier, tuple(value) if hasattr(value, "__len__") else value))
    for link in tree.links:
        parts.append((link.from_node.name, link.from_socket.identifier, link.to_node.name, link.to_socket.identifier))
    return hash(tuple(parts))


_SKIP = {"location", "location_absolute", "width", "height", "select", "show_options", "show_preview", "hide",
         "show_texture", "color", "use_custom_color", "label", "warning_propagation", "dimensions"}


def bake_world(world, width, samples=16):
    """(height, width, 3) float32 linear radiance of `world`, rows from the bottom, height = width / 2.
    Raises RuntimeError when Cycles cannot render it."""
    width = max(int(width), 8)
    return _render(world, width, max(width // 2, 4), samples, None, 0.0)


def sun_of_sky(world, sky, samples=16):
    """(unit direction towards the sun (3,), angular diameter [rad], irradiance (3,) of a surface facing it)
    of a Sky Texture node's sun disc in `world`, measured from Cycles' renders of the world with the disc and
    without it (its place in a coarse panorama, then a view three discs wide around it); None when the sky
    shows no disc."""
    size = float(getattr(sky, "sun_size", 0.0))
    if not getattr(sky, "sun_disc", False) or size <= 0.0:
        return None
    # where: the disc widened to 6 degrees, so that a coarse panorama's pixels cannot miss it
    sky.sun_size = math.radians(6.0)
    try:
        with_disc = _render(world, 256, 128, 4, None, 0.0)
    finally:
        sky.sun_size = size
    without = without_disc(sky, lambda: _render(world, 256, 128, 4, None, 0.0))
    difference = (with_disc - without).sum(axis=-1)
    if not difference.max() > 0.0:
        return None
    # the widened disc's brightness-weighted centre
    rows, columns = np.indices(difference.shape)
    weight = np.maximum(difference, 0.0)
    directions = _equirectangular_direction((columns + 0.5) / 256, (rows + 0.5) / 128)
    toward = np.einsum("khw,hw->k", directions, weight)
    toward /= np.linalg.norm(toward)
    # an 8-degree view finds the true disc's centre, a view of three discs around that centre measures it
    found = _disc_in_view(world, sky, toward, max(4.0 * size, math.radians(8.0)), 128, samples)
    if found is None:
        raise RuntimeError("the Sky Texture's sun disc lies outside the view that measures it")
    close = _disc_in_view(world, sky, found[0], 3.0 * size, 64, samples)
    centre, irradiance = close if close is not None else found
    return centre, size, irradiance


def _disc_in_view(world, sky, toward, fov, n, samples):
    """(the disc's centre, its irradiance (3,)) from n x n renders of a view along `toward` with and without
    the disc; None when the disc reaches the view's edge (or shows nowhere)."""
    disc = _render(world, n, n, samples, toward, fov) - without_disc(
        sky, lambda: _render(world, n, n, samples, toward, fov))
    disc = np.maximum(disc, 0.0)
    edge = np.concatenate([disc[0], disc[-1], disc[:, 0], disc[:, -1]]).sum()
    if not disc.sum() > 0.0 or edge > 1e-3 * disc.sum():
        return None
    # each pixel's solid angle through a pinhole: its area / (1 + x^2 + y^2)^(3/2) on the plane at distance 1
    half = math.tan(0.5 * fov)
    step = 2.0 * half / n
    x = -half + (np.arange(n) + 0.5) * step
    xx, yy = np.meshgrid(x, x)
    solid = step * step / (1.0 + xx * xx + yy * yy) ** 1.5
    irradiance = np.einsum("hwc,hw->c", disc, solid)
    # the disc's centre: the brightness-weighted mean of the pixels' directions
    weight = disc.sum(axis=-1) * solid
    right, up, forward = _view_frame(toward)
    rays = forward[None, None, :] + xx[..., None] * right + yy[..., None] * up
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    centre = np.einsum("hwk,hw->k", rays, weight)
    return centre / np.linalg.norm(centre), irradiance


def without_disc(sky, render):
    sky.sun_disc = False
    try:
        return render()
    finally:
        sky.sun_disc = True


def _equirectangular_direction(u, v):
    """The world directions (3, ...) of points (u, v) of an equirectangular image in environment.py's layout."""
    phi, theta = np.pi - 2.0 * np.pi * np.asarray(u, np.float64), np.pi * (1.0 - np.asarray(v, np.float64))
    return np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])


def _view_frame(forward):
    """(right, up, forward) of a view along `forward`, with up towards +Z (or +Y looking straight up)."""
    forward = np.asarray(forward, np.float64) / np.linalg.norm(forward)
    helper = np.array([0.0, 0.0, 1.0]) if abs(forward[2]) < 0.999 else np.array([0.0, 1.0, 0.0])
    right = np.cross(forward, helper)
    right /= np.linalg.norm(right)
    return right, np.cross(right, forward), forward


def _render(world, width, height, samples, toward, fov):
    """Cycles' render of `world` alone, rows from the bottom: an equirectangular panorama (toward None), or a
    square pinhole view along `toward` with field of view `fov`."""
    scene = bpy.data.scenes.new(".Photon Map world bake")
    data = bpy.data.cameras.new(".Photon Map world bake")
    camera = bpy.data.objects.new(".Photon Map world bake", data)
    handle, path = tempfile.mkstemp(suffix=".exr")
    os.close(handle)
    try:
        scene.render.engine = "CYCLES"
        cycles = scene.cycles
        cycles.device = "CPU"
        cycles.samples = samples
        cycles.use_denoising = False
        cycles.use_adaptive_sampling = False
        cycles.filter_width = 1.0
        cycles.max_bounces = 0
        scene.render.resolution_x, scene.render.resolution_y = int(width), int(height)
        scene.render.resolution_percentage = 100
        scene.render.film_transparent = False
        scene.world = world
        if toward is None:
            data.type = "PANO"
            if compat.has_property(bpy.types.Camera, "panorama_type"):
                data.panorama_type = "EQUIRECTANGULAR"
            else:
                data.cycles.panorama_type = "EQUIRECTANGULAR"
            camera.rotation_euler = CAMERA_ROTATION
        else:
            data.type = "PERSP"
            data.sensor_fit = "HORIZONTAL"
            data.angle = fov
            right, up, forward = _view_frame(toward)
            # the camera's axes in the world: x right, y up, and it looks along its -Z
            rotation = np.stack([right, up, -forward], axis=1)
            camera.matrix_world = mathutils.Matrix([list(rotation[0]) + [0.0], list(rotation[1]) + [0.0],
                                                    list(rotation[2]) + [0.0], [0.0, 0.0, 0.0, 1.0]])
        scene.collection.objects.link(camera)
        scene.camera = camera
        settings = scene.render.image_settings
        compat.set_file_format(settings, "OPEN_EXR")
        settings.color_depth = "32"
        scene.render.use_file_extension = False
        scene.render.filepath = path
        result = bpy.ops.render.render(write_still=True, scene=scene.name)
        if "FINISHED" not in result or os.path.getsize(path) == 0:
            raise RuntimeError("Cycles did not render the world")
        channels = film.read_exr(path)
        rgb = [next((v for k, v in channels.items() if k.split(".")[-1] == c), None) for c in "RGB"]
        if any(c is None for c in rgb):
            raise RuntimeError("the world's render has no colour")
        pixels = np.stack(rgb, axis=-1)[::-1]          # EXR rows from the top; Blender's from the bottom
        return np.ascontiguousarray(np.nan_to_num(pixels, nan=0.0, posinf=0.0, neginf=0.0), np.float32)
    finally:
        bpy.data.objects.remove(camera)
        bpy.data.cameras.remove(data)
        bpy.data.scenes.remove(scene)
        if os.path.exists(path):
            os.remove(path)
