"""The colour nodes between an Image Texture and a shader's input, evaluated once per texel at export.

A chain such as Image Texture -> Hue/Saturation/Value -> Mix (Multiply) -> Base Color is a function of the
image's colour alone when every other input is a constant: evaluated over the image's texels, it gives a
new image that the core looks up like any other. Supported: Mix (and the older MixRGB) on colours and
numbers with the blend modes below, Invert, Hue/Saturation/Value, Brightness/Contrast, Gamma, Color Ramp,
Separate and Combine Color (RGB and HSV; the older Separate and Combine RGB), RGB to BW and Math, each as
Cycles evaluates it. Cycles interpolates the image first and then applies the nodes; here the nodes come
first, which is the same for Closest interpolation and differs only between texels otherwise.

`image_node(socket)` finds the one Image Texture node the chain reads (raising Unsupported, which names
the node, for anything else), and `evaluate(socket, image, pixels)` the chain's value over the image's
linear pixels (h, w, 3): an (h, w, 3) colour, or an (h, w) number.
"""

import numpy as np

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])

_MIX_BLENDS = ("MIX", "ADD", "MULTIPLY", "SUBTRACT", "SCREEN", "DIVIDE", "DIFFERENCE", "DARKEN", "LIGHTEN",
               "OVERLAY")
SUPPORTED = {"MIX", "MIX_RGB", "INVERT", "HUE_SAT", "BRIGHTCONTRAST", "GAMMA", "VALTORGB", "SEPARATE_COLOR",
             "COMBINE_COLOR", "SEPARATE_RGB", "COMBINE_RGB", "RGBTOBW", "MATH"}
_MATH = {
    "ADD": lambda a, b: a + b, "SUBTRACT": lambda a, b: a - b, "MULTIPLY": lambda a, b: a * b,
    "DIVIDE": lambda a, b: np.divide(a, b, out=np.zeros(np.broadcast(a, b).shape), where=b != 0.0),
    "POWER": lambda a, b: np.where(a >= 0.0, np.power(np.abs(a), b), 0.0),
    "MINIMUM": np.minimum, "MAXIMUM": np.maximum,
    "LESS_THAN": lambda a, b: (a < b).astype(np.float64), "GREATER_THAN": lambda a, b: (a > b).astype(np.float64),
}


class Unsupported(Exception):
    """A node the chain cannot evaluate per texel; the message names it."""


def source(socket):
    """(node, output socket) that feeds `socket` through any reroutes; (None, None) when unlinked."""
    if socket is None or not socket.is_linked:
        return None, None
    link = socket.links[0]
    while link.from_node.type == "REROUTE":
        if not link.from_node.inputs[0].is_linked:
            return None, None
        link = link.from_node.inputs[0].links[0]
    return link.from_node, link.from_socket


def _used_inputs(node):
    """The inputs of `node` that its evaluation reads (the Mix node has one set per data type)."""
    if node.type == "MIX" and node.data_type in ("RGBA", "FLOAT"):
        kind = "Color" if node.data_type == "RGBA" else "Float"
        names = {"Factor_Float", f"A_{kind}", f"B_{kind}"}
        return [s for s in node.inputs if s.identifier in names]
    return [s for s in node.inputs if s.enabled]


def image_node(socket):
    """The one Image Texture node that the chain feeding `socket` reads."""
    found = []

    def walk(sock):
        node, output = source(sock)
        if node is None:
            return
        if node.type == "TEX_IMAGE":
            if output.name != "Color":
                raise Unsupported(f"the Image Texture's {output.name} output")
            if all(n != node for n in found):
                found.append(node)
            return
        if node.type not in SUPPORTED:
            raise Unsupported(f"a {node.bl_label} node ('{node.name}')")
        for s in _used_inputs(node):
            walk(s)

    walk(socket)
    if len(found) != 1:
        raise Unsupported("no Image Texture" if not found else
                          f"{len(found)} Image Textures ({', '.join(n.name for n in found)}) in one chain")
    return found[0]


def as_color(x):
    x = np.asarray(x, np.float64)
    if x.ndim == 0:
        return np.full(3, float(x))
    if x.ndim == 1:
        return x[:3]
    return x if x.shape[-1] == 3 and x.ndim == 3 else np.repeat(x[..., None], 3, axis=-1)


def as_number(x):
    x = np.asarray(x, np.float64)
    if x.ndim == 1 or (x.ndim == 3 and x.shape[-1] == 3):
        return x[..., :3] @ LUMINANCE
    return x


def evaluate(socket, image, pixels):
    """The value flowing into `socket` over the image's pixels (h, w, 3) linear."""
    node, output = source(socket)
    if node is None:
        value = socket.default_value
        try:
            return np.array(tuple(value), np.float64)[:3]
        except TypeError:
            return np.float64(value)
    if node == image:
        return np.asarray(pixels, np.float64)
    return _node_output(node, output, image, pixels)


def _inputs(node, image, pixels):
    return {s.identifier: evaluate(s, image, pixels) for s in _used_inputs(node)}


def _node_output(node, output, image, pixels):
    kind = node.type
    v = _inputs(node, image, pixels)
    if kind == "MIX":
        if node.data_type not in ("RGBA", "FLOAT"):
            raise Unsupported(f"a Mix node on {node.data_type.lower()}s ('{node.name}')")
        factor = as_number(v["Factor_Float"])
        if getattr(node, "clamp_factor", True):
            factor = np.clip(factor, 0.0, 1.0)
        if node.data_type == "RGBA":
            out = _mix(node.blend_type, factor, as_color(v["A_Color"]), as_color(v["B_Color"]), node.name)
            return np.clip(out, 0.0, 1.0) if node.clamp_result else out
        a, b = as_number(v["A_Float"]), as_number(v["B_Float"])
        return (1.0 - factor) * a + factor * b
    if kind == "MIX_RGB":
        factor = np.clip(as_number(v["Fac"]), 0.0, 1.0)
        out = _mix(node.blend_type, factor, as_color(v["Color1"]), as_color(v["Color2"]), node.name)
        return np.clip(out, 0.0, 1.0) if node.use_clamp else out
    if kind == "INVERT":
        factor, color = _factor(v["Fac"]), as_color(v["Color"])
        return (1.0 - factor) * color + factor * (1.0 - color)
    if kind == "HUE_SAT":
        color = as_color(v["Color"])
        hsv = rgb_to_hsv(color)
        h = np.mod(hsv[..., 0] + as_number(v["Hue"]) + 0.5, 1.0)
        s = np.clip(hsv[..., 1] * as_number(v["Saturation"]), 0.0, 1.0)
        value = hsv[..., 2] * as_number(v["Value"])
        out = hsv_to_rgb(np.stack(np.broadcast_arrays(h, s, value), axis=-1))
        factor = _factor(v["Fac"])
        return np.maximum((1.0 - factor) * color + factor * out, 0.0)
    if kind == "BRIGHTCONTRAST":
        contrast, bright = _per_channel(v["Contrast"]), _per_channel(v["Bright"])
        return np.maximum((1.0 + contrast) * as_color(v["Color"]) + (bright - 0.5 * contrast), 0.0)
    if kind == "GAMMA":
        gamma = _per_channel(v["Gamma"])
        color = as_color(v["Color"])
        return np.where(color > 0.0, np.power(np.maximum(color, 0.0), gamma), color)
    if kind == "VALTORGB":
        if output.name != "Color":
            raise Unsupported(f"the Color Ramp's {output.name} output ('{node.name}')")
        return _ramp(node, as_number(v["Fac"]))
    if kind in ("SEPARATE_COLOR", "SEPARATE_RGB"):
        color = as_color(v.get("Color", v.get("Image")))
        mode = getattr(node, "mode", "RGB")
        if mode == "HSV":
            color = rgb_to_hsv(color)
        elif mode != "RGB":
            raise Unsupported(f"Separate Color in {mode} mode ('{node.name}')")
        return color[..., [o.identifier for o in node.outputs].index(output.identifier)]
    if kind in ("COMBINE_COLOR", "COMBINE_RGB"):
        channels = [as_number(v[s.identifier]) for s in _used_inputs(node)][:3]
        out = np.stack(np.broadcast_arrays(*channels), axis=-1)
        mode = getattr(node, "mode", "RGB")
        if mode == "HSV":
            return hsv_to_rgb(out)
        if mode != "RGB":
            raise Unsupported(f"Combine Color in {mode} mode ('{node.name}')")
        return out
    if kind == "RGBTOBW":
        return as_number(v["Color"])
    if kind == "MATH":
        operation = _MATH.get(node.operation)
        if operation is None:
            raise Unsupported(f"Math's {node.operation.replace('_', ' ').title()} ('{node.name}')")
        values = [as_number(evaluate(s, image, pixels)) for s in node.inputs if s.enabled][:2]
        out = operation(*np.broadcast_arrays(*values))
        return np.clip(out, 0.0, 1.0) if node.use_clamp else out
    raise Unsupported(f"a {node.bl_label} node ('{node.name}')")


def _per_channel(x):
    """A number, shaped to scale a colour (an (h, w) image gains a channel axis)."""
    x = as_number(x)
    return x[..., None] if np.ndim(x) else x


def _factor(x):
    return np.clip(_per_channel(x), 0.0, 1.0)


def _mix(blend, factor, a, b, name):
    if blend not in _MIX_BLENDS:
        raise Unsupported(f"Mix's {blend.replace('_', ' ').title()} blend ('{name}')")
    t = factor[..., None] if np.ndim(factor) else factor
    a, b = np.broadcast_arrays(a, b)
    if blend == "MIX":
        return (1.0 - t) * a + t * b
    if blend == "ADD":
        return a + t * b
    if blend == "MULTIPLY":
        return a * ((1.0 - t) + t * b)
    if blend == "SUBTRACT":
        return a - t * b
    if blend == "SCREEN":
        return 1.0 - ((1.0 - t) + t * (1.0 - b)) * (1.0 - a)
    if blend == "DIVIDE":
        return np.where(b != 0.0, (1.0 - t) * a + t * a / np.where(b != 0.0, b, 1.0), a)
    if blend == "DIFFERENCE":
        return (1.0 - t) * a + t * np.abs(a - b)
    if blend == "DARKEN":
        return (1.0 - t) * a + t * np.minimum(a, b)
    if blend == "LIGHTEN":
        return (1.0 - t) * a + t * np.maximum(a, b)
    # OVERLAY
    return np.where(a < 0.5, a * ((1.0 - t) + 2.0 * t * b), 1.0 - ((1.0 - t) + 2.0 * t * (1.0 - b)) * (1.0 - a))


def _ramp(node, fac, steps=1024):
    """The Color Ramp at fac, from a table of Blender's own evaluation of it (as Cycles tabulates it)."""
    ramp = node.color_ramp
    positions = np.linspace(0.0, 1.0, steps + 1)
    table = np.array([tuple(ramp.evaluate(float(p)))[:3] for p in positions], np.float64)
    x = np.clip(np.asarray(fac, np.float64), 0.0, 1.0) * steps
    if ramp.interpolation == "CONSTANT":
        return table[np.minimum(np.floor(x).astype(np.int64), steps)]
    i = np.minimum(np.floor(x).astype(np.int64), steps - 1)
    f = (x - i)[..., None]
    return (1.0 - f) * table[i] + f * table[i + 1]


def rgb_to_hsv(rgb):
    rgb = np.asarray(rgb, np.float64)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    high = np.max(rgb, axis=-1)
    low = np.min(rgb, axis=-1)
    spread = high - low
    s = np.divide(spread, high, out=np.zeros_like(high), where=high != 0.0)
    safe = np.where(spread != 0.0, spread, 1.0)
    rc, gc, bc = (high - r) / safe, (high - g) / safe, (high - b) / safe
    h = np.where(r == high, bc - gc, np.where(g == high, 2.0 + rc - bc, 4.0 + gc - rc))
    h = np.where(spread != 0.0, np.mod(h / 6.0, 1.0), 0.0)
    return np.stack([h, s, high], axis=-1)


def hsv_to_rgb(hsv):
    hsv = np.asarray(hsv, np.float64)
    h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    h6 = np.mod(h, 1.0) * 6.0
    i = np.floor(h6).astype(np.int64) % 6
    f = h6 - np.floor(h6)
    p, q, t = v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f))
    choices = [np.stack(c, axis=-1) for c in ((v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q))]
    out = np.zeros(h.shape + (3,))
    for k, c in enumerate(choices):
        out = np.where((i == k)[..., None], c, out)
    return out
