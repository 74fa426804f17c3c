"""The Principled BSDF's reader: metallic m and transmission w split the base colour C into s = m C,
t = (1 - m) w C, d = (1 - m)(1 - w) C, the last under a dielectric coat whose Fresnel reflectance is the
IOR's scaled by 2 x Specular IOR Level; Emission Color x Strength; Alpha. A texture on Metallic or on
Transmission Weight blends the rows at 0 and at 1 by its value."""

from dataclasses import replace

from ...core.scene import TEXTURE_DIFFUSE, TEXTURE_SPECULAR, TEXTURE_TRANSMISSION
from .inputs import NO_IMAGE, Inputs, multiscatter, scale, textured

# Principled inputs whose effect Photon Map does not model, with their neutral values.
IGNORED = {"Subsurface Weight": 0.0, "Coat Weight": 0.0, "Sheen Weight": 0.0, "Anisotropic": 0.0,
           "Thin Film Thickness": 0.0}


def principled(node, context):
    inputs = Inputs(node, context)
    base, texture = inputs.color("Base Color")
    metal, metal_texture = inputs.number("Metallic", 0.0)
    glass, glass_texture = inputs.number("Transmission Weight", 0.0)
    ior = float(inputs.value("IOR", 1.5))
    level = float(max(inputs.value("Specular IOR Level", 0.5), 0.0))
    rough, rough_texture = inputs.number("Roughness", 0.5)
    surface = replace(context.blank(), ior=ior, roughness=rough, roughness_texture=rough_texture,
                      multiscatter=multiscatter(node))

    def layers(metal, glass):
        return _layers(surface, base, texture, level, metal, glass)

    # The surface is linear in Metallic and in Transmission Weight: a texture on one picks, hit by hit,
    # between the rows at 0 and at 1 with its value as the probability.
    if metal_texture != NO_IMAGE:
        if glass_texture != NO_IMAGE:
            context.warn("Principled BSDF's Metallic and Transmission Weight both come from textures; Photon "
                         "Map reads Metallic's, and Transmission Weight takes its own value")
        row = replace(layers(0.0, glass), mix_with=layers(1.0, glass), mix_texture=metal_texture)
    elif glass_texture != NO_IMAGE:
        row = replace(layers(metal, 0.0), mix_with=layers(metal, 1.0), mix_texture=glass_texture)
    else:
        row = layers(metal, glass)
    radiance, glow_texture = inputs.emission("Emission Color", "Emission Strength", 0.0)
    alpha, alpha_texture = inputs.alpha()
    row = replace(row, emission=radiance, emission_texture=glow_texture if any(radiance) else NO_IMAGE,
                  alpha=alpha, alpha_texture=alpha_texture)
    ignored = [name for name, neutral in IGNORED.items()
               if node.inputs.get(name) is not None and float(node.inputs[name].default_value) != neutral]
    if ignored:
        context.warn(f"Principled BSDF {', '.join(ignored)} are not modelled by Photon Map and are ignored")
    return row


def _layers(surface, base, texture, level, metal, glass):
    """The surface at Metallic `metal` and Transmission Weight `glass` (each clamped to [0, 1])."""
    metal, glass = float(min(max(metal, 0.0), 1.0)), float(min(max(glass, 0.0), 1.0))
    dielectric = (1.0 - metal) * (1.0 - glass)
    part = replace(surface, diffuse=scale(base, dielectric), specular=scale(base, metal),
                   transmission=scale(base, (1.0 - metal) * glass))
    part = textured(part, texture, TEXTURE_DIFFUSE | TEXTURE_SPECULAR | TEXTURE_TRANSMISSION)
    # The dielectric layer over the diffuse base: F0 of the IOR, scaled by
    # 2 x Specular IOR Level (0.5 is the IOR's own), as the IOR that has it.
    ior = surface.ior
    f0 = min(((ior - 1.0) / (ior + 1.0)) ** 2 * 2.0 * level, 0.999)
    if f0 > 0.0 and dielectric > 0.0:
        root = f0 ** 0.5
        part = replace(part, coat=dielectric, coat_ior=(1.0 + root) / (1.0 - root))
    return part
