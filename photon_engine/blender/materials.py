"""Blender materials and worlds -> rows of the core material table and the background radiance.

A material is read by its shader nodes' readers (nodes: one per node type), into the core's record
(core.scene.MaterialRow); material_row gives the record's fields as the exporter registers them. A world
is read from its Background: a constant colour, an Environment Texture (through a Mapping node or not), or
anything else rendered by Cycles into an image (world_bake).
"""

import math
from dataclasses import fields
from typing import NamedTuple

import numpy as np

from . import compat
from .nodes import read_material
from .nodes.inputs import NO_IMAGE, NO_ROW
from .nodes.sockets import linked_node, output_node, source
from .nodes.textures import INTERPOLATION, Reading, image_pixels  # (the exporter takes Reading from here)


def material_row(material, warnings, cache=None):
    """The fields of a Blender material's MaterialRow (nodes.read_material; None -> default grey) as the
    exporter registers them: an image as its TextureRef (absent when there is none, with the fields that
    only it gives), and a blend's second row under "mix", as (TextureRef of the weight, its fields); cache
    keeps images already read."""
    return _fields(read_material(material, warnings, cache))


# fields that mean nothing without an image, by the image
_IMAGE_FIELDS = {"texture": ("texture_use",), "normal_texture": ("normal_strength", "bump_distance"),
                 "roughness_texture": (), "alpha_texture": (), "emission_texture": ()}


def _fields(row):
    out = {f.name: getattr(row, f.name) for f in fields(row)}
    for image, dependent in _IMAGE_FIELDS.items():
        if out[image] == NO_IMAGE:
            for name in (image,) + dependent:
                del out[name]
    second, weight = out.pop("mix_with"), out.pop("mix_texture")
    if second != NO_ROW:
        inner = _fields(second)
        inner.pop("mix", None)
        out["mix"] = (weight, inner)
    return out


class WorldImage(NamedTuple):
    """The world's Environment Texture: its image (pixels as image_pixels gives them), its lookup, the
    Background's strength and the directions' map (world -> image, 3 x 3)."""

    key: tuple
    name: str
    pixels: np.ndarray
    encoding: str
    interpolation: str
    strength: np.ndarray
    frame: np.ndarray
    sun: tuple = None        # a baked Sky Texture's sun disc: (direction towards it, angular diameter, irradiance)


def world_light(world, warnings, cache=None, bake_width=1024):
    """(constant background radiance (3,), WorldImage or None) of a Blender world; black for no world. A
    world Photon Map does not read node by node (a Sky Texture, other nodes on the Background's Color or
    Strength, other shaders) is rendered by Cycles into a bake_width x bake_width / 2 image (world_bake)."""
    if world is None:
        return np.zeros(3), None
    tree = world.node_tree
    # (before Blender 5.0 a world could hold nodes and not use them; 5.0 always uses them)
    if tree is None or (compat.VERSION < (5, 0) and not world.use_nodes):
        return np.array(world.color[:3], dtype=np.float64), None
    owner = f"World '{world.name}'"
    output = output_node(tree, "OUTPUT_WORLD")
    node = linked_node(output.inputs.get("Surface")) if output is not None else None
    if node is None:
        return np.zeros(3), None
    if node.type != "BACKGROUND":
        return _baked_world(world, f"its {node.bl_label} node ('{node.name}')", np.zeros(3), warnings, bake_width)
    color = node.inputs["Color"]
    strength_socket = node.inputs["Strength"]
    strength = float(strength_socket.default_value)
    constant = np.array(color.default_value[:3], dtype=np.float64) * strength
    source = linked_node(color)
    if strength_socket.is_linked:
        what = linked_node(strength_socket)
        return _baked_world(world, f"the {what.bl_label} node ('{what.name}') on its Background's Strength",
                            constant, warnings, bake_width)
    if source is None:
        return constant, None
    if source.type != "TEX_ENVIRONMENT" or not _plain_environment(source):
        return _baked_world(world, f"the {source.bl_label} node ('{source.name}') on its Background's Color",
                            constant, warnings, bake_width, source if source.type == "TEX_SKY" else None)
    if getattr(source, "projection", "EQUIRECTANGULAR") != "EQUIRECTANGULAR":
        warnings.append(f"{owner}: the Environment Texture's {source.projection.replace('_', ' ').title()} "
                        "projection is read as Equirectangular")
    image = source.image
    pixels, encoding = image_pixels(image, owner, warnings, cache)
    interpolation = INTERPOLATION.get(getattr(source, "interpolation", "Linear"), "LINEAR")
    frame = _world_frame(source.inputs.get("Vector"), owner, warnings)
    name = image.name if image is not None else "(none)"
    key = ("world", image.name_full if image is not None else None,
           image.colorspace_settings.name if image is not None else None, interpolation)
    return np.zeros(3), WorldImage(key, name, pixels, encoding, interpolation, np.full(3, strength), frame)


def _plain_environment(node):
    """Whether an Environment Texture's directions are the rays' own, or a Mapping node's of them."""
    inner, _ = source(node.inputs.get("Vector"))
    if inner is not None and inner.type == "MAPPING":
        inner, _ = source(inner.inputs.get("Vector"))
    return inner is None or inner.type == "TEX_COORD"


def _baked_world(world, what, fallback, warnings, width, sky=None):
    """The world rendered by Cycles into an image (world_bake), with a warning that names `what` Photon Map
    does not read; the fallback constant, with a warning, when Cycles cannot render it. A Sky Texture's
    (`sky`) sun disc is measured apart and left out of the image: the WorldImage's `sun` gives it."""
    from . import world_bake
    owner = f"World '{world.name}'"

    def bake():
        try:
            sun = world_bake.sun_of_sky(world, sky) if sky is not None else None
        except RuntimeError as error:
            warnings.append(f"{owner}: {error}; the disc stays in the world's image, less precisely")
            sun = None
        if sun is not None:
            return world_bake.without_disc(sky, lambda: world_bake.bake_world(world, width)), sun
        return world_bake.bake_world(world, width), None

    try:
        pixels, sun = world_bake.remembered(world, int(width), bake)
    except Exception as error:          # (Cycles disabled, or a render that cannot start: the render goes on)
        warnings.append(f"{owner}: Photon Map does not read {what}, and Cycles could not render the world into "
                        f"an image for it ({error}); the world has the Background's own colour")
        return fallback, None
    height = pixels.shape[0]
    warnings.append(f"{owner}: Photon Map does not read {what} node by node; Cycles rendered the world into a "
                    f"{pixels.shape[1]} x {height} image for it (World Resolution)")
    key = ("world bake", world.name_full, int(width))
    return np.zeros(3), WorldImage(key, f"{world.name} (baked)", pixels, "LINEAR", "LINEAR", np.ones(3),
                                   np.eye(3), sun)


def _world_frame(socket, owner, warnings):
    """The linear map (3, 3) that takes a world direction to the one the Environment Texture looks up:
    identity unless a Mapping node (fed by the Texture Coordinate's Generated or Object output, or by
    nothing) turns the directions."""
    node, _ = source(socket)
    if node is None:
        return np.eye(3)
    if node.type != "MAPPING":
        if node.type != "TEX_COORD":
            warnings.append(f"{owner}: the Environment Texture's Vector comes from a {node.bl_label} node, which "
                            "Photon Map does not evaluate; it looks up the directions themselves")
        return np.eye(3)
    inner, _ = source(node.inputs.get("Vector"))
    if inner is not None and inner.type not in ("TEX_COORD",):
        warnings.append(f"{owner}: the Mapping node's Vector comes from a {inner.bl_label} node, which Photon Map "
                        "does not evaluate; it maps the directions themselves")
    def constant(name, default):
        socket = node.inputs.get(name)
        if socket is None:
            return np.array(default, np.float64)
        if socket.is_linked:
            warnings.append(f"{owner}: the Mapping node's {name} is linked to other nodes; using its own value")
        return np.array(tuple(socket.default_value), np.float64)
    kind = getattr(node, "vector_type", "POINT")
    location, scale = constant("Location", (0.0,) * 3), constant("Scale", (1.0,) * 3)
    rotation = euler_xyz(constant("Rotation", (0.0,) * 3))
    if kind == "POINT" and np.any(np.abs(location) > 0.0):
        warnings.append(f"{owner}: the Mapping node's Location moves directions, which has no meaning for a "
                        "world; it is left out")
    if kind == "TEXTURE":
        inverse = np.divide(1.0, scale, out=np.zeros(3), where=scale != 0.0)
        return inverse[:, None] * rotation.T
    if kind == "NORMAL":
        inverse = np.divide(1.0, scale, out=np.zeros(3), where=scale != 0.0)
        return rotation * inverse[None, :]
    return rotation * scale[None, :]


def euler_xyz(angles):
    """The rotation matrix (3, 3) of Blender's XYZ Euler angles: about X first, then Y, then Z."""
    x, y, z = (float(a) for a in angles)
    cx, sx, cy, sy, cz, sz = math.cos(x), math.sin(x), math.cos(y), math.sin(y), math.cos(z), math.sin(z)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx
