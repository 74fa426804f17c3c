"""The 4 x 4 matrices of Blender objects as numpy arrays, in float64, and the matrix that carries their normals."""

import numpy as np


def matrix_of(m):
    # matrix_world of an instance is reused by the iterator: copy it now.
    return np.array([list(row) for row in m], dtype=np.float64)


def normal_matrix(matrix):
    linear = matrix[:3, :3]
    try:
        return np.linalg.inv(linear).T
    except np.linalg.LinAlgError:
        return linear  # a flattened object: its normals are meaningless anyway
