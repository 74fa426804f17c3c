"""Blender materials -> the builder's material and texture tables: each material read once (once per object
when Cycles bakes inputs of it on each object), its textures registered with the builder."""

from ...core.scene.records import IDENTITY_UV_MAP
from ..materials import material_row
from ..nodes.textures import shared_program


def material_entry(builder, material, known, images, warnings, obj=None):
    """(the builder's index of a Blender material, the UV map name its texture reads or None), reading each
    material once and registering its texture's image with the builder; a material with inputs baked on
    each object (images.baked: bake_inputs) once per object `obj`, with that object's bakes."""
    key = _material_key(material)
    object_name = obj.original.name_full if obj is not None else None
    own = (key, object_name)
    if own in known:
        return known[own]
    if material is not None and obj is not None and any(k[0] == material.name and k[3] == object_name
                                                        for k in images.baked):
        images.bake_key = object_name
        key = own
    elif key in known:
        return known[key]
    try:
        row = material_row(material, warnings, images)
    finally:
        images.bake_key = None
    mix = row.pop("mix", None)
    name = material.name if material is not None else "Default"
    layer = _register_textures(builder, row, None, name, images)
    if mix is not None:
        weight, second = mix
        second_layer = _register_textures(builder, second, layer, name, images)
        layer = layer or second_layer
        row["mix_texture"] = register_texture(builder, weight)
        row["mix_uv_map"] = weight.uv_map
        if weight.encoding == "PROGRAM":
            pass
        elif layer is not None and (weight.coordinates, weight.uv_layer) != layer:
            warnings.append(f"Material '{material.name}': the texture that blends its shaders reads other "
                            "coordinates than its other textures; Photon Map gives it theirs")
        layer = layer or (None if weight.encoding == "PROGRAM" else (weight.coordinates, weight.uv_layer))
        # lights are made of the first row's emission: the second shows the same
        second.update(name=f"{row.get('name', key)} (blended)", emission=row.get("emission", (0.0, 0.0, 0.0)),
                      emission_texture=row.get("emission_texture", -1),
                      emission_uv_map=row.get("emission_uv_map", IDENTITY_UV_MAP))
        row["mix_with"] = builder.material((key, "blended"), **second)
    known[key] = (builder.material(key, **row), layer)
    return known[key]


def _register_textures(builder, row, layer, material_name, reading):
    """Register a material row's textures with the builder (their indices replace them in the row), and the
    program that computes its colour, roughness and bump height programs at once (their Reading: reading);
    the (coordinates, UV map) they read, the normal map's first, or `layer` when they read none."""
    shared = shared_program([row.get(name) for name in ("texture", "roughness_texture", "normal_texture")],
                            material_name, reading)
    if shared is not None:
        row["program"] = register_texture(builder, shared)
    found = None
    # the normal map first: the colour texture's UV map, when both have one, is the one both read
    for field, map_field in (("emission_texture", "emission_uv_map"), ("alpha_texture", "alpha_uv_map"),
                             ("roughness_texture", "roughness_uv_map"),
                             ("normal_texture", "normal_uv_map"), ("texture", "uv_map")):
        texture = row.pop(field, None)
        if texture is not None:
            row[field] = register_texture(builder, texture)
            row[map_field] = texture.uv_map
            if texture.encoding != "PROGRAM":       # a program reads its coordinates itself
                found = (texture.coordinates, texture.uv_layer)
    return found or layer


def register_texture(builder, texture):
    """The builder's index of a TextureRef: an image, or a shader program with the images and attributes it
    reads registered first (their indices placed in its words)."""
    if texture.encoding != "PROGRAM":
        return builder.texture(texture.key, texture.pixels, texture.interpolation, texture.extension,
                               name=texture.name, encoding=texture.encoding)
    program = texture.pixels
    images = [register_texture(builder, image) for image in program.images]
    attributes = [builder.attribute(name) for name in program.attributes]
    return builder.texture(texture.key, (program.placed(images, attributes), program.constants), name=texture.name,
                           encoding="PROGRAM")


def _material_key(material):
    return None if material is None else material.original.name_full
