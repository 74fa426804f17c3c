"""Blender materials and worlds -> rows of the core material table and the background radiance.

A material is read from the shader node linked to its active Material Output's
Surface. Only constant inputs are read: a linked input (a texture, a math
node) falls back to the socket's own value, with a warning naming the material.
"""

import numpy as np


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


def _output_node(tree, output_type):
    outputs = [n for n in tree.nodes if n.type == output_type]
    for n in outputs:
        if getattr(n, "is_active_output", False) and getattr(n, "target", "ALL") in ("ALL", "CYCLES"):
            return n
    return outputs[0] if outputs else None


def _linked_node(socket):
    if socket is None or not socket.is_linked:
        return None
    link = socket.links[0]
    node = link.from_node
    while node.type == "REROUTE" and node.inputs[0].is_linked:
        node = node.inputs[0].links[0].from_node
    return node


def material_row(material, warnings):
    """Core material fields (see core.scene.Materials) for a Blender material; None -> default grey."""
    if material is None:
        return dict(name="Default")
    name = material.name
    row = dict(name=name)
    tree = material.node_tree
    surface = None
    if tree is not None:
        output = _output_node(tree, "OUTPUT_MATERIAL")
        surface = _linked_node(output.inputs.get("Surface")) if output is not None else None
    if surface is None:
        # No shader nodes: the viewport colour is the best meaning of the material.
        row["diffuse"] = _rgb(material.diffuse_color)
        return row

    kind = surface.type
    if kind == "BSDF_DIFFUSE":
        row["diffuse"] = _rgb(_value(surface, "Color", name, warnings))
    elif kind == "BSDF_PRINCIPLED":
        row["diffuse"] = _rgb(_value(surface, "Base Color", name, warnings))
        strength = _value(surface, "Emission Strength", name, warnings, 0.0)
        row["emission"] = tuple(c * strength for c in _rgb(_value(surface, "Emission Color", name, warnings)))
        row["roughness"] = _value(surface, "Roughness", name, warnings, 0.5)
        row["ior"] = _value(surface, "IOR", name, warnings, 1.5)
    elif kind == "EMISSION":
        strength = _value(surface, "Strength", name, warnings, 1.0)
        row["diffuse"] = (0.0, 0.0, 0.0)
        row["emission"] = tuple(c * strength for c in _rgb(_value(surface, "Color", name, warnings)))
    else:
        color = surface.inputs.get("Color") or surface.inputs.get("Base Color")
        row["diffuse"] = _rgb(color.default_value) if color is not None else (0.8, 0.8, 0.8)
        warnings.append(f"Material '{name}': the {surface.bl_label} shader is not supported yet; "
                        "rendering it as a diffuse surface of its colour")
    return row


def world_radiance(world, warnings):
    """Constant background radiance (3,) of a Blender world; black for no world."""
    if world is None:
        return np.zeros(3)
    tree = world.node_tree
    if tree is None:
        return np.array(world.color[:3], dtype=np.float64)
    output = _output_node(tree, "OUTPUT_WORLD")
    node = _linked_node(output.inputs.get("Surface")) if output is not None else None
    if node is None:
        return np.zeros(3)
    if node.type != "BACKGROUND":
        warnings.append(f"World '{world.name}': the {node.bl_label} node is not supported; the world is black")
        return np.zeros(3)
    color = node.inputs["Color"]
    strength = node.inputs["Strength"]
    if color.is_linked or strength.is_linked:
        warnings.append(f"World '{world.name}': only a constant background colour is supported; "
                        "the linked texture is replaced by the Background node's own colour")
    return np.array(color.default_value[:3], dtype=np.float64) * float(strength.default_value)
