"""A density from a shader program, sampled into a lattice (scene.media.DensityGrid) over the object it
fills: the box of the object's boundary in the object's own axes, with DENSITY_CELLS cells along its
longest side and as many of the same size as fit along the others. The program runs once per lattice
point (programs.run_in_object); the renderer then reads the density trilinearly between the points."""

import time

import numpy as np

from ..kernels import threads
from ..scene.media import DensityGrid
from ..scene.objects import OBJECT_TO_LOCAL
from ..surfaces import programs
from ..surfaces.tables import scene_material_table

# Cells along the longest side of a sampled density's box (the rest in proportion, at least one).
DENSITY_CELLS = 64

# Points the program runs at per call (the calls go to the threads side by side).
_CHUNK = 16384


def densities_of(scene, cells=DENSITY_CELLS, notes=None):
    """Per medium of scene.media: its DensityGrid (a program's sampled), or None (homogeneous); what was
    sampled, and in how long, appended to notes."""
    media = scene.media
    out = list(media.density) + [None] * (len(media) - len(media.density))
    table = None
    for m, density in enumerate(out):
        if density is None or isinstance(density, DensityGrid):
            continue
        if table is None:
            table = scene_material_table(scene)
            table = table._replace(uv=np.zeros((0, 3, 2), np.float32),
                                   attributes=np.zeros((0, 0, 3, 4), np.float32))
        started = time.perf_counter()
        out[m] = _sampled(scene, table, m, int(density), cells)
        if notes is not None and out[m] is not None:
            shape = " x ".join(str(n) for n in out[m].values.shape)
            notes.append(f"volume '{media.names[m]}': its density from nodes sampled at {shape} points in "
                         f"{time.perf_counter() - started:.2f} s")
    return out


def _box(scene, m):
    """(the object's row, to_world (4, 4) of the unit cube onto the box of medium m's boundary in its
    object's axes), or None where it has no boundary."""
    media = scene.media
    on = np.flatnonzero(np.asarray(media.boundary_medium) == m)
    if len(on) == 0:
        return None
    row = int(media.boundary_object[on[0]]) + 1
    points = np.asarray(media.boundary_positions, np.float64)[np.unique(media.boundary_triangles[on])]
    to_local = np.eye(4)
    to_local[:3] = np.asarray(scene.objects[row, OBJECT_TO_LOCAL:OBJECT_TO_LOCAL + 12], np.float64).reshape(3, 4)
    if not (np.all(np.isfinite(to_local)) and abs(np.linalg.det(to_local)) > 1e-12):
        to_local = np.eye(4)          # (a flat object: the box in the scene's axes)
    local = points @ to_local[:3, :3].T + to_local[:3, 3]
    lo, hi = local.min(axis=0), local.max(axis=0)
    pad = 1e-4 * max(float(np.max(hi - lo)), 1e-6)
    lo, hi = lo - pad, hi + pad
    box = np.eye(4)
    box[:3, :3] = np.diag(hi - lo)
    box[:3, 3] = lo
    return row, np.linalg.inv(to_local) @ box


def _sampled(scene, table, m, texture, cells):
    found = _box(scene, m)
    if found is None:
        return None
    row, to_world = found
    sides = np.linalg.norm(to_world[:3, :3], axis=0)
    counts = np.maximum(1, np.round(cells * sides / max(float(sides.max()), 1e-30))).astype(np.int64) + 1
    axes = [np.linspace(0.0, 1.0, n) for n in counts]
    unit = np.stack(np.meshgrid(*axes, indexing="ij"), axis=0).reshape(3, -1)
    points = np.ascontiguousarray(to_world[:3, :3] @ unit + to_world[:3, 3:4])
    values = np.zeros(points.shape[1], np.float32)
    start = int(table.info[texture, 0])
    rows = np.array([row], np.int32)

    def run(c):
        span = slice(c * _CHUNK, min((c + 1) * _CHUNK, points.shape[1]))
        programs.run_in_object(table, start, rows, np.ascontiguousarray(points[:, span]), values[span])
    threads.map_chunks(run, -(-points.shape[1] // _CHUNK))
    values = np.maximum(np.nan_to_num(values, nan=0.0, posinf=0.0), 0.0)
    return DensityGrid(values.reshape(tuple(counts)), to_world)
