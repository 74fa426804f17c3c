"""The scene's volumes -> the builder's media: each material's and the world's Volume output read once into
a medium (nodes.volumes; a mesh's volume may hold a density from nodes, a program), and what a material's
faces are by its outputs.

A material with a Volume output and no Surface has faces that are no surface: they bound its medium (rays
pass them, entering by the front), as Cycles renders them, and are not drawn. A material with both holds
its medium inside its surfaces (glass around a liquid). The world's Volume fills the whole scene.
"""

from ..nodes.volumes import read_volume
from .material_table import register_texture
from .unsupported import active_output, output_links

# What a material's faces are: surfaces only, a medium's boundary drawn as nothing, surfaces around a medium
SURFACE, BOUNDARY, FILLED = "surface", "boundary", "filled"


class Media:
    """Registers the media of materials and the world with the builder, each read once."""

    def __init__(self, builder, warnings):
        self.builder, self.warnings = builder, warnings
        self._materials = {}    # material key -> (SURFACE, BOUNDARY or FILLED, the builder's medium or -1)

    def of_material(self, material):
        """(what its faces are, the builder's index of its medium or -1) of a Blender material (None: the
        default, a surface)."""
        if material is None:
            return SURFACE, -1
        key = material.original.name_full
        found = self._materials.get(key)
        if found is None:
            links = output_links(material)
            if not links.get("Volume", False):
                found = (SURFACE, -1)
            else:
                role = FILLED if links.get("Surface", False) else BOUNDARY
                medium = self._medium(key, material, f"Material '{material.name}'", material.name,
                                      programs=role == BOUNDARY)
                found = (role, medium)
            self._materials[key] = found
        return found

    def world(self, world):
        """The world's Volume output, when it has one, as the medium everywhere."""
        if world is None or not output_links(world).get("Volume", False):
            return
        self.builder.world_medium(self._medium(f"{world.name_full} (world)", world, f"World '{world.name}'"))

    def _medium(self, name, datablock, owner, material_name="", programs=False):
        socket = active_output(datablock.node_tree).inputs.get("Volume")
        medium = read_volume(socket, owner, self.warnings, material_name, programs)
        if medium is None:
            return self.builder.medium(name, (0.0,) * 3, (0.0,) * 3)
        density = None if medium.density is None else register_texture(self.builder, medium.density)
        return self.builder.medium(name, tuple(medium.scattering), tuple(medium.absorption),
                                   tuple(medium.emission), medium.anisotropy, density)
