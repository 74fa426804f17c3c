"""The shader node readers (blender/nodes): every node type the registry lists is read from a default node of
that type into the core's material record, and the record refuses a field it does not have."""

import numpy as np
import pytest

pytestmark = pytest.mark.blender


def _color(node, name):
    return tuple(node.inputs[name].default_value[:3])


def _scaled(color, k):
    return tuple(k * c for c in color)


# What each reader gives of a node with Blender's default inputs, in the node's own socket values.
EXPECTED = {
    "BSDF_PRINCIPLED": lambda n: dict(diffuse=_color(n, "Base Color"), roughness=n.inputs["Roughness"].default_value,
                                      ior=n.inputs["IOR"].default_value),
    "BSDF_DIFFUSE": lambda n: dict(diffuse=_color(n, "Color")),
    "BSDF_GLOSSY": lambda n: dict(specular=_color(n, "Color"), roughness=n.inputs["Roughness"].default_value),
    "BSDF_METALLIC": lambda n: dict(specular=_color(n, "Base Color"), roughness=n.inputs["Roughness"].default_value),
    "BSDF_GLASS": lambda n: dict(transmission=_color(n, "Color"), ior=n.inputs["IOR"].default_value),
    "BSDF_REFRACTION": lambda n: dict(transmission=_color(n, "Color"), ior=n.inputs["IOR"].default_value),
    "BSDF_TRANSPARENT": lambda n: dict(transmission=_color(n, "Color"), ior=1.0),
    "EMISSION": lambda n: dict(emission=_scaled(_color(n, "Color"), n.inputs["Strength"].default_value)),
    # nothing linked to either shader input: the sum of two shaders that add nothing
    "MIX_SHADER": lambda n: dict(diffuse=(0.0,) * 3, specular=(0.0,) * 3, transmission=(0.0,) * 3),
    "ADD_SHADER": lambda n: dict(diffuse=(0.0,) * 3, specular=(0.0,) * 3, transmission=(0.0,) * 3),
}


def _material_of(bpy, idname):
    material = bpy.data.materials.new(f"Default {idname}")
    if material.node_tree is None:
        material.use_nodes = True
    tree = material.node_tree
    tree.nodes.clear()
    node = tree.nodes.new(idname)
    tree.links.new(node.outputs[0], tree.nodes.new("ShaderNodeOutputMaterial").inputs["Surface"])
    return material, node


def test_every_listed_node_type_has_a_reader_that_makes_a_record_of_a_default_node(bpy, empty_blend):
    from photon_engine.blender.nodes import READERS, read_material
    from photon_engine.core.scene import MaterialRow, Materials
    assert set(EXPECTED) == set(READERS)
    for kind, reader in READERS.items():
        material, node = _material_of(bpy, reader.bl_idname)
        assert node.type == kind, f"{reader.bl_idname} makes a {node.type} node, not {kind}"
        warnings = []
        row = read_material(material, warnings)
        assert isinstance(row, MaterialRow) and row.name == material.name
        assert not any("not supported" in w for w in warnings), warnings
        for field, want in EXPECTED[kind](node).items():
            assert getattr(row, field) == pytest.approx(want, rel=1e-6), (kind, field)
        # the record of a node without images is the core's row as it is
        table = Materials.build([row])
        assert table.names == (material.name,) and np.all(table.texture == -1)


def test_a_node_without_a_reader_is_named_and_read_as_a_diffuse_of_its_colour(bpy, empty_blend):
    from photon_engine.blender.nodes import READERS, read_material
    material, node = _material_of(bpy, "ShaderNodeBsdfToon")
    assert node.type not in READERS
    node.inputs["Color"].default_value = (0.2, 0.4, 0.6, 1.0)
    warnings = []
    row = read_material(material, warnings)
    assert row.diffuse == pytest.approx((0.2, 0.4, 0.6))
    assert warnings == [f"Material '{material.name}': the Toon BSDF shader is not supported; rendering it as a "
                        "diffuse surface of its colour"]


def test_a_misspelled_field_of_a_record_is_refused(bpy, empty_blend):
    from dataclasses import replace

    from photon_engine.blender.nodes import READERS, read_material
    from photon_engine.core.scene import SceneBuilder
    material, _ = _material_of(bpy, READERS["BSDF_DIFFUSE"].bl_idname)
    row = read_material(material, [])
    with pytest.raises(TypeError, match="difuse"):
        replace(row, difuse=(1.0, 0.0, 0.0))
    with pytest.raises(TypeError, match="roughnes"):
        SceneBuilder().material(material.name, roughnes=0.2)
