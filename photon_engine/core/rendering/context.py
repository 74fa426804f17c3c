"""What the camera pass and final gathering read and write at a batch's hits: the shading Context, the
surfaces at the hits, and values added into columns of a batch's arrays."""

from dataclasses import dataclass

import numpy as np

from ..kernels import timing
from ..lights import direct
from ..rays.geometry import Surface
from ..rays.sampling import take_columns
from ..surfaces import materials, shading
from ..surfaces.tables import Surfaces, scene_material_table


@dataclass
class Context:
    """What shading reads: the scene, its Embree geometry, the lights and the maps."""

    scene: object
    geometry: object
    lights: list
    maps: object
    settings: object
    generator: object
    # Photon-map terms (Caustics, Photon Map) are evaluated on this many of a
    # pixel's samples, each weighted by spp / that many.
    map_samples: int = 1
    tables: tuple = None      # the material table as the compiled kernels read it (tables.MaterialTable)
    light_table: object = None  # the lights as the compiled kernels read them (direct.LightTable)
    has_specular: np.ndarray = None   # per material: has it a specular part (scene.Materials.has_specular)
    specular: bool = None     # whether any material has (else no path goes on from a hit)
    emission_textured: bool = None    # whether any material's emission has a texture
    media: object = None      # the media as the camera sees them (volume.CameraMedia), None without

    def __post_init__(self):
        if self.emission_textured is None:
            self.emission_textured = bool(np.any(self.scene.materials.emission_texture >= 0))
        if self.has_specular is None:
            self.has_specular = self.scene.materials.has_specular
        if self.specular is None:
            self.specular = bool(np.any(self.has_specular))
        if self.tables is None:
            self.tables = scene_material_table(self.scene)
        if self.light_table is None:
            self.light_table = direct.LightTable.build(self.lights)

    @property
    def world(self):
        """The light rays that leave the scene see (the world: Light.background), or None for a black world."""
        return next((light for light in self.lights if light.background), None)


def at_hits(ctx, hits, idx, d, rays=None):
    """(prim, wo, Surface, material, Coefficients, roughness) at the hits idx of rays with directions d;
    rays (n,) int64 the rays' kinds as shader programs read them (programs.RAY_* + 8 x the bounces before;
    None: camera rays)."""
    k = len(idx)
    prim = hits.prim[idx]
    points, ng, ns, diffuse, specular, transmission = (np.empty((3, k), np.float32) for _ in range(6))
    front, m, roughness = np.empty(k, bool), np.empty(k, np.int32), np.empty(k, np.float32)
    with timing.timed("shading"):
        kinds = np.zeros(d.shape[1], np.int64) if rays is None else np.ascontiguousarray(rays, np.int64)
        shading.surfaces(ctx.geometry.tables, ctx.tables, ctx.scene.material_index, hits,
                         np.ascontiguousarray(d, np.float32), np.ascontiguousarray(idx, np.int64), kinds,
                         Surfaces(points, ng, ns, front, m, diffuse, specular, transmission, roughness))
    wo = -take_columns(d, idx)
    surface = Surface(prim=prim, points=points, ng=ng, ns=ns, front=front)
    return prim, wo, surface, m, materials.Coefficients(diffuse, specular, transmission), roughness



def add_repeated(target, columns, values):
    """target[:, columns] += values (3, j), where columns (j,) may repeat (several light samples of one point)."""
    k = target.shape[1]
    for row in range(target.shape[0]):
        target[row] += np.bincount(columns, weights=values[row], minlength=k).astype(np.float32)



def add_distinct(target, columns, values):
    """target[:, columns] += values for distinct columns (None: every column, in order)."""
    if columns is None:
        target += values
        return
    for row in range(target.shape[0]):
        target[row, columns] += values[row]
