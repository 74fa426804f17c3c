"""Shader nodes -> the core's material record (core.scene.MaterialRow): one reader per node type.

A material is read from the shader node linked to its active Material Output's Surface. READERS maps a
node's type to its reader (bsdfs, principled, mix), which reads the node's own sockets (inputs.Inputs) and
returns the record; read_shader then bends the record's shading normal by what drives the node's Normal
input, the same for every shader. A shader's colour may come from an Image Texture node (textures), whose
TextureRef the record then holds in place of an image's index until the exporter registers it; a shader
without a reader is read as a diffuse surface of its colour, and anything not modelled is named in a
warning with the material.
"""

from dataclasses import replace
from typing import Callable, NamedTuple

from ...core.scene import MaterialRow
from . import bsdfs, mix, principled
from .inputs import NO_IMAGE, NO_ROW, Context, Inputs
from .sockets import linked_node, output_node, rgb


class Reader(NamedTuple):
    """A node type's reader: `read(node, Context)` gives its MaterialRow; bl_idname is the node's class, as
    a node tree's nodes.new() makes one."""

    bl_idname: str
    read: Callable


READERS = {
    "BSDF_PRINCIPLED": Reader("ShaderNodeBsdfPrincipled", principled.principled),
    "BSDF_DIFFUSE": Reader("ShaderNodeBsdfDiffuse", bsdfs.diffuse),
    # the Glossy and Anisotropic BSDF are one node since Blender 4.0 (of type BSDF_GLOSSY)
    "BSDF_GLOSSY": Reader("ShaderNodeBsdfGlossy", bsdfs.glossy),
    "BSDF_METALLIC": Reader("ShaderNodeBsdfMetallic", bsdfs.metallic),
    "BSDF_GLASS": Reader("ShaderNodeBsdfGlass", bsdfs.glass),
    "BSDF_REFRACTION": Reader("ShaderNodeBsdfRefraction", bsdfs.refraction),
    "BSDF_TRANSPARENT": Reader("ShaderNodeBsdfTransparent", bsdfs.transparent),
    "EMISSION": Reader("ShaderNodeEmission", bsdfs.emission),
    "MIX_SHADER": Reader("ShaderNodeMixShader", mix.mix_shader),
    "ADD_SHADER": Reader("ShaderNodeAddShader", mix.add_shader),
}


def read_shader(node, context):
    """The MaterialRow of the shader tree whose output is `node`, its normal bent by the node's Normal."""
    reader = READERS.get(node.type)
    row = (reader.read if reader is not None else bsdfs.unsupported)(node, context)
    if node.inputs.get("Normal") is None:
        return row
    texture, strength, distance = Inputs(node, context).normal()
    normal = dict(normal_texture=texture, normal_strength=strength, bump_distance=distance)
    if row.mix_with != NO_ROW:
        row = replace(row, mix_with=replace(row.mix_with, **normal))
    return replace(row, **normal)


def read_material(material, warnings, cache=None):
    """The MaterialRow of a Blender material (None: the default grey); cache keeps the images already read
    (a Reading, or a dict). Its images are TextureRefs, and a blend's second row (mix_with) a MaterialRow."""
    if material is None:
        return MaterialRow()
    tree = material.node_tree
    surface = None
    if tree is not None:
        output = output_node(tree, "OUTPUT_MATERIAL")
        surface = linked_node(output.inputs.get("Surface")) if output is not None else None
    if surface is None:
        # No shader nodes: the viewport colour is the best meaning of the material.
        return MaterialRow(name=material.name, diffuse=rgb(material.diffuse_color))
    context = Context(material.name, warnings, {} if cache is None else cache, read_shader)
    row = read_shader(surface, context)
    displacement = output.inputs.get("Displacement")
    if displacement is not None and linked_node(displacement) is not None:
        row = _displaced(row, material, linked_node(displacement), context)
    return row


def _displaced(row, material, node, context):
    """The row with its Displacement output read as a bump (Cycles' default, Bump Only): a Displacement
    node's Height, less its Midlevel, times its Scale, bends the normal as a Bump node of that distance
    would; a bump or normal map on the shader itself wins, with a warning."""
    method = getattr(material, "displacement_method", "BUMP")
    if node.bl_idname != "ShaderNodeDisplacement":
        context.warn(f"its Displacement output comes from a {node.bl_label} node ('{node.name}'), which Photon Map "
                     "does not read; the surface is not displaced")
        return row
    if row.normal_texture != NO_IMAGE:
        context.warn("its Displacement output and a bump or normal map on its shader both bend the normal; Photon "
                     "Map reads the shader's")
        return row
    from .textures import program_of
    if method != "BUMP":
        context.warn(f"its Displacement output ({method.title()}) is read as a bump: Photon Map does not move the "
                     "surface")
    height = node.inputs.get("Height")
    texture = program_of(height, context.material, context.warnings, context.cache) if height.is_linked else None
    if texture is None:
        if height.is_linked:
            context.warn(f"its Displacement node's Height ('{node.name}') is driven by nodes Photon Map does not "
                         "evaluate; the surface is not displaced")
        return row
    if node.inputs.get("Normal") is not None and node.inputs["Normal"].is_linked:
        context.warn(f"the Displacement node's own Normal input ('{node.name}') is not evaluated")
    if getattr(node, "space", "OBJECT") == "OBJECT":
        pass    # (object space: the scale is the object's; read for an object of unit scale)
    scale = float(node.inputs["Scale"].default_value) if not node.inputs["Scale"].is_linked else 1.0
    if node.inputs["Scale"].is_linked:
        context.warn(f"the Displacement node's Scale ('{node.name}') is linked; Photon Map reads it as 1")
    bumped = dict(normal_texture=texture, normal_strength=1.0, bump_distance=scale)
    if row.mix_with != NO_ROW:
        row = replace(row, mix_with=replace(row.mix_with, **bumped))
    return replace(row, **bumped) if scale != 0.0 else row
