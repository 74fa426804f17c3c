"""Readers of Mix and Add Shader: the weighted sum of both shaders' records, as one material can hold it (one
colour texture, one roughness, IOR and normal map). A Mix Shader whose factor a texture gives blends two
records hit by hit instead, and one of a clear Transparent BSDF and a shader cuts holes (alpha)."""

from dataclasses import replace

import numpy as np

from .. import color_nodes
from .inputs import NO_IMAGE, NO_ROW, PARTS, textured
from .sockets import constant, linked_node, source
from .textures import linear_mean, linear_pixels, program_of, texture_of, view_dependent

_SUMMED = ("diffuse", "specular", "transmission", "emission")


def mix_shader(node, context):
    cut = _transparent_side(node)
    if cut is not None:
        return _cut_out(node, context, cut)
    weight = _mix_weight(node, context, programs=True)
    if weight != NO_IMAGE:
        return _blended(node, context, weight)
    fac = _mix_factor(node, context)
    return _summed(node, context, (1.0 - fac, fac))


def add_shader(node, context):
    return _summed(node, context, (1.0, 1.0))


def _shader_inputs(node):
    return [sock for sock in node.inputs if sock.type == "SHADER"]


def _cut_out(node, context, cut):
    """A Mix Shader of a clear Transparent BSDF and a shader: alpha, the other shader's share."""
    clear, other = cut
    row = context.shader(node.inputs[other])
    weight = _mix_weight(node, context)
    fac = _mix_factor(node, context)
    share, texture = (fac if other > clear else 1.0 - fac), NO_IMAGE
    if weight != NO_IMAGE:
        share, texture = 1.0, (weight if other > clear else _inverted(weight))
    if row.alpha_texture != NO_IMAGE and texture != NO_IMAGE:
        context.warn(f"Mix Shader '{node.name}' cuts holes by a texture in a shader that has an alpha texture "
                     "of its own; Photon Map reads the Mix Shader's")
    return replace(row, alpha=row.alpha * share, alpha_texture=texture if texture != NO_IMAGE else row.alpha_texture)


def _blended(node, context, weight):
    """A Mix Shader whose factor a texture gives: each hit takes one shader's record or the other's, the
    factor its probability."""
    first, second = ([context.shader(sock) for sock in _shader_inputs(node)] + [context.blank()] * 2)[:2]
    parts = []
    for part, which in ((first, "first"), (second, "second")):
        if part.mix_with != NO_ROW:
            context.warn(f"the {which} shader of Mix Shader '{node.name}' is itself blended by a texture; Photon "
                         "Map blends one level only and gives it its own first part")
            part = replace(part, mix_with=NO_ROW, mix_texture=NO_IMAGE)
        parts.append(part)
    first, second = parts
    if second.emission != first.emission:
        context.warn(f"Mix Shader '{node.name}' blends emission by a texture; Photon Map gives the surface its "
                     "first shader's emission")
    return replace(first, mix_with=second, mix_texture=weight)


def _summed(node, context, weights):
    """The weighted sum of a Mix or Add Shader's two shaders; the heavier specular part gives the roughness
    and IOR, the heavier normal-mapped part the normal map."""
    parts = [(w, context.shader(sock)) for w, sock in zip(weights, _shader_inputs(node))]
    parts = [(w, _flattened(part, node, context)) for w, part in parts]
    parts = _one_texture(parts, context)
    sums = {key: tuple(sum(w * getattr(part, key)[i] for w, part in parts) for i in range(3)) for key in _SUMMED}
    row = replace(context.blank(), **sums, coat=sum(w * part.coat for w, part in parts),
                  emission_texture=_emission_texture(parts, context), **_alpha(parts, context))
    # one roughness and IOR per material: the heavier specular part's
    _, main = max(parts, key=lambda wp: wp[0] * (sum(wp[1].specular) + sum(wp[1].transmission) + wp[1].coat))
    row = replace(row, ior=main.ior, roughness=main.roughness, coat_ior=main.coat_ior,
                  roughness_texture=main.roughness_texture, multiscatter=main.multiscatter)
    coloured = [part for w, part in parts if w > 0.0 and part.texture != NO_IMAGE]
    if coloured:
        use = 0
        for part in coloured:
            use |= part.texture_use
        row = textured(row, coloured[0].texture, use)
    normals = [(w, part) for w, part in parts if w > 0.0 and part.normal_texture != NO_IMAGE]
    if normals:
        # one shading normal per material: the heavier part's map
        w, part = max(normals, key=lambda wp: wp[0])
        if len({p.normal_texture.key for _, p in normals}) > 1:
            context.warn(f"a Mix or Add Shader joins shaders with different normal maps; Photon Map uses "
                         f"'{part.normal_texture.name}' for both")
        row = replace(row, normal_texture=part.normal_texture, normal_strength=part.normal_strength,
                      bump_distance=part.bump_distance)
    return row


def _emission_texture(parts, context):
    """The emission texture of a sum of parts: the first glowing part's."""
    glowing = [part for w, part in parts if w > 0.0 and any(part.emission)]
    if len(glowing) > 1 and any(part.emission_texture != NO_IMAGE for part in glowing):
        context.warn("a Mix or Add Shader joins two emissions, one of them textured; Photon Map gives their sum "
                     "the first one's texture")
    return glowing[0].emission_texture if glowing else NO_IMAGE


def _alpha(parts, context):
    """The alpha fields of a sum of parts: each part's share of what is there, and the first alpha texture."""
    total = sum(w for w, part in parts)
    alpha = sum(w * part.alpha for w, part in parts) / total if total > 0.0 else 1.0
    cutting = [part.alpha_texture for w, part in parts if w > 0.0 and part.alpha_texture != NO_IMAGE]
    if len(cutting) > 1:
        context.warn(f"a Mix or Add Shader joins shaders with alpha textures of their own; Photon Map reads "
                     f"'{cutting[0].name}'")
    return dict(alpha=alpha, alpha_texture=cutting[0] if cutting else NO_IMAGE)


def _transparent_side(node):
    """(index of the Transparent BSDF input, index of the other shader input) of a Mix Shader one of whose
    two shaders is a Transparent BSDF of white (a hole, as alpha makes it) and the other not; else None."""
    inputs = [i for i, sock in enumerate(node.inputs) if sock.type == "SHADER"]
    if len(inputs) != 2:
        return None
    clear = []
    for i in inputs:
        shader = linked_node(node.inputs[i])
        color = shader.inputs.get("Color") if shader is not None and shader.type == "BSDF_TRANSPARENT" else None
        clear.append(color is not None and not color.is_linked and min(color.default_value[:3]) >= 0.999)
    if clear[0] == clear[1]:
        return None
    return (inputs[0], inputs[1]) if clear[0] else (inputs[1], inputs[0])


def _inverted(texture):
    """A TextureRef whose luminance is 1 minus the given one's (its linear pixels, 1 - c)."""
    pixels = 1.0 - linear_pixels(texture.pixels, texture.encoding)
    return texture._replace(key=("inverted",) + tuple(texture.key), pixels=np.ascontiguousarray(pixels, np.float32),
                            encoding="LINEAR")


def _flattened(part, node, context):
    """A part of a Mix or Add Shader of a constant factor, without a blend of its own (a texture on a
    Principled's Metallic, a Mix Shader by a texture): its two records joined by the blend texture's mean,
    with a warning (one material holds one blend, and a constant mix has none)."""
    if part.mix_with == NO_ROW:
        return part
    weight, second = part.mix_texture, part.mix_with
    w = float(np.clip(mean_colour(weight, context) @ color_nodes.LUMINANCE, 0.0, 1.0))
    context.warn(f"a {node.bl_label} ('{node.name}') joins a shader blended by texture '{weight.name}'; Photon "
                 f"Map blends it by the texture's mean ({w:.2f})")
    sums = {key: tuple((1.0 - w) * a + w * b for a, b in zip(getattr(part, key), getattr(second, key)))
            for key in _SUMMED}
    return replace(part, **sums, coat=(1.0 - w) * part.coat + w * second.coat, mix_with=NO_ROW,
                   mix_texture=NO_IMAGE)


def _mix_factor_name(node):
    return "Factor" if node.inputs.get("Factor") is not None else "Fac"


def _mix_weight(node, context, programs=False):
    """The TextureRef of a Mix Shader's factor when nodes drive it (an Image Texture, through colour nodes
    or not, a shader program when `programs`, or anything Cycles bakes), else NO_IMAGE; texture_of names
    what it cannot read. A factor by the view (Fresnel, Layer Weight) only a program computes; without one
    it is left to _mix_factor."""
    socket = node.inputs.get(_mix_factor_name(node))
    if source(socket)[0] is None:
        return NO_IMAGE
    if view_dependent(socket) is not None:
        found = program_of(socket, context.material, context.warnings, context.cache) if programs else None
        return NO_IMAGE if found is None else found
    texture = texture_of(socket, context.material, context.warnings, context.cache, programs)
    return NO_IMAGE if texture is None else texture


def _mix_factor(node, context):
    """A Mix Shader's constant factor in [0, 1]: the socket's own value, with a warning when the view drives
    it (what else drives it, _mix_weight has tried and named)."""
    socket = node.inputs.get(_mix_factor_name(node))
    if socket.is_linked and source(socket)[0] is not None and view_dependent(socket) is None:
        value = socket.default_value
    else:
        value = constant(node, _mix_factor_name(node), context.material, context.warnings, 0.5)
    return float(min(max(value, 0.0), 1.0))


def _one_texture(parts, context):
    """The weighted parts of a Mix or Add Shader, as one material with one texture can hold them: when two
    textures would colour it, or a texture colours a part of d / s / t that an uncoloured shader adds to,
    every texture is replaced by its mean colour (with a warning)."""
    weighted = [part for w, part in parts if w > 0.0]
    coloured = [part for part in weighted if part.texture != NO_IMAGE]
    if not coloured:
        return parts
    keep = coloured[0].texture.key
    used = 0
    for part in coloured:
        used |= part.texture_use
    clash = any(part.texture.key != keep for part in coloured) or any(
        part.texture == NO_IMAGE and any(any(getattr(part, key)) for key, bit in PARTS if used & bit)
        for part in weighted)
    if not clash:
        return parts
    names = sorted({part.texture.name for part in coloured})
    context.warn(f"a Mix or Add Shader joins what image(s) {', '.join(names)} colour with what they do not; "
                 "Photon Map gives those parts the images' mean colour")
    return [(w, _mean_coloured(part, context)) for w, part in parts]


def mean_colour(texture, context):
    """The mean linear colour (3,) of a TextureRef's image; a shader program's (whose mean is not known
    before the render) is taken as mid grey, with a warning."""
    if texture.encoding == "PROGRAM":
        context.warn(f"the node graph '{texture.name}' is joined where one material holds one texture; Photon Map "
                     "takes it as mid grey (0.5) there")
        return np.full(3, 0.5)
    return linear_mean(texture.pixels, texture.encoding)


def _mean_coloured(part, context):
    """A shader part with its texture (if any) replaced by the texture's mean colour."""
    texture = part.texture
    if texture == NO_IMAGE:
        return part
    mean = mean_colour(texture, context)
    means = {key: tuple(float(c) * float(m) for c, m in zip(getattr(part, key), mean))
             for key, bit in PARTS if part.texture_use & bit}
    return replace(part, **means, texture=NO_IMAGE, texture_use=0)
