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
Only constant inputs are read: a linked input (a texture, a math node) falls
back to the socket's own value, and anything not modelled is named in a
warning with the material.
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


# Principled inputs whose effect Photon Map does not model, with their neutral values.
_PRINCIPLED_IGNORED = {"Subsurface Weight": 0.0, "Coat Weight": 0.0, "Sheen Weight": 0.0, "Anisotropic": 0.0,
                       "Thin Film Thickness": 0.0}

_ZERO = (0.0, 0.0, 0.0)


def material_row(material, warnings):
    """Core material fields (see core.scene.Materials) for a Blender material; None -> default grey."""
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
    row = shader_row(surface, name, warnings)
    row["name"] = name
    return row


def _blank():
    return dict(diffuse=_ZERO, specular=_ZERO, transmission=_ZERO, emission=_ZERO, ior=1.5, roughness=0.0,
                coat=0.0, coat_ior=1.5)


def _scale(c, k):
    return tuple(k * x for x in c)


def shader_row(node, material_name, warnings):
    """The d / s / t fields of the shader tree whose output is `node`."""
    value = lambda input_name, default=None: _value(node, input_name, material_name, warnings, default)
    row = _blank()
    kind = node.type
    if kind == "BSDF_DIFFUSE":
        row["diffuse"] = _rgb(value("Color"))
    elif kind == "BSDF_PRINCIPLED":
        base = _rgb(value("Base Color"))
        metallic = float(min(max(value("Metallic", 0.0), 0.0), 1.0))
        glass = float(min(max(value("Transmission Weight", 0.0), 0.0), 1.0))
        ior = float(value("IOR", 1.5))
        level = float(max(value("Specular IOR Level", 0.5), 0.0))
        dielectric = (1.0 - metallic) * (1.0 - glass)
        row.update(diffuse=_scale(base, dielectric), specular=_scale(base, metallic),
                   transmission=_scale(base, (1.0 - metallic) * glass), ior=ior,
                   roughness=float(value("Roughness", 0.5)))
        # The dielectric layer over the diffuse base: F0 of the IOR, scaled by
        # 2 x Specular IOR Level (0.5 is the IOR's own), as the IOR that has it.
        f0 = min(((ior - 1.0) / (ior + 1.0)) ** 2 * 2.0 * level, 0.999)
        if f0 > 0.0 and dielectric > 0.0:
            root = f0 ** 0.5
            row.update(coat=dielectric, coat_ior=(1.0 + root) / (1.0 - root))
        strength = float(value("Emission Strength", 0.0))
        row["emission"] = _scale(_rgb(value("Emission Color")), strength)
        ignored = [k for k, neutral in _PRINCIPLED_IGNORED.items()
                   if node.inputs.get(k) is not None and float(node.inputs[k].default_value) != neutral]
        if ignored:
            warnings.append(f"Material '{material_name}': Principled BSDF {', '.join(ignored)} "
                            "are not modelled by Photon Map and are ignored")
    elif kind in ("BSDF_GLOSSY", "BSDF_ANISOTROPIC"):
        row.update(specular=_rgb(value("Color")), roughness=float(value("Roughness", 0.0)))
    elif kind == "BSDF_METALLIC":
        row.update(specular=_rgb(value("Base Color")), roughness=float(value("Roughness", 0.0)))
    elif kind == "BSDF_GLASS":
        row.update(transmission=_rgb(value("Color")), ior=float(value("IOR", 1.5)),
                   roughness=float(value("Roughness", 0.0)))
    elif kind == "BSDF_REFRACTION":
        row.update(transmission=_rgb(value("Color")), ior=float(value("IOR", 1.5)),
                   roughness=float(value("Roughness", 0.0)))
        warnings.append(f"Material '{material_name}': Refraction BSDF is rendered as glass (it also reflects)")
    elif kind == "BSDF_TRANSPARENT":
        # straight through: an interface of IOR 1 never reflects or bends
        row.update(transmission=_rgb(value("Color")), ior=1.0)
    elif kind == "EMISSION":
        row["emission"] = _scale(_rgb(value("Color")), float(value("Strength", 1.0)))
    elif kind in ("MIX_SHADER", "ADD_SHADER"):
        inputs = [sock for sock in node.inputs if sock.type == "SHADER"]
        if kind == "MIX_SHADER":
            fac = float(min(max(value("Factor", 0.5) if node.inputs.get("Factor") else value("Fac", 0.5), 0.0), 1.0))
            weights = (1.0 - fac, fac)
        else:
            weights = (1.0, 1.0)
        parts = [(w, shader_row(_linked_node(sock), material_name, warnings) if sock.is_linked else _blank())
                 for w, sock in zip(weights, inputs)]
        for key in ("diffuse", "specular", "transmission", "emission"):
            row[key] = tuple(sum(w * part[key][i] for w, part in parts) for i in range(3))
        row["coat"] = sum(w * part["coat"] for w, part in parts)
        # one roughness and IOR per material: the heavier specular part's
        main = max(parts, key=lambda wp: wp[0] * (sum(wp[1]["specular"]) + sum(wp[1]["transmission"]) + wp[1]["coat"]))
        row.update(ior=main[1]["ior"], roughness=main[1]["roughness"], coat_ior=main[1]["coat_ior"])
    else:
        color = node.inputs.get("Color") or node.inputs.get("Base Color")
        row["diffuse"] = _rgb(color.default_value) if color is not None else (0.8, 0.8, 0.8)
        warnings.append(f"Material '{material_name}': the {node.bl_label} shader is not supported; "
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
