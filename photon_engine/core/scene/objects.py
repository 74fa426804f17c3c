"""What a shader program reads of the objects: one row per object (its matrices, texture space and Object
Info), a row for the scene (where its rebased origin is, the camera), and the meshes' corner attributes.

Row 0 is the scene's; an object's triangles name their row (Scene.prim_object). Rows are float32 (the
programs' matrices and colours need no more).
"""

from dataclasses import dataclass, field

import numpy as np

# An object's row
OBJECT_TO_LOCAL = 0          # 12: the rebased world point -> the object's own space (3 x 4, rows)
OBJECT_NORMAL = 12           # 9: a world normal -> the object's space (3 x 3, rows; normalise after)
OBJECT_TEXSPACE = 21         # 6: the texture space's centre and half size (Generated coordinates)
OBJECT_LOCATION = 27         # 3: Object Info's Location (world)
OBJECT_COLOR = 30            # 3: Object Info's Color; OBJECT_ALPHA its alpha
OBJECT_ALPHA = 33
OBJECT_INDEX = 34            # the object's pass index
OBJECT_MATERIAL_INDEX = 35   # the material's pass index (a triangle's own material's, per object: first slot)
OBJECT_RANDOM = 36           # Object Info's Random, in [0, 1)
# The scene's row
SCENE_ORIGIN = 0             # 3: the world position of the rebased origin
SCENE_CAMERA = 3             # 12: the rebased world point -> the camera's space (3 x 4, rows)
OBJECT_WIDTH = 40
SCENE_ROW = 0
# A corner attribute's values: colour or vector (3) and alpha
ATTRIBUTE_CORNERS = 4


@dataclass(frozen=True)
class ObjectInfo:
    """An object as a program sees it: its matrix (4, 4, object -> world), texture space (centre and half
    size), Object Info (location, colour with alpha, pass index, random) and its material's pass index."""

    matrix: np.ndarray = field(default_factory=lambda: np.eye(4))
    texspace_location: tuple = (0.0, 0.0, 0.0)
    texspace_size: tuple = (1.0, 1.0, 1.0)
    color: tuple = (1.0, 1.0, 1.0, 1.0)
    pass_index: int = 0
    material_index: int = 0
    random: float = 0.0


def scene_row(origin, camera_to_world=None):
    """The scene's row: its origin and, with a camera (4, 4 camera -> world, world space), the map into the
    camera's space as Cycles has it (Blender's camera looks down its -Z; Cycles' camera space has the view
    along +Z)."""
    row = np.zeros(OBJECT_WIDTH, np.float64)
    row[SCENE_ORIGIN:SCENE_ORIGIN + 3] = origin
    if camera_to_world is not None:
        inverse = np.linalg.inv(np.asarray(camera_to_world, np.float64))[:3].copy()
        inverse[:, 3] += inverse[:, :3] @ np.asarray(origin, np.float64)
        inverse[2] = -inverse[2]         # Cycles' camera space has +Z ahead of the camera
        row[SCENE_CAMERA:SCENE_CAMERA + 12] = inverse.ravel()
    return np.nan_to_num(row).astype(np.float32)


def _inverse(matrix):
    """The inverse of a (4, 4) matrix, its pseudo-inverse where it is singular, NaN where not finite."""
    try:
        return np.linalg.inv(matrix)
    except np.linalg.LinAlgError:
        try:
            return np.linalg.pinv(matrix)
        except np.linalg.LinAlgError:
            return np.full((4, 4), np.nan)


def object_table(infos, origin, camera_to_world=None):
    """(1 + len(infos), OBJECT_WIDTH) float32: the scene's row, then each object's, for a scene rebased by
    `origin` (3,) (all at once: a scatter has thousands of objects)."""
    n = len(infos)
    rows = np.zeros((n, OBJECT_WIDTH), np.float64)
    if n:
        matrix = np.stack([np.asarray(i.matrix, np.float64) for i in infos])
        with np.errstate(all="ignore"):
            try:
                inverse = np.linalg.inv(matrix)
            except np.linalg.LinAlgError:
                inverse = np.stack([_inverse(m) for m in matrix])
        local = inverse[:, :3].copy()
        local[:, :, 3] += local[:, :, :3] @ np.asarray(origin, np.float64)
        rows[:, OBJECT_TO_LOCAL:OBJECT_TO_LOCAL + 12] = local.reshape(n, 12)
        rows[:, OBJECT_NORMAL:OBJECT_NORMAL + 9] = matrix[:, :3, :3].transpose(0, 2, 1).reshape(n, 9)
        rows[:, OBJECT_TEXSPACE:OBJECT_TEXSPACE + 3] = [i.texspace_location for i in infos]
        rows[:, OBJECT_TEXSPACE + 3:OBJECT_TEXSPACE + 6] = [i.texspace_size for i in infos]
        rows[:, OBJECT_LOCATION:OBJECT_LOCATION + 3] = matrix[:, :3, 3]
        colors = [tuple(i.color) for i in infos]
        rows[:, OBJECT_COLOR:OBJECT_COLOR + 3] = [c[:3] for c in colors]
        rows[:, OBJECT_ALPHA] = [c[3] if len(c) > 3 else 1.0 for c in colors]
        rows[:, OBJECT_INDEX] = [i.pass_index for i in infos]
        rows[:, OBJECT_MATERIAL_INDEX] = [i.material_index for i in infos]
        rows[:, OBJECT_RANDOM] = [i.random for i in infos]
    with np.errstate(over="ignore"):     # (an object left out for its infinite matrix: its row is never read)
        rows = np.nan_to_num(rows).astype(np.float32)
    return np.concatenate([scene_row(origin, camera_to_world)[None], rows])


def moved_table(table, center):
    """The object table of a scene whose rebased points all moved by -center (3,)."""
    table = np.array(table, np.float64)
    center = np.asarray(center, np.float64)
    for rows, at in ((table[1:], OBJECT_TO_LOCAL), (table[:1], SCENE_CAMERA)):
        for row in rows:
            local = row[at:at + 12].reshape(3, 4)
            local[:, 3] += local[:, :3] @ center
            row[at:at + 12] = local.ravel()
    table[0, SCENE_ORIGIN:SCENE_ORIGIN + 3] += center
    return table.astype(np.float32)
