"""Volume objects -> media whose density is their OpenVDB grid: the file the volume loads at the frame
(`VolumeGrids.frame_filepath`: an imported .vdb, or a smoke simulation's cache), read through the openvdb
module Blender bundles, its density grid copied over its active voxels into a lattice
(core.scene.media.DensityGrid) and bounded by the lattice's box, in the object's place.

OpenVDB's values sit at the voxels' centres and Cycles interpolates between them, falling to the grid's
background (0) over the voxel past the last active one: the lattice here is the active voxels with a ring
of zeros around them, trilinear between points. The medium's coefficients are those the object's material
gives (its Principled Volume at its own Density), scaled by the grid, as Cycles multiplies the Density by
the Density Attribute. Other grids (temperature, flame) are not read: a volume that names them in its
material is named in a warning.
"""

import os
import sys

import numpy as np

from ...core.scene.media import DensityGrid
from ..nodes.volumes import read_volume
from .unsupported import active_output, output_links

# A box's faces (the unit cube's corners, bit 0 x, bit 1 y, bit 2 z), each wound to face out.
_BOX_TRIANGLES = np.array([(0, 2, 3), (0, 3, 1), (4, 5, 7), (4, 7, 6), (0, 1, 5), (0, 5, 4),
                           (2, 6, 7), (2, 7, 3), (0, 4, 6), (0, 6, 2), (1, 3, 7), (1, 7, 5)], np.int64)
_BOX_CORNERS = np.array([(x, y, z) for z in (0.0, 1.0) for y in (0.0, 1.0) for x in (0.0, 1.0)])

# A Principled Volume's defaults: what Cycles renders a Volume object with that has no material.
_DEFAULT = (np.full(3, 0.5), np.full(3, 0.5), np.zeros(3), 0.0)


def openvdb_module():
    """Blender's bundled openvdb module (named pyopenvdb before Blender 4.4), or None where this Blender has
    none (Blender 4.2 as the bpy module)."""
    for name in ("openvdb", "pyopenvdb"):
        try:
            return __import__(name)
        except ImportError:
            pass
    import bpy
    bundled = os.path.join(bpy.utils.resource_path("LOCAL"), "python", "lib",
                           "python%d.%d" % sys.version_info[:2], "site-packages")
    if os.path.isdir(bundled) and bundled not in sys.path:
        sys.path.append(bundled)
    try:
        return __import__("openvdb")
    except ImportError:
        return None


class VolumeObjects:
    """Registers each Volume object's density grid as a medium in a box, with the builder."""

    def __init__(self, builder, warnings):
        self.builder, self.warnings = builder, warnings
        self._grids = {}        # (file, grid name) -> (values, index -> grid space (4, 4)) or None

    def add(self, obj, matrix, name):
        """Add the evaluated Volume object `obj` at `matrix` (4, 4) under `name`."""
        import bpy
        volume = obj.data
        path = getattr(volume.grids, "frame_filepath", "") or volume.filepath
        path = bpy.path.abspath(path, library=volume.library) if path else ""
        material = obj.active_material
        medium, attribute = self._material(obj, material)
        if medium is None:
            return
        if not path or not os.path.isfile(path):
            self.warnings.append(f"Volume object '{name}': its grids are not in a file Photon Map can read ("
                                 + (f"no file at '{path}'" if path else "made in Blender, not loaded from a file")
                                 + "); left out")
            return
        found = self._grid(path, attribute, name)
        if found is None:
            return
        modifiers = [m.name for m in obj.original.modifiers if m.show_render]
        if modifiers:
            self.warnings.append(f"Volume object '{name}': its modifiers (" + ", ".join(f"'{m}'" for m in modifiers)
                                 + ") are not applied; Photon Map renders the grid of its file as it is")
        values, to_grid = found
        # the lattice's unit cube -> its index box (a ring of zeros round the active voxels) -> the world
        lo, shape = values.origin, np.array(values.data.shape, np.float64)
        unit = np.eye(4)
        unit[:3, :3] = np.diag(shape - 1.0)
        unit[:3, 3] = lo
        to_world = np.asarray(matrix, np.float64) @ to_grid @ unit
        if not np.all(np.isfinite(to_world)) or abs(np.linalg.det(to_world[:3, :3])) < 1e-30:
            self.warnings.append(f"Volume object '{name}': its matrix or its grid's transform is not invertible; "
                                 "left out")
            return
        scattering, absorption, emission, g = medium
        m = self.builder.medium(("volume object", name), tuple(scattering), tuple(absorption), tuple(emission), g,
                                DensityGrid(values.data, to_world))
        corners = _BOX_CORNERS @ to_world[:3, :3].T + to_world[:3, 3]
        triangles = _BOX_TRIANGLES if np.linalg.det(to_world[:3, :3]) > 0.0 else _BOX_TRIANGLES[:, ::-1]
        self.builder.add_medium_boundary(name, corners, np.ascontiguousarray(triangles), m)

    def _material(self, obj, material):
        """((scattering, absorption, emission, g) at the grid's density 1, the density grid's name), or
        (None, None) where the material's volume is empty."""
        if material is None:
            return _DEFAULT, "density"
        owner = f"Material '{material.name}'"
        tree = material.node_tree
        if tree is None or not output_links(material).get("Volume", False):
            self.warnings.append(f"Volume object '{obj.name}': its material '{material.name}' has no Volume "
                                 "output; left out, as Cycles leaves it")
            return None, None
        socket = active_output(tree).inputs.get("Volume")
        medium = read_volume(socket, owner, self.warnings)
        if medium is None:
            return None, None
        attribute = "density"
        for node in tree.nodes:
            if node.type == "PRINCIPLED_VOLUME":
                attribute = getattr(node, "density_attribute", "density") or "density"
                if float(node.inputs["Blackbody Intensity"].default_value) > 0.0 or node.inputs[
                        "Blackbody Intensity"].is_linked:
                    self.warnings.append(f"Volume object '{obj.name}': its temperature grid is not read; its "
                                         "material's Blackbody is taken at its Temperature everywhere")
                break
        return (medium.scattering, medium.absorption, medium.emission, medium.anisotropy), attribute

    def _grid(self, path, attribute, name):
        """(_Lattice of the grid `attribute` of the file at `path`, index -> grid space (4, 4)), or None with
        a warning naming why."""
        key = (path, attribute)
        if key in self._grids:
            return self._grids[key]
        self._grids[key] = None
        openvdb = openvdb_module()
        if openvdb is None:
            self.warnings.append(f"Volume object '{name}': this Blender has no openvdb module to read its grids "
                                 "with; left out")
            return None
        try:
            grids, _ = openvdb.readAll(path)
        except Exception as error:          # (a file OpenVDB cannot read: its message)
            self.warnings.append(f"Volume object '{name}': its file '{path}' could not be read ({error}); left out")
            return None
        grid = next((g for g in grids if g.name == attribute), None)
        if grid is None or grid.valueTypeName not in ("float", "double"):
            names = ", ".join(f"'{g.name}'" for g in grids) or "none"
            self.warnings.append(f"Volume object '{name}': its file has no float grid '{attribute}' for the "
                                 f"density (its grids: {names}); left out")
            return None
        (i0, j0, k0), (i1, j1, k1) = grid.evalActiveVoxelBoundingBox()
        if i1 < i0 or j1 < j0 or k1 < k0:
            self.warnings.append(f"Volume object '{name}': its grid '{attribute}' is empty; left out")
            return None
        data = np.zeros((i1 - i0 + 3, j1 - j0 + 3, k1 - k0 + 3), np.float32)
        inner = np.zeros((i1 - i0 + 1, j1 - j0 + 1, k1 - k0 + 1), np.float32)
        grid.copyToArray(inner, ijk=(i0, j0, k0))
        data[1:-1, 1:-1, 1:-1] = inner
        transform = grid.transform
        if not transform.isLinear:
            self.warnings.append(f"Volume object '{name}': its grid '{attribute}' has a transform that is not "
                                 "linear; taken as its linear part at the grid's origin")
        origin = np.array(transform.indexToWorld((0.0, 0.0, 0.0)), np.float64)
        to_grid = np.eye(4)
        for axis in range(3):
            step = np.zeros(3)
            step[axis] = 1.0
            to_grid[:3, axis] = np.array(transform.indexToWorld(tuple(step)), np.float64) - origin
        to_grid[:3, 3] = origin
        found = (_Lattice(data, np.array([i0 - 1, j0 - 1, k0 - 1], np.float64)), to_grid)
        self._grids[key] = found
        return found


class _Lattice:
    """A grid's values over its index box: data (nx, ny, nz) float32 from index `origin` (3,)."""

    def __init__(self, data, origin):
        self.data, self.origin = data, origin
