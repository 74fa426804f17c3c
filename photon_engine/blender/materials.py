"""Blender materials and worlds -> rows of the core material table and the background radiance.

A material is read from the shader node linked to its active Material Output's
Surface, as the article's d / s / t (core/materials.py):
- Diffuse BSDF: d = Color;  Glossy / Metallic BSDF: s = Color, with roughness;
- Glass BSDF: t = Color, with IOR and roughness (Fresnel splits reflection and
  refraction); Transparent BSDF: t = Color at IOR 1; Refraction: as glass;
- Principled BSDF: metallic m and transmission w split the base colour C into
  s = m C, t = (1 - m) w C, d = (1 - m)(1 - w) C, the last under a dielectric
  coat whose Fresnel reflectance is the IOR's scaled by 2 x Specular IOR Level;
  Emission Color x Strength;
- Emission: Color x Strength;  Mix and Add Shader: the weighted sum of both.
A shader's colour (Color, Base Color) may come from an Image Texture node,
through a Mapping node from a UV Map or Texture Coordinate's UV output (or
the mesh's active render UV map): the row then holds the texture, which
multiplies the parts that colour drives. Any other linked input falls back to
the socket's own value, and anything not modelled is named in a warning with
the material.
"""

import math
from typing import NamedTuple

import numpy as np

from . import color_nodes, compat
from .color_nodes import source as _source
from ..core.scene.records import IDENTITY_UV_MAP, TEXTURE_DIFFUSE, TEXTURE_SPECULAR, TEXTURE_TRANSMISSION
from ..core.scene.textures import missing_image, srgb_to_linear


class TextureRef(NamedTuple):
    """An image texture a material's colour reads: the image's key (one per image and way of reading it),
    its linear pixels (h, w, 3), how it is looked up, and where its coordinates come from."""

    key: tuple
    name: str
    pixels: np.ndarray       # (h, w, 3): linear float32, or the stored bytes (uint8)
    encoding: str            # textures.ENCODINGS
    interpolation: str
    extension: str
    uv_layer: str            # the UV map's name; "" for the mesh's active render UV map
    uv_map: tuple            # (a, b, c, d, e, f): (s, t) = (a u + b v + c, d u + e v + f)
    coordinates: str = "UV"  # or GENERATED, OBJECT: (u, v) are the object's x, y (across its texture space)


def _value(node, name, material_name, warnings, default=None):
    """The constant value of input `name` of `node`, warning when it is driven by a link."""
    socket = node.inputs.get(name)
    if socket is None:
        return default
    if socket.is_linked:
        warnings.append(f"Material '{material_name}': the {node.name} input '{name}' is linked to other nodes, "
                        "which Photon Map does not evaluate; using the socket's own value")
    value = socket.default_value
    try:
        return tuple(value)
    except TypeError:
        return float(value)


def _rgb(value):
    return tuple(float(c) for c in value[:3])


# Blender's interpolations as the core has them (Smart is cubic where it magnifies, as Cycles renders it).
_INTERPOLATION = {"Closest": "CLOSEST", "Linear": "LINEAR", "Cubic": "CUBIC", "Smart": "CUBIC"}
# Colour spaces whose stored values are linear already (anything else not sRGB is read as sRGB, with a warning).
_LINEAR_SPACES = {"Non-Color", "Linear Rec.709", "Linear", "Raw", "Linear CIE-XYZ E", "Linear CIE-XYZ D65",
                  "Linear Rec.2020", "Linear FilmLight E-Gamut", "Linear DCI-P3 D65", "ACEScg", "ACES2065-1"}


def image_pixels(image, owner, warnings, cache=None):
    """(pixels (h, w, 3), encoding) of a Blender image, rows from the bottom, in the precision it is stored
    in: an 8-bit image as its bytes (uint8; "SRGB_BYTES", or "LINEAR_BYTES" for Non-Color and linear
    spaces), a float image as linear float32 ("LINEAR"). The missing image's magenta, with a warning
    naming `owner` and the image, when there are no pixels to read."""
    key = (image.name_full, image.colorspace_settings.name) if image is not None else None
    if getattr(cache, "probing", False):
        return np.zeros((1, 1, 3), np.float32), "LINEAR"
    if cache is not None and key in cache:
        return cache[key]
    pixels, encoding = None, "LINEAR"
    if image is not None:
        if image.source in ("SEQUENCE", "MOVIE", "TILED"):
            warnings.append(f"{owner}: image '{image.name}' is a {image.source.lower()} image; Photon Map reads "
                            "its first frame or tile only")
        stored = _stored_pixels(image)
        if stored is not None:
            # a grey image (one channel, or grey and alpha) is the same grey in R, G and B
            pixels = stored[..., :3] if stored.shape[2] >= 3 else np.repeat(stored[..., :1], 3, axis=2)
            space = image.colorspace_settings.name
            # float images hold linear values already; an 8-bit one is kept as its bytes, as stored
            if not image.is_float:
                pixels = np.round(np.clip(pixels, 0.0, 1.0) * 255.0).astype(np.uint8)
                encoding = "LINEAR_BYTES" if space in _LINEAR_SPACES else "SRGB_BYTES"
                if space != "sRGB" and space not in _LINEAR_SPACES:
                    warnings.append(f"{owner}: image '{image.name}' is in colour space '{space}', which Photon "
                                    "Map reads as sRGB")
    if pixels is None:
        name = image.name if image is not None else "(none)"
        warnings.append(f"{owner}: image '{name}' has no pixels to read (a missing or unreadable file, or no "
                        "image); it shows as magenta")
        pixels = missing_image()
    result = (np.ascontiguousarray(pixels), encoding)
    if cache is not None:
        cache[key] = result
    return result


def _stored_pixels(image):
    """A Blender image's pixels (h, w, channels) float32 as Blender holds them, rows from the bottom; None
    when it has none to read (no file, no size, a buffer of another size)."""
    w, h = (int(n) for n in image.size)
    try:
        count = len(image.pixels)
    except RuntimeError:
        return None
    channels = int(image.channels)
    if w <= 0 or h <= 0 or channels < 1 or count != w * h * channels:
        return None
    flat = np.empty(count, np.float32)
    image.pixels.foreach_get(flat)
    return flat.reshape(h, w, channels)


def linear_pixels(pixels, encoding):
    """Linear colours (h, w, 3) float64 of pixels as image_pixels gives them."""
    values = np.asarray(pixels, np.float64)
    if encoding != "LINEAR":
        values = values / 255.0
    if encoding == "SRGB_BYTES":
        values = srgb_to_linear(values).astype(np.float64)
    return values


def linear_mean(pixels, encoding):
    """The mean linear colour (3,) of pixels as image_pixels gives them."""
    return linear_pixels(pixels, encoding).reshape(-1, 3).mean(axis=0)


def _mapping(node, material_name, warnings):
    """The 2D affine map (6,) of a Mapping node of type Point or Texture, from its constant inputs."""
    def constant(name, default):
        return tuple(float(c) for c in _value(node, name, material_name, warnings, default))
    location, rotation, scale = (constant("Location", (0.0,) * 3), constant("Rotation", (0.0,) * 3),
                                 constant("Scale", (1.0,) * 3))
    if abs(rotation[0]) > 1e-6 or abs(rotation[1]) > 1e-6:
        warnings.append(f"Material '{material_name}': the Mapping node turns about X or Y, out of the UV plane; "
                        "Photon Map keeps its Z rotation only")
    c, sn = math.cos(rotation[2]), math.sin(rotation[2])
    kind = getattr(node, "vector_type", "POINT")
    if kind in ("POINT", "VECTOR"):
        # out = R (S in) + L (no location for a vector)
        lx, ly = (location[0], location[1]) if kind == "POINT" else (0.0, 0.0)
        return (c * scale[0], -sn * scale[1], lx, sn * scale[0], c * scale[1], ly)
    if kind == "TEXTURE":
        # the inverse of Point: out = S^-1 R^-1 (in - L)
        sx = 1.0 / scale[0] if scale[0] != 0.0 else 0.0
        sy = 1.0 / scale[1] if scale[1] != 0.0 else 0.0
        a, b, d, e = c * sx, sn * sx, -sn * sy, c * sy
        return (a, b, -(a * location[0] + b * location[1]), d, e, -(d * location[0] + e * location[1]))
    warnings.append(f"Material '{material_name}': a Mapping node of type {kind} is read as Point")
    return (c * scale[0], -sn * scale[1], location[0], sn * scale[0], c * scale[1], location[1])


def _compose(outer, inner):
    """The affine map outer(inner(x)) of two (6,) maps."""
    a, b, c, d, e, f = outer
    p, q, r, s, t, u = inner
    return (a * p + b * s, a * q + b * t, a * r + b * u + c, d * p + e * s, d * q + e * t, d * r + e * u + f)


def _coordinates(socket, material_name, warnings):
    """(what the coordinates are, UV map name, affine map) of what feeds an Image Texture's Vector input:
    "UV" with the map's name ("" for the mesh's active render UV map), or "GENERATED" or "OBJECT" (the
    object's own coordinates, across its texture space or as they are)."""
    uv_map = IDENTITY_UV_MAP
    node, output = _source(socket)
    while node is not None and node.type == "MAPPING":
        uv_map = _compose(uv_map, _mapping(node, material_name, warnings))
        node, output = _source(node.inputs.get("Vector"))
    if node is None:
        return "UV", "", uv_map
    if node.type == "UVMAP":
        return "UV", node.uv_map, uv_map
    if node.type == "TEX_COORD":
        if output.name in ("Generated", "Object"):
            if output.name == "Object" and getattr(node, "object", None) is not None:
                warnings.append(f"Material '{material_name}': Object coordinates of another object "
                                f"('{node.object.name}') are read as the surface's own object's")
            return output.name.upper(), "", uv_map
        if output.name != "UV":
            warnings.append(f"Material '{material_name}': texture coordinates from {output.name} are not "
                            "supported; using the UV map")
        return "UV", "", uv_map
    warnings.append(f"Material '{material_name}': texture coordinates from a {node.bl_label} node are not "
                    "evaluated; using the UV map")
    return "UV", "", uv_map


def texture_of(socket, material_name, warnings, cache=None):
    """The TextureRef of the Image Texture node linked to input `socket`, directly or through colour nodes
    (color_nodes: the chain evaluated per texel into an image of its own), or None (with a warning when
    something else drives it)."""
    node, output = _source(socket)
    if node is None:
        return None
    if node.type == "TEX_IMAGE":
        if output.name == "Alpha":
            return _alpha_texture(node, material_name, warnings, cache)
        if output.name != "Color":
            warnings.append(f"Material '{material_name}': the input '{socket.name}' reads the Image Texture's "
                            f"{output.name} output, which Photon Map does not evaluate; using the socket's own "
                            "value")
            return None
        return _image_texture(node, material_name, warnings, cache)
    if node.type not in color_nodes.SUPPORTED:
        return _baked(socket, material_name, warnings, cache, f"a {node.bl_label} node ('{node.name}')")
    try:
        image = color_nodes.image_node(socket)
        base = _image_texture(image, material_name, warnings, cache)
        pixels = color_nodes.evaluate(socket, image, linear_pixels(base.pixels, base.encoding))
    except color_nodes.Unsupported as error:
        return _baked(socket, material_name, warnings, cache, str(error))
    pixels = color_nodes.as_color(pixels)
    if pixels.ndim != 3:          # a chain that ends in constants alone
        pixels = np.broadcast_to(pixels, (1, 1, 3))
    key = ("nodes", base.key, material_name, socket.node.name, socket.identifier)
    return base._replace(key=key, pixels=np.ascontiguousarray(pixels, np.float32), encoding="LINEAR")


# Nodes whose output depends on the view, the light's path or the shading point's surroundings: a bake
# into the surface's texture cannot hold them.
_VIEW_DEPENDENT = {"FRESNEL", "LAYER_WEIGHT", "LIGHT_PATH", "NEW_GEOMETRY", "CAMERA", "AMBIENT_OCCLUSION",
                   "BEVEL", "WIREFRAME", "TEX_COORD_REFLECTION"}


def _view_dependent(socket):
    """The label of a node upstream of `socket` whose value depends on the view (or the Texture Coordinate
    node's Camera, Window or Reflection output); None when there is none."""
    seen, todo = set(), [socket]
    while todo:
        for link in todo.pop().links:
            node = link.from_node
            if node.type == "TEX_COORD" and link.from_socket.name in ("Camera", "Window", "Reflection"):
                return f"Texture Coordinate's {link.from_socket.name} output"
            if node.type in _VIEW_DEPENDENT:
                return f"a {node.bl_label} node ('{node.name}')"
            if node.name not in seen:
                seen.add(node.name)
                todo.extend(sock for sock in node.inputs if sock.is_linked)
    return None


class Reading(dict):
    """The cache of images read (a dict by image) while materials are read, and the bakes of inputs that
    Photon Map does not read node by node: `baked` maps (material name, node name, input identifier,
    object name) to (pixels, UV map name) or the BakeError that stopped it, and bake_key names the object
    whose material is being read (None: no bakes). A probing reading reads no image's pixels and collects
    in `unread` the inputs that found no way in, as (material name, node name, input identifier)."""

    def __init__(self, probing=False):
        super().__init__()
        self.baked = {}
        self.bake_key = None
        self.unread = []
        self.probing = probing     # a reading that only looks for inputs to bake: no image's pixels read


def _baked(socket, material_name, warnings, cache, what):
    """The TextureRef of input `socket` (driven through `what`) baked by Cycles when the reading allows it,
    else None, with a warning either way."""
    owner = f"Material '{material_name}'"
    seeing = _view_dependent(socket)
    if seeing is not None:
        warnings.append(f"{owner}: the input '{socket.name}' is driven by {what}, through {seeing}, which "
                        "depends on the view and is neither evaluated nor baked; using the socket's own value")
        return None
    if isinstance(cache, Reading):
        if cache.probing:
            cache.unread.append((material_name, socket.node.name, socket.identifier))
        found = cache.baked.get((material_name, socket.node.name, socket.identifier, cache.bake_key))
        if found is not None:
            if isinstance(found, Exception):
                warnings.append(f"{owner}: the input '{socket.name}' is driven by {what}, which Photon Map does "
                                f"not evaluate, and Cycles could not bake it ({found}); using the socket's own "
                                "value")
                return None
            pixels, uv_layer = found
            warnings.append(f"{owner}: the input '{socket.name}' is driven by {what}, which Photon Map does not "
                            f"evaluate node by node; Cycles baked it into a {pixels.shape[1]} x {pixels.shape[0]} "
                            f"image on object '{cache.bake_key}''s active UV map '{uv_layer}' (Bake Resolution)")
            key = ("baked", material_name, socket.node.name, socket.identifier, cache.bake_key, pixels.shape)
            return TextureRef(key, f"{material_name} ({socket.name}, baked)", pixels, "LINEAR", "LINEAR", "EXTEND",
                              uv_layer, IDENTITY_UV_MAP)
    warnings.append(f"{owner}: the input '{socket.name}' is driven by {what}, which Photon Map does not evaluate; "
                    "using the socket's own value")
    return None


def _image_texture(node, material_name, warnings, cache):
    """The TextureRef of an Image Texture node."""
    image = node.image
    owner = f"Material '{material_name}'"
    pixels, encoding = image_pixels(image, owner, warnings, cache)
    projection = getattr(node, "projection", "FLAT")
    if projection != "FLAT":
        warnings.append(f"{owner}: the image texture's {projection.title()} projection is read as Flat")
    interpolation = _INTERPOLATION.get(node.interpolation, "LINEAR")
    extension = node.extension if node.extension in ("REPEAT", "EXTEND", "CLIP", "MIRROR") else "REPEAT"
    coordinates, uv_layer, uv_map = _coordinates(node.inputs.get("Vector"), material_name, warnings)
    name = image.name if image is not None else "(none)"
    key = (image.name_full if image is not None else None, image.colorspace_settings.name if image else "",
           interpolation, extension)
    return TextureRef(key, name, pixels, encoding, interpolation, extension, uv_layer, tuple(uv_map), coordinates)


def _color(node, name, material_name, warnings, cache):
    """(constant RGB, TextureRef or None) of colour input `name`: white under a texture, which then
    gives the colour."""
    socket = node.inputs.get(name)
    if socket is not None and socket.is_linked:
        texture = texture_of(socket, material_name, warnings, cache)    # (which names what it cannot read)
        if texture is not None:
            return (1.0, 1.0, 1.0), texture
        return _rgb(socket.default_value), None
    return _rgb(_value(node, name, material_name, warnings)), None


def _number(node, name, material_name, warnings, cache, default):
    """(constant value, TextureRef or None) of number input `name`: an Image Texture that drives it gives
    the value (its luminance, as Blender turns a colour into a number)."""
    socket = node.inputs.get(name)
    if socket is not None and socket.is_linked and _source(socket)[0] is not None:
        # (texture_of names what it cannot read)
        return float(socket.default_value), texture_of(socket, material_name, warnings, cache)
    return float(_value(node, name, material_name, warnings, default)), None


def _output_node(tree, output_type):
    outputs = [n for n in tree.nodes if n.type == output_type]
    for n in outputs:
        if getattr(n, "is_active_output", False) and getattr(n, "target", "ALL") in ("ALL", "CYCLES"):
            return n
    return outputs[0] if outputs else None


def _linked_node(socket):
    """The node that feeds `socket` through any reroutes; None when nothing does."""
    return _source(socket)[0]


# Principled inputs whose effect Photon Map does not model, with their neutral values.
_PRINCIPLED_IGNORED = {"Subsurface Weight": 0.0, "Coat Weight": 0.0, "Sheen Weight": 0.0, "Anisotropic": 0.0,
                       "Thin Film Thickness": 0.0}

_ZERO = (0.0, 0.0, 0.0)


def material_row(material, warnings, cache=None):
    """Core material fields (see core.scene.Materials) for a Blender material; None -> default grey. A
    texture is in the row as a TextureRef (key "texture"), with the parts it colours (key "texture_use");
    cache keeps images already read, by name."""
    if material is None:
        return dict(name="Default")
    name = material.name
    tree = material.node_tree
    surface = None
    if tree is not None:
        output = _output_node(tree, "OUTPUT_MATERIAL")
        surface = _linked_node(output.inputs.get("Surface")) if output is not None else None
    if surface is None:
        # No shader nodes: the viewport colour is the best meaning of the material.
        return dict(name=name, diffuse=_rgb(material.diffuse_color))
    row = _tidy(shader_row(surface, name, warnings, {} if cache is None else cache))
    row["name"] = name
    return row


def _tidy(row):
    """A shader row without its empty texture fields (the core's defaults stand for them), and a blend's
    second row (key "mix": (TextureRef of the weight, row)) tidied too."""
    if row.get("texture") is None:
        row.pop("texture", None)
        row.pop("texture_use", None)
    if row.get("normal_texture") is None:
        row.pop("normal_texture", None)
        row.pop("normal_strength", None)
        row.pop("bump_distance", None)
    if row.get("roughness_texture") is None:
        row.pop("roughness_texture", None)
    if row.get("alpha_texture") is None:
        row.pop("alpha_texture", None)
    if row.get("emission_texture") is None:
        row.pop("emission_texture", None)
    mix = row.pop("mix", None)
    if mix is not None and mix[0] is not None:
        second = _tidy(dict(mix[1]))
        second.pop("mix", None)
        row["mix"] = (mix[0], second)
    return row


def _blank():
    return dict(diffuse=_ZERO, specular=_ZERO, transmission=_ZERO, emission=_ZERO, ior=1.5, roughness=0.0,
                coat=0.0, coat_ior=1.5, texture=None, texture_use=0, normal_texture=None, normal_strength=1.0,
                bump_distance=0.0, roughness_texture=None, alpha=1.0, alpha_texture=None, emission_texture=None,
                multiscatter=False)


def _normal_map(node, material_name, warnings, cache):
    """(TextureRef, strength, bump distance) of what bends the shader's Normal input: a tangent-space Normal
    Map node with an Image Texture (distance 0), or a Bump node whose Height an Image Texture gives
    (through colour nodes or not; the distance negative when inverted); or (None, 1, 0), with a warning for
    what else drives it."""
    nothing = None, 1.0, 0.0
    source, _ = _source(node.inputs.get("Normal"))
    if source is None:
        return nothing
    if source.type == "BUMP":
        return _bump(source, material_name, warnings, cache)
    if source.type != "NORMAL_MAP":
        warnings.append(f"Material '{material_name}': the shading normal from a {source.bl_label} node is not "
                        "evaluated; using the surface's own normal")
        return nothing
    if source.space != "TANGENT":
        warnings.append(f"Material '{material_name}': a normal map in {source.space.title()} space is not "
                        "supported (only Tangent Space); using the surface's own normal")
        return nothing
    texture = texture_of(source.inputs.get("Color"), material_name, warnings, cache)
    if texture is None:
        return nothing
    if source.uv_map and texture.uv_layer and source.uv_map != texture.uv_layer:
        warnings.append(f"Material '{material_name}': the normal map's tangents follow UV map '{source.uv_map}' "
                        f"and its image reads '{texture.uv_layer}'; Photon Map uses '{texture.uv_layer}' for both")
    strength = float(_value(source, "Strength", material_name, warnings, 1.0))
    return texture, strength, 0.0


def _bump(node, material_name, warnings, cache):
    """_normal_map's reading of a Bump node."""
    nothing = None, 1.0, 0.0
    if node.inputs.get("Normal") is not None and node.inputs["Normal"].is_linked:
        warnings.append(f"Material '{material_name}': the Bump node's own Normal input is not evaluated; it "
                        "bumps the surface's normal")
    height = node.inputs.get("Height")
    if height is None or not height.is_linked:
        return nothing                                  # a constant height bends nothing
    texture = texture_of(height, material_name, warnings, cache)
    if texture is None:
        return nothing
    if texture.coordinates != "UV":
        warnings.append(f"Material '{material_name}': a bump map at {texture.coordinates.title()} coordinates "
                        "is not supported (only UV maps); using the surface's own normal")
        return nothing
    strength = float(min(max(_value(node, "Strength", material_name, warnings, 1.0), 0.0), 1.0))
    distance = float(_value(node, "Distance", material_name, warnings, 1.0))
    if getattr(node, "invert", False):
        distance = -distance
    if distance == 0.0 or strength == 0.0:
        return nothing
    return texture, strength, distance


def _scale(c, k):
    return tuple(k * x for x in c)


_PARTS = (("diffuse", TEXTURE_DIFFUSE), ("specular", TEXTURE_SPECULAR), ("transmission", TEXTURE_TRANSMISSION))


def _textured(row, texture, use):
    """The row coloured by `texture` in the parts (bits) `use` that are not black."""
    if texture is None:
        return row
    use = sum(bit for key, bit in _PARTS if use & bit and any(row[key]))
    if use:
        row.update(texture=texture, texture_use=use)
    return row


def shader_row(node, material_name, warnings, cache=None):
    """The d / s / t fields of the shader tree whose output is `node`."""
    value = lambda input_name, default=None: _value(node, input_name, material_name, warnings, default)
    color = lambda input_name: _color(node, input_name, material_name, warnings, cache)
    number = lambda input_name, default: _number(node, input_name, material_name, warnings, cache, default)
    row = _blank()
    kind = node.type
    if kind == "BSDF_DIFFUSE":
        rgb, texture = color("Color")
        row["diffuse"] = rgb
        row = _textured(row, texture, TEXTURE_DIFFUSE)
    elif kind == "BSDF_PRINCIPLED":
        base, texture = color("Base Color")
        metallic, metallic_texture = number("Metallic", 0.0)
        glass, glass_texture = number("Transmission Weight", 0.0)
        ior = float(value("IOR", 1.5))
        level = float(max(value("Specular IOR Level", 0.5), 0.0))
        rough, rough_texture = number("Roughness", 0.5)

        def principled(metallic, glass):
            metallic, glass = float(min(max(metallic, 0.0), 1.0)), float(min(max(glass, 0.0), 1.0))
            part = _blank()
            part["multiscatter"] = _multiscatter(node)
            dielectric = (1.0 - metallic) * (1.0 - glass)
            part.update(diffuse=_scale(base, dielectric), specular=_scale(base, metallic),
                        transmission=_scale(base, (1.0 - metallic) * glass), ior=ior, roughness=rough,
                        roughness_texture=rough_texture)
            part = _textured(part, texture, TEXTURE_DIFFUSE | TEXTURE_SPECULAR | TEXTURE_TRANSMISSION)
            # The dielectric layer over the diffuse base: F0 of the IOR, scaled by
            # 2 x Specular IOR Level (0.5 is the IOR's own), as the IOR that has it.
            f0 = min(((ior - 1.0) / (ior + 1.0)) ** 2 * 2.0 * level, 0.999)
            if f0 > 0.0 and dielectric > 0.0:
                root = f0 ** 0.5
                part.update(coat=dielectric, coat_ior=(1.0 + root) / (1.0 - root))
            return part

        # The surface is linear in Metallic and in Transmission Weight: a texture on one picks, hit by hit,
        # between the rows at 0 and at 1 with its value as the probability.
        if metallic_texture is not None:
            if glass_texture is not None:
                warnings.append(f"Material '{material_name}': Principled BSDF's Metallic and Transmission Weight "
                                "both come from textures; Photon Map reads Metallic's, and Transmission Weight "
                                "takes its own value")
            row = dict(principled(0.0, glass), mix=(metallic_texture, principled(1.0, glass)))
        elif glass_texture is not None:
            row = dict(principled(metallic, 0.0), mix=(glass_texture, principled(metallic, 1.0)))
        else:
            row = principled(metallic, glass)
        strength = float(value("Emission Strength", 0.0))
        glow, glow_texture = color("Emission Color")
        row["emission"] = _scale(glow, strength)
        row["emission_texture"] = glow_texture if strength > 0.0 else None
        row["alpha"], row["alpha_texture"] = _alpha(node, material_name, warnings, cache)
        ignored = [k for k, neutral in _PRINCIPLED_IGNORED.items()
                   if node.inputs.get(k) is not None and float(node.inputs[k].default_value) != neutral]
        if ignored:
            warnings.append(f"Material '{material_name}': Principled BSDF {', '.join(ignored)} "
                            "are not modelled by Photon Map and are ignored")
    elif kind in ("BSDF_GLOSSY", "BSDF_ANISOTROPIC", "BSDF_METALLIC"):
        rgb, texture = color("Base Color" if kind == "BSDF_METALLIC" else "Color")
        rough, rough_texture = number("Roughness", 0.0)
        row.update(specular=rgb, roughness=rough, roughness_texture=rough_texture, multiscatter=_multiscatter(node))
        row = _textured(row, texture, TEXTURE_SPECULAR)
    elif kind in ("BSDF_GLASS", "BSDF_REFRACTION"):
        rgb, texture = color("Color")
        rough, rough_texture = number("Roughness", 0.0)
        row.update(transmission=rgb, ior=float(value("IOR", 1.5)), roughness=rough, roughness_texture=rough_texture)
        row = _textured(row, texture, TEXTURE_TRANSMISSION)
        if kind == "BSDF_REFRACTION":
            warnings.append(f"Material '{material_name}': Refraction BSDF is rendered as glass (it also reflects)")
    elif kind == "BSDF_TRANSPARENT":
        # straight through: an interface of IOR 1 never reflects or bends
        rgb, texture = color("Color")
        row.update(transmission=rgb, ior=1.0)
        row = _textured(row, texture, TEXTURE_TRANSMISSION)
    elif kind == "EMISSION":
        glow, glow_texture = color("Color")
        row["emission"] = _scale(glow, float(value("Strength", 1.0)))
        row["emission_texture"] = glow_texture if any(row["emission"]) else None
    elif kind == "MIX_SHADER" and (cut := _transparent_side(node)) is not None:
        # a Mix Shader of a clear Transparent BSDF and a shader: alpha, the other shader's share
        other = node.inputs[cut[1]]
        row = shader_row(_linked_node(other), material_name, warnings, cache) if other.is_linked else _blank()
        weight = _mix_weight(node, material_name, warnings, cache)
        fac = _mix_factor(node, material_name, warnings)
        share, texture = (fac if cut[1] > cut[0] else 1.0 - fac), None
        if weight is not None:
            share, texture = 1.0, (weight if cut[1] > cut[0] else _inverted(weight))
        if row["alpha_texture"] is not None and texture is not None:
            warnings.append(f"Material '{material_name}': Mix Shader '{node.name}' cuts holes by a texture in a "
                            "shader that has an alpha texture of its own; Photon Map reads the Mix Shader's")
        row["alpha"] = row["alpha"] * share
        row["alpha_texture"] = texture if texture is not None else row["alpha_texture"]
    elif kind == "MIX_SHADER" and (weight := _mix_weight(node, material_name, warnings, cache)) is not None:
        # a factor from a texture: each hit takes one shader's row or the other's, the factor its probability
        first, second = ([shader_row(_linked_node(sock), material_name, warnings, cache) if sock.is_linked
                          else _blank() for sock in node.inputs if sock.type == "SHADER"] + [_blank(), _blank()])[:2]
        for part, which in ((first, "first"), (second, "second")):
            if part.pop("mix", None) is not None:
                warnings.append(f"Material '{material_name}': the {which} shader of Mix Shader '{node.name}' is "
                                "itself blended by a texture; Photon Map blends one level only and gives it "
                                "its own first part")
        if second["emission"] != first["emission"]:
            warnings.append(f"Material '{material_name}': Mix Shader '{node.name}' blends emission by a "
                            "texture; Photon Map gives the surface its first shader's emission")
        row = dict(first, mix=(weight, second))
    elif kind in ("MIX_SHADER", "ADD_SHADER"):
        inputs = [sock for sock in node.inputs if sock.type == "SHADER"]
        if kind == "MIX_SHADER":
            fac = _mix_factor(node, material_name, warnings)
            weights = (1.0 - fac, fac)
        else:
            weights = (1.0, 1.0)
        parts = [(w, shader_row(_linked_node(sock), material_name, warnings, cache) if sock.is_linked else _blank())
                 for w, sock in zip(weights, inputs)]
        parts = [(w, _flattened(part, node, material_name, warnings)) for w, part in parts]
        parts = _one_texture(parts, material_name, warnings)
        for key in ("diffuse", "specular", "transmission", "emission"):
            row[key] = tuple(sum(w * part[key][i] for w, part in parts) for i in range(3))
        row["coat"] = sum(w * part["coat"] for w, part in parts)
        glowing = [part for w, part in parts if w > 0.0 and any(part["emission"])]
        row["emission_texture"] = glowing[0]["emission_texture"] if glowing else None
        if len(glowing) > 1 and any(part["emission_texture"] is not None for part in glowing):
            warnings.append(f"Material '{material_name}': a Mix or Add Shader joins two emissions, one of them "
                            "textured; Photon Map gives their sum the first one's texture")
        # one alpha: each part's share of what is there, and the first alpha texture
        total = sum(w for w, part in parts)
        row["alpha"] = sum(w * part["alpha"] for w, part in parts) / total if total > 0.0 else 1.0
        cutting = [part["alpha_texture"] for w, part in parts if w > 0.0 and part["alpha_texture"] is not None]
        row["alpha_texture"] = cutting[0] if cutting else None
        if len(cutting) > 1:
            warnings.append(f"Material '{material_name}': a Mix or Add Shader joins shaders with alpha textures "
                            f"of their own; Photon Map reads '{cutting[0].name}'")
        # one roughness and IOR per material: the heavier specular part's
        main = max(parts, key=lambda wp: wp[0] * (sum(wp[1]["specular"]) + sum(wp[1]["transmission"]) + wp[1]["coat"]))
        row.update(ior=main[1]["ior"], roughness=main[1]["roughness"], coat_ior=main[1]["coat_ior"],
                   roughness_texture=main[1]["roughness_texture"], multiscatter=main[1]["multiscatter"])
        textured = [part for w, part in parts if w > 0.0 and part["texture"] is not None]
        if textured:
            use = 0
            for part in textured:
                use |= part["texture_use"]
            row = _textured(row, textured[0]["texture"], use)
        normals = [(w, part) for w, part in parts if w > 0.0 and part["normal_texture"] is not None]
        if normals:
            # one shading normal per material: the heavier part's map
            w, part = max(normals, key=lambda wp: wp[0])
            if len({p["normal_texture"].key for _, p in normals}) > 1:
                warnings.append(f"Material '{material_name}': a Mix or Add Shader joins shaders with different "
                                f"normal maps; Photon Map uses '{part['normal_texture'].name}' for both")
            row.update(normal_texture=part["normal_texture"], normal_strength=part["normal_strength"],
                       bump_distance=part["bump_distance"])
    else:
        color_socket = node.inputs.get("Color") or node.inputs.get("Base Color")
        row["diffuse"] = _rgb(color_socket.default_value) if color_socket is not None else (0.8, 0.8, 0.8)
        warnings.append(f"Material '{material_name}': the {node.bl_label} shader is not supported; "
                        "rendering it as a diffuse surface of its colour")
    if kind not in ("MIX_SHADER", "ADD_SHADER") and node.inputs.get("Normal") is not None:
        texture, strength, distance = _normal_map(node, material_name, warnings, cache)
        row.update(normal_texture=texture, normal_strength=strength, bump_distance=distance)
        if "mix" in row:
            row["mix"][1].update(normal_texture=texture, normal_strength=strength, bump_distance=distance)
    return row


def _alpha(node, material_name, warnings, cache):
    """(constant alpha, TextureRef or None) of a shader's Alpha input: an Image Texture's Alpha output gives
    the image's alpha channel, anything texture_of reads gives its luminance."""
    socket = node.inputs.get("Alpha")
    if socket is None:
        return 1.0, None
    if socket.is_linked:
        value, texture = _number(node, "Alpha", material_name, warnings, cache, 1.0)
        if texture is not None:
            return 1.0, texture
        return float(min(max(value, 0.0), 1.0)), None
    return float(min(max(_value(node, "Alpha", material_name, warnings, 1.0), 0.0), 1.0)), None


def _alpha_texture(node, material_name, warnings, cache):
    """The TextureRef of an Image Texture node's Alpha output: its image's alpha channel (one white texel for
    an image without alpha, which is opaque)."""
    texture = _image_texture(node, material_name, warnings, cache)
    alpha = None if getattr(cache, "probing", False) else image_alpha(node.image)
    if alpha is None:
        alpha = np.ones((1, 1, 3), np.float32), "LINEAR"
    return texture._replace(key=("alpha",) + tuple(texture.key), pixels=alpha[0], encoding=alpha[1])


def image_alpha(image):
    """(alpha channel (h, w, 3), encoding) of a Blender image, rows from the bottom, in the precision it is
    stored in (an 8-bit image's as bytes, "LINEAR_BYTES"; a float image's as float32, "LINEAR"); None when
    it has none (fewer than four channels, or its alpha is set to be ignored)."""
    if image is None or int(image.channels) < 4 or getattr(image, "alpha_mode", "STRAIGHT") == "NONE":
        return None
    stored = _stored_pixels(image)
    if stored is None:
        return None
    alpha = np.repeat(np.clip(stored[..., 3:], 0.0, 1.0), 3, axis=2)
    if not image.is_float:
        return np.ascontiguousarray(np.round(alpha * 255.0).astype(np.uint8)), "LINEAR_BYTES"
    return np.ascontiguousarray(alpha), "LINEAR"


def _transparent_side(node):
    """(index of the Transparent BSDF input, index of the other shader input) of a Mix Shader one of whose
    two shaders is a Transparent BSDF of white (a hole, as alpha makes it) and the other not; else None."""
    inputs = [i for i, sock in enumerate(node.inputs) if sock.type == "SHADER"]
    if len(inputs) != 2:
        return None
    clear = []
    for i in inputs:
        source = _linked_node(node.inputs[i])
        color = source.inputs.get("Color") if source is not None and source.type == "BSDF_TRANSPARENT" else None
        clear.append(color is not None and not color.is_linked and min(color.default_value[:3]) >= 0.999)
    if clear[0] == clear[1]:
        return None
    return (inputs[0], inputs[1]) if clear[0] else (inputs[1], inputs[0])


def _inverted(texture):
    """A TextureRef whose luminance is 1 minus the given one's (its linear pixels, 1 - c)."""
    pixels = 1.0 - linear_pixels(texture.pixels, texture.encoding)
    return texture._replace(key=("inverted",) + tuple(texture.key), pixels=np.ascontiguousarray(pixels, np.float32),
                            encoding="LINEAR")


def _flattened(part, node, material_name, warnings):
    """A part of a Mix or Add Shader of a constant factor, without a blend of its own (a texture on a
    Principled's Metallic, a Mix Shader by a texture): its two rows joined by the blend texture's mean, with
    a warning (one material holds one blend, and a constant mix has none)."""
    mix = part.pop("mix", None)
    if mix is None:
        return part
    weight, second = mix
    w = float(np.clip(linear_mean(weight.pixels, weight.encoding) @ color_nodes.LUMINANCE, 0.0, 1.0))
    warnings.append(f"Material '{material_name}': a {node.bl_label} ('{node.name}') joins a shader blended by "
                    f"texture '{weight.name}'; Photon Map blends it by the texture's mean ({w:.2f})")
    out = dict(part)
    for key in ("diffuse", "specular", "transmission", "emission"):
        out[key] = tuple((1.0 - w) * a + w * b for a, b in zip(part[key], second[key]))
    out["coat"] = (1.0 - w) * part["coat"] + w * second["coat"]
    return out


def _multiscatter(node):
    """Whether a shader's specular lobe is Blender's Multiscatter GGX (its default), which returns the light
    a single-scattering lobe loses; GGX (and Beckmann, Ashikhmin-Shirley, read as GGX) does not."""
    return getattr(node, "distribution", "MULTI_GGX") == "MULTI_GGX"


def _mix_factor_name(node):
    return "Factor" if node.inputs.get("Factor") is not None else "Fac"


def _mix_weight(node, material_name, warnings, cache):
    """The TextureRef of a Mix Shader's factor when nodes drive it (an Image Texture, through colour nodes
    or not, or anything Cycles bakes), else None; texture_of names what it cannot read. A factor by the
    view (Fresnel, Layer Weight) is left to _mix_factor."""
    socket = node.inputs.get(_mix_factor_name(node))
    if _source(socket)[0] is None or _view_dependent(socket) is not None:
        return None
    return texture_of(socket, material_name, warnings, cache)


def _mix_factor(node, material_name, warnings):
    """A Mix Shader's constant factor in [0, 1]: the socket's own value, with a warning when the view drives
    it (what else drives it, _mix_weight has tried and named)."""
    socket = node.inputs.get(_mix_factor_name(node))
    if socket.is_linked and _source(socket)[0] is not None and _view_dependent(socket) is None:
        value = socket.default_value
    else:
        value = _value(node, _mix_factor_name(node), material_name, warnings, 0.5)
    return float(min(max(value, 0.0), 1.0))


def _one_texture(parts, material_name, warnings):
    """The weighted parts of a Mix or Add Shader, as one material with one texture can hold them: when two
    textures would colour it, or a texture colours a part of d / s / t that an uncoloured shader adds to,
    every texture is replaced by its mean colour (with a warning)."""
    weighted = [part for w, part in parts if w > 0.0]
    textured = [part for part in weighted if part["texture"] is not None]
    if not textured:
        return parts
    keep = textured[0]["texture"].key
    used = 0
    for part in textured:
        used |= part["texture_use"]
    clash = any(part["texture"].key != keep for part in textured) or any(
        part["texture"] is None and any(any(part[key]) for key, bit in _PARTS if used & bit) for part in weighted)
    if not clash:
        return parts
    names = sorted({part["texture"].name for part in textured})
    warnings.append(f"Material '{material_name}': a Mix or Add Shader joins what image(s) {', '.join(names)} "
                    "colour with what they do not; Photon Map gives those parts the images' mean colour")
    return [(w, _mean_coloured(part)) for w, part in parts]


def _mean_coloured(part):
    """A shader part with its texture (if any) replaced by the texture's mean colour."""
    texture = part["texture"]
    if texture is None:
        return part
    mean = linear_mean(texture.pixels, texture.encoding)
    out = dict(part, texture=None, texture_use=0)
    for key, bit in _PARTS:
        if part["texture_use"] & bit:
            out[key] = tuple(float(c) * float(m) for c, m in zip(part[key], mean))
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
    output = _output_node(tree, "OUTPUT_WORLD")
    node = _linked_node(output.inputs.get("Surface")) if output is not None else None
    if node is None:
        return np.zeros(3), None
    if node.type != "BACKGROUND":
        return _baked_world(world, f"its {node.bl_label} node ('{node.name}')", np.zeros(3), warnings, bake_width)
    color = node.inputs["Color"]
    strength_socket = node.inputs["Strength"]
    strength = float(strength_socket.default_value)
    constant = np.array(color.default_value[:3], dtype=np.float64) * strength
    source = _linked_node(color)
    if strength_socket.is_linked:
        what = _linked_node(strength_socket)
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
    interpolation = _INTERPOLATION.get(getattr(source, "interpolation", "Linear"), "LINEAR")
    frame = _world_frame(source.inputs.get("Vector"), owner, warnings)
    name = image.name if image is not None else "(none)"
    key = ("world", image.name_full if image is not None else None,
           image.colorspace_settings.name if image is not None else None, interpolation)
    return np.zeros(3), WorldImage(key, name, pixels, encoding, interpolation, np.full(3, strength), frame)


def _plain_environment(node):
    """Whether an Environment Texture's directions are the rays' own, or a Mapping node's of them."""
    inner, _ = _source(node.inputs.get("Vector"))
    if inner is not None and inner.type == "MAPPING":
        inner, _ = _source(inner.inputs.get("Vector"))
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
    node, _ = _source(socket)
    if node is None:
        return np.eye(3)
    if node.type != "MAPPING":
        if node.type != "TEX_COORD":
            warnings.append(f"{owner}: the Environment Texture's Vector comes from a {node.bl_label} node, which "
                            "Photon Map does not evaluate; it looks up the directions themselves")
        return np.eye(3)
    inner, _ = _source(node.inputs.get("Vector"))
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
