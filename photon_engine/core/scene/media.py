"""Participating media as a scene holds them: each medium's coefficients, the meshes that bound the media
with no surface of their own, which materials hold a medium inside their surfaces, and the world's medium.

A medium has scattering and absorption coefficients (per unit of length, per RGB channel), the radiance
it emits per unit of length, and the anisotropy g of its Henyey-Greenstein phase function. A medium
whose density varies holds a density (`density`): its coefficients are scaled by it point by point (its
emission is not, as in Blender's Principled Volume), the density given as a grid of values (DensityGrid)
or as a shader program that the renderer samples into one over its boundary's bounds. Media that overlap add their coefficients, as in Cycles. A ray knows which media it is in by
the boundaries it crosses: entering a boundary's front side puts it in that medium, leaving by the back
takes it out, whether the boundary is a mesh with no surface of its own (`boundary_*`, not drawn) or a
surface whose material holds a medium (`material_medium`, glass around a liquid: crossed by the rays
that pass through the surface). The world's medium (`world`) is everywhere.
"""

from dataclasses import dataclass, field, replace

import numpy as np

# Media a ray can be in are bits of one int64; the rest are left out, named.
MAX_MEDIA = 62

# Extinction above this (per scene unit) is taken as this: a fog that dense is opaque within a
# millionth of a unit, and no flight through it is ever shorter than float32 can place.
MAX_COEFFICIENT = 1e6


@dataclass(frozen=True)
class DensityGrid:
    """A density on a lattice of points: values (nx, ny, nz) at the lattice's points, trilinear between them
    and 0 outside; to_world (4, 4) maps the unit cube [0, 1]^3 onto the lattice's box in the scene's space
    (lattice point (i, j, k) at to_world @ (i / (nx - 1), j / (ny - 1), k / (nz - 1), 1))."""

    values: np.ndarray
    to_world: np.ndarray

    def moved(self, by):
        matrix = np.array(self.to_world, np.float64)
        matrix[:3, 3] -= np.asarray(by, np.float64)
        return DensityGrid(self.values, matrix)


@dataclass(frozen=True)
class Media:
    """The scene's media (see the module's docstring); all coefficients per unit of the scene's length."""

    names: tuple                      # (M,) the media's names (their materials' or the world's)
    scattering: np.ndarray            # (M, 3) float64 sigma_s
    absorption: np.ndarray            # (M, 3) float64 sigma_a
    emission: np.ndarray              # (M, 3) float64 radiance emitted per unit of length
    anisotropy: np.ndarray            # (M,) float64 Henyey-Greenstein g, in (-1, 1)
    world: int = -1                   # the medium everywhere (the World's Volume), -1 none
    # per material of Scene.materials: the medium inside its surfaces, -1 none
    material_medium: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    # the boundaries with no surface: a mesh of triangles, each the boundary of medium boundary_medium,
    # belonging to object boundary_object (into Scene.object_names); positions in the scene's space
    boundary_positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    boundary_triangles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int32))
    boundary_medium: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    boundary_object: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    # per medium: None (homogeneous), a DensityGrid, or the index of a texture (encoding PROGRAM) whose
    # program gives the density at a point of its boundary's object (as a Volume's Density input from nodes)
    density: tuple = ()

    def __len__(self):
        return len(self.names)

    @property
    def extinction(self):
        """(M, 3) sigma_t = sigma_s + sigma_a."""
        return self.scattering + self.absorption

    def moved(self, by):
        """The media with their boundaries shifted by -by (the scene rebased)."""
        density = tuple(d.moved(by) if isinstance(d, DensityGrid) else d for d in self.density)
        if len(self.boundary_positions) == 0:
            return replace(self, density=density)
        return replace(self, density=density, boundary_positions=(np.asarray(self.boundary_positions, np.float64)
                                                 - np.asarray(by, np.float64)).astype(np.float32))

    def medium_materials(self):
        """Indices of the materials that hold a medium inside their surfaces."""
        return np.flatnonzero(np.asarray(self.material_medium) >= 0)


def media_from(rows, world=-1, material_medium=(), boundaries=()):
    """Media from rows of (name, scattering (3,), absorption (3,), emission (3,), anisotropy[, density]), the
    world's medium, each material's medium and boundaries [(positions (nv, 3), triangles (nt, 3), medium,
    object)]."""
    rows = list(rows)
    column = lambda i: np.array([np.asarray(r[i], np.float64) for r in rows], np.float64).reshape(len(rows), 3)
    positions, triangles, medium, objects, base = [], [], [], [], 0
    for pos, tri, m, obj in boundaries:
        pos, tri = np.asarray(pos, np.float64).reshape(-1, 3), np.asarray(tri, np.int64).reshape(-1, 3)
        positions.append(pos)
        triangles.append(tri + base)
        medium.append(np.full(len(tri), m, np.int32))
        objects.append(np.full(len(tri), obj, np.int32))
        base += len(pos)
    cat = lambda parts, shape, dtype: (np.concatenate(parts) if parts else np.zeros(shape)).astype(dtype)
    return Media(names=tuple(str(r[0]) for r in rows), scattering=column(1), absorption=column(2),
                 emission=column(3), anisotropy=np.array([float(r[4]) for r in rows], np.float64),
                 world=int(world), material_medium=np.asarray(material_medium, np.int32).reshape(-1),
                 boundary_positions=cat(positions, (0, 3), np.float32),
                 boundary_triangles=cat(triangles, (0, 3), np.int32), boundary_medium=cat(medium, (0,), np.int32),
                 boundary_object=cat(objects, (0,), np.int32),
                 density=tuple(r[5] if len(r) > 5 else None for r in rows))


def validate_media(media, materials, object_names, warnings):
    """The media as they can be rendered, and what was repaired, named in warnings: coefficients that are
    NaN or negative are 0, enormous ones MAX_COEFFICIENT, anisotropy within (-1, 1); media beyond MAX_MEDIA
    and boundaries of media that are not there are left out; a medium that can do nothing is dropped.
    None when no medium is left."""
    if media is None or len(media) == 0:
        return None
    s, a, e = (np.array(getattr(media, k), np.float64).reshape(-1, 3) for k in ("scattering", "absorption", "emission"))
    g = np.array(media.anisotropy, np.float64).reshape(-1)
    for i, name in enumerate(media.names):
        for what, values in (("scattering", s), ("absorption", a), ("emission", e)):
            row = values[i]
            if np.any(np.isnan(row)):
                warnings.append(f"Volume '{name}': its {what} {row.tolist()} is not a number; taken as 0")
                row[np.isnan(row)] = 0.0
            if np.any(row < 0.0):
                warnings.append(f"Volume '{name}': its {what} {row.tolist()} is negative; taken as 0")
                row[row < 0.0] = 0.0
            if what != "emission" and np.any(row > MAX_COEFFICIENT):
                warnings.append(f"Volume '{name}': its {what} {row.tolist()} per unit is beyond "
                                f"{MAX_COEFFICIENT:g}; taken as {MAX_COEFFICIENT:g}")
                row[row > MAX_COEFFICIENT] = MAX_COEFFICIENT
            if what == "emission" and not np.all(np.isfinite(row)):
                warnings.append(f"Volume '{name}': its emission {row.tolist()} is not finite; taken as 0")
                row[~np.isfinite(row)] = 0.0
        if not np.isfinite(g[i]):
            warnings.append(f"Volume '{name}': its anisotropy {g[i]} is not a number; taken as 0")
            g[i] = 0.0
        g[i] = min(max(g[i], -0.999), 0.999)
    count = len(media.names)
    if count > MAX_MEDIA:
        beyond = (np.asarray(media.boundary_medium) >= MAX_MEDIA)
        objects = sorted({_object_name(object_names, o) for o in np.asarray(media.boundary_object)[beyond]})
        left = objects or sorted(set(media.names[MAX_MEDIA:]))
        warnings.append(f"Photon Map renders at most {MAX_MEDIA} volumes (each object's its own); left out: "
                        + ", ".join(f"'{n}'" for n in left[:3])
                        + (f" and {len(left) - 3} more" if len(left) > 3 else ""))
        s, a, e, g = s[:MAX_MEDIA], a[:MAX_MEDIA], e[:MAX_MEDIA], g[:MAX_MEDIA]
        count = MAX_MEDIA
    material_medium = np.full(len(materials), -1, np.int32)
    given = np.asarray(media.material_medium, np.int64)[:len(materials)]
    material_medium[:len(given)] = np.where((given >= 0) & (given < count), given, -1)
    keep = (media.boundary_medium >= 0) & (media.boundary_medium < count)
    tri = np.asarray(media.boundary_triangles, np.int64)
    pos = np.asarray(media.boundary_positions, np.float64)
    if len(tri):
        bad = np.any((tri < 0) | (tri >= len(pos)), axis=1)
        corners = pos[np.where(bad[:, None], 0, tri)]
        bad |= ~np.all(np.isfinite(corners), axis=(1, 2))
        if np.any(bad & keep):
            objects = sorted({_object_name(object_names, o) for o in media.boundary_object[bad & keep]})
            warnings.append("Volume boundaries with vertices that are not finite, or no vertices, are left out, "
                            "on " + ", ".join(f"'{o}'" for o in objects))
        keep &= ~bad
    world = media.world if 0 <= media.world < count else -1
    bounded = set(np.asarray(media.boundary_medium)[keep].tolist())
    density = tuple(_valid_density(media, m, m in bounded, warnings) for m in range(count))
    out = replace(media, names=tuple(media.names[:count]), scattering=s, absorption=a, emission=e, anisotropy=g,
                  world=world, density=density, material_medium=material_medium, boundary_triangles=tri[keep].astype(np.int32),
                  boundary_medium=np.asarray(media.boundary_medium)[keep].astype(np.int32),
                  boundary_object=np.asarray(media.boundary_object)[keep].astype(np.int32))
    used = set(out.boundary_medium.tolist()) | set(material_medium[material_medium >= 0].tolist()) | (
        {world} if world >= 0 else set())
    if not used or not np.any((s + a + np.abs(e))[sorted(used)] > 0.0):
        return None
    if world >= 0 and np.any((e[world] > 0.0) & (s[world] + a[world] <= 0.0)):
        warnings.append(f"Volume '{out.names[world]}': the world's volume emits where it absorbs and scatters "
                        "nothing, which a ray that leaves the scene would see without end; its emission is "
                        "left out")
        e[world] = 0.0
    glowing = [out.names[m] for m in sorted(used) if np.any(e[m] > 0.0)]
    if glowing:
        warnings.append("Photon Map draws the light a volume emits where rays see it, but it lights no surface "
                        "and no other volume: " + ", ".join(f"'{n}'" for n in glowing[:3])
                        + (f" and {len(glowing) - 3} more" if len(glowing) > 3 else ""))
    return out


def _valid_density(media, m, bounded, warnings):
    """Medium m's density as it can be rendered: a grid's values that are not finite numbers or negative
    are 0, enormous ones MAX_COEFFICIENT; a grid of fewer than two points along an axis or with a matrix
    that is not finite, or a program where no boundary of the medium's own gives it an object (the world's
    medium, a medium inside surfaces), is left out (the medium homogeneous), named."""
    density = media.density[m] if m < len(media.density) else None
    name = media.names[m]
    if density is None:
        return None
    if isinstance(density, DensityGrid):
        values = np.array(density.values, np.float32)
        matrix = np.asarray(density.to_world, np.float64)
        if values.ndim != 3 or min(values.shape) < 2 or matrix.shape != (4, 4) or not np.all(np.isfinite(matrix)):
            warnings.append(f"Volume '{name}': its density grid of shape {values.shape} has fewer than two points "
                            "along an axis or a matrix that is not finite; the volume is rendered with a "
                            "density of 1 everywhere")
            return None
        bad = ~np.isfinite(values) | (values < 0.0)
        if np.any(bad):
            warnings.append(f"Volume '{name}': {int(bad.sum())} of its density grid's values are negative or not "
                            "numbers; taken as 0")
            values[bad] = 0.0
        if np.any(values > MAX_COEFFICIENT):
            warnings.append(f"Volume '{name}': its density grid holds values beyond {MAX_COEFFICIENT:g}; taken "
                            f"as {MAX_COEFFICIENT:g}")
            np.minimum(values, MAX_COEFFICIENT, out=values)
        return DensityGrid(np.ascontiguousarray(values), matrix)
    if not bounded:
        warnings.append(f"Volume '{name}': its density comes from nodes, which Photon Map samples over the "
                        "object a volume fills; this one fills the world or the inside of a surface, and is "
                        "rendered with the density of 1 everywhere")
        return None
    return int(density)


def _object_name(names, index):
    return names[index] if 0 <= index < len(names) else f"#{index}"
