"""Image textures a material reads: an Image Texture node's image and its coordinates (through Mapping nodes,
from a UV map or the Texture Coordinate node), the colour nodes after it (color_nodes, evaluated per texel),
and inputs that nothing here evaluates, baked by Cycles (material_bake) when the reading allows it."""

import math
from typing import NamedTuple

import numpy as np

from .. import color_nodes
from ...core.scene import IDENTITY_UV_MAP
from ...core.scene.textures import missing_image, srgb_to_linear
from .sockets import constant, source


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



# Blender's interpolations as the core has them (Smart is cubic where it magnifies, as Cycles renders it).
INTERPOLATION = {"Closest": "CLOSEST", "Linear": "LINEAR", "Cubic": "CUBIC", "Smart": "CUBIC"}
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
    def vector(name, default):
        return tuple(float(c) for c in constant(node, name, material_name, warnings, default))
    location, rotation, scale = (vector("Location", (0.0,) * 3), vector("Rotation", (0.0,) * 3),
                                 vector("Scale", (1.0,) * 3))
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
    node, output = source(socket)
    while node is not None and node.type == "MAPPING":
        uv_map = _compose(uv_map, _mapping(node, material_name, warnings))
        node, output = source(node.inputs.get("Vector"))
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


def texture_of(socket, material_name, warnings, cache=None, programs=False):
    """The TextureRef of the Image Texture node linked to input `socket`, directly or through colour nodes
    (color_nodes: the chain evaluated per texel into an image of its own); with `programs` (a slot the
    kernels run shader programs for), of any other graph that the program compiler takes (encoding
    PROGRAM); or None (with a warning when something else drives it)."""
    node, output = source(socket)
    if node is None:
        return None
    if programs and not _plain_image(socket):
        found = program_of(socket, material_name, warnings, cache)
        if found is not None:
            return found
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


def _plain_image(socket):
    """Whether an Image Texture feeds the socket as the image slots read one: directly or through colour
    nodes per texel (color_nodes), at UV, Generated or Object coordinates through Mapping nodes that turn
    about Z alone. Anything else is a shader program's to compute."""
    node, output = source(socket)
    if node is not None and node.type != "TEX_IMAGE":
        if node.type not in color_nodes.SUPPORTED:
            return False
        try:
            node = color_nodes.image_node(socket)
        except color_nodes.Unsupported:
            return False
    if node is None or getattr(node, "projection", "FLAT") != "FLAT":
        return False
    vector, output = source(node.inputs.get("Vector"))
    while vector is not None and vector.type == "MAPPING":
        if any(s.is_linked for s in vector.inputs if s.name != "Vector"):
            return False
        rotation = vector.inputs.get("Rotation")
        if rotation is not None and (abs(rotation.default_value[0]) > 1e-6 or abs(rotation.default_value[1]) > 1e-6):
            return False
        if getattr(vector, "vector_type", "POINT") not in ("POINT", "TEXTURE", "VECTOR"):
            return False
        vector, output = source(vector.inputs.get("Vector"))
    if vector is None or vector.type == "UVMAP":
        return True
    return vector.type == "TEX_COORD" and output.name in ("UV", "Generated", "Object") and \
        getattr(vector, "object", None) is None


def program_of(socket, material_name, warnings, cache=None, times=None):
    """The TextureRef (encoding PROGRAM) of the shader program that computes what feeds `socket` (times
    what feeds number input `times`, when given), or None (with nothing said: the caller goes on to its
    other readings, which name the node they cannot read)."""
    from ..graph.compiler import Unsupported, compile_product, compile_socket
    said = []
    try:
        program = (compile_socket(socket, material_name, said, cache) if times is None
                   else compile_product(socket, times, material_name, said, cache))
    except Unsupported as error:
        if isinstance(cache, Reading):
            cache.unprogrammed[(material_name, socket.node.name, socket.identifier)] = str(error)
        return None
    warnings.extend(said)
    key = ("program", material_name, socket.node.name, socket.identifier, times is not None,
           program.words.tobytes(), program.constants.tobytes())
    return TextureRef(key, f"{material_name} ({socket.name}, nodes)", program, "PROGRAM", "LINEAR", "REPEAT", "",
                      IDENTITY_UV_MAP, "PROGRAM")


def shared_program(textures, material_name, cache=None):
    """The TextureRef (encoding PROGRAM) of one program whose outputs are what the programs among
    `textures` (TextureRefs or None, at most programs.OUTPUTS) compute, in order (zeros for the others), a
    node they share computed once; None where fewer than two are programs or they cannot be computed
    together."""
    from ..graph.compiler import Unsupported, compile_shared
    programs = [isinstance(t, TextureRef) and t.encoding == "PROGRAM" for t in textures]
    if sum(programs) < 2 or any(p and not t.pixels.sources for p, t in zip(programs, textures)):
        return None         # (a hit reads every program slot from it: each must be there)
    sources = [t.pixels.sources[0] if p else None for p, t in zip(programs, textures)]
    try:
        program = compile_shared(sources, material_name, [], cache)     # (each program said its warnings)
    except Unsupported:
        return None
    key = ("program", material_name, "shared", tuple(getattr(t, "key", None) for t in textures),
           program.words.tobytes(), program.constants.tobytes())
    return TextureRef(key, f"{material_name} (its slots' programs at once)", program, "PROGRAM", "LINEAR",
                      "REPEAT", "", IDENTITY_UV_MAP, "PROGRAM")


# Nodes whose output depends on the view, the light's path or the shading point's surroundings: a bake
# into the surface's texture cannot hold them (a Wireframe only with its width in pixels).
_VIEW_DEPENDENT = {"FRESNEL", "LAYER_WEIGHT", "LIGHT_PATH", "NEW_GEOMETRY", "CAMERA", "AMBIENT_OCCLUSION",
                   "BEVEL", "WIREFRAME", "TEX_COORD_REFLECTION"}


def view_dependent(socket):
    """The label of a node upstream of `socket` whose value depends on the view (or the Texture Coordinate
    node's Camera, Window or Reflection output); None when there is none."""
    seen, todo = set(), [socket]
    while todo:
        for link in todo.pop().links:
            node = link.from_node
            if node.type == "TEX_COORD" and link.from_socket.name in ("Camera", "Window", "Reflection"):
                return f"Texture Coordinate's {link.from_socket.name} output"
            if node.type in _VIEW_DEPENDENT and not (node.type == "WIREFRAME" and not node.use_pixel_size):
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
        self.unprogrammed = {}     # (material, node, input) -> why no shader program computes it
        self.probing = probing     # a reading that only looks for inputs to bake: no image's pixels read


def _baked(socket, material_name, warnings, cache, what):
    """The TextureRef of input `socket` (driven through `what`, or through the node the shader programs
    could not compute, when the reading knows it) baked by Cycles when the reading allows it, else None,
    with a warning either way."""
    owner = f"Material '{material_name}'"
    if isinstance(cache, Reading):
        what = cache.unprogrammed.get((material_name, socket.node.name, socket.identifier), what)
    seeing = view_dependent(socket)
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



def _image_texture(node, material_name, warnings, cache, coordinates=True):
    """The TextureRef of an Image Texture node (its coordinates read as the image slots read them unless
    `coordinates` is off: a shader program computes them itself)."""
    image = node.image
    owner = f"Material '{material_name}'"
    pixels, encoding = image_pixels(image, owner, warnings, cache)
    projection = getattr(node, "projection", "FLAT")
    if projection != "FLAT":
        warnings.append(f"{owner}: the image texture's {projection.title()} projection is read as Flat")
    interpolation = INTERPOLATION.get(node.interpolation, "LINEAR")
    extension = node.extension if node.extension in ("REPEAT", "EXTEND", "CLIP", "MIRROR") else "REPEAT"
    kind, uv_layer, uv_map = (_coordinates(node.inputs.get("Vector"), material_name, warnings) if coordinates
                              else ("UV", "", IDENTITY_UV_MAP))
    name = image.name if image is not None else "(none)"
    key = (image.name_full if image is not None else None, image.colorspace_settings.name if image else "",
           interpolation, extension)
    return TextureRef(key, name, pixels, encoding, interpolation, extension, uv_layer, tuple(uv_map), kind)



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

