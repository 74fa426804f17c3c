"""Readers of the single-lobe shaders, as the article's d / s / t: Diffuse (d = Color), Glossy and Metallic
(s = Color, with roughness), Glass and Refraction (t = Color, with IOR and roughness: Fresnel splits
reflection and refraction), Transparent (t = Color at IOR 1), Emission (Color x Strength), and what is
read of a shader Photon Map does not model (a diffuse surface of its colour, with a warning)."""

from dataclasses import replace

from ...core.scene import TEXTURE_DIFFUSE, TEXTURE_SPECULAR, TEXTURE_TRANSMISSION
from .inputs import NO_IMAGE, Inputs, multiscatter, scale, textured
from .sockets import rgb


def diffuse(node, context):
    inputs = Inputs(node, context)
    color, texture = inputs.color("Color")
    return textured(replace(context.blank(), diffuse=color), texture, TEXTURE_DIFFUSE)


def glossy(node, context):
    """Glossy BSDF (since Blender 4.0 also the Anisotropic BSDF, whose anisotropy is not read)."""
    return _specular(node, context, "Color")


def metallic(node, context):
    """Metallic BSDF: its Base Color as the reflectance (neither the Edge Tint nor the complex IOR is read)."""
    return _specular(node, context, "Base Color")


def _specular(node, context, color_name):
    inputs = Inputs(node, context)
    color, texture = inputs.color(color_name)
    rough, rough_texture = inputs.number("Roughness", 0.0)
    row = replace(context.blank(), specular=color, roughness=rough, roughness_texture=rough_texture,
                  multiscatter=multiscatter(node))
    return textured(row, texture, TEXTURE_SPECULAR)


def glass(node, context):
    inputs = Inputs(node, context)
    color, texture = inputs.color("Color")
    rough, rough_texture = inputs.number("Roughness", 0.0)
    row = replace(context.blank(), transmission=color, ior=float(inputs.value("IOR", 1.5)), roughness=rough,
                  roughness_texture=rough_texture)
    return textured(row, texture, TEXTURE_TRANSMISSION)


def refraction(node, context):
    row = glass(node, context)
    context.warn("Refraction BSDF is rendered as glass (it also reflects)")
    return row


def transparent(node, context):
    # straight through: an interface of IOR 1 never reflects or bends
    color, texture = Inputs(node, context).color("Color")
    return textured(replace(context.blank(), transmission=color, ior=1.0), texture, TEXTURE_TRANSMISSION)


def emission(node, context):
    inputs = Inputs(node, context)
    radiance, glow_texture = inputs.emission("Color", "Strength", 1.0)
    return replace(context.blank(), emission=radiance, emission_texture=glow_texture if any(radiance) else NO_IMAGE)


def unsupported(node, context):
    """A shader without a reader of its own: a diffuse surface of its colour (grey without one)."""
    color_socket = node.inputs.get("Color") or node.inputs.get("Base Color")
    color = rgb(color_socket.default_value) if color_socket is not None else (0.8, 0.8, 0.8)
    context.warn(f"the {node.bl_label} shader is not supported; rendering it as a diffuse surface of its colour")
    return replace(context.blank(), diffuse=color)
