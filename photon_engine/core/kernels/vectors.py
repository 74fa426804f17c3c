"""3-vectors as the compiled kernels pass them (three numbers), and the small products of them that many
kernel modules share."""

import math

from .jit import compiled


@compiled(inline="always")
def dot(ax, ay, az, bx, by, bz):
    return ax * bx + ay * by + az * bz


@compiled(inline="always")
def unit(x, y, z):
    """(x, y, z) over its length; (0, 0, 0) for the zero vector."""
    length = math.sqrt(x * x + y * y + z * z)
    if length > 0.0:
        return x / length, y / length, z / length
    return 0.0, 0.0, 0.0


@compiled(inline="always")
def times3(m, at, x, y, z):
    """The 3 x 3 matrix held row by row in m[at:at + 9] times (x, y, z)."""
    return (m[at] * x + m[at + 1] * y + m[at + 2] * z, m[at + 3] * x + m[at + 4] * y + m[at + 5] * z,
            m[at + 6] * x + m[at + 7] * y + m[at + 8] * z)
