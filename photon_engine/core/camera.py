"""Camera rays: raster positions through Blender's projection to world-space rays.

The projection matrix (from Blender's `calc_matrix_camera`) already holds the
lens, sensor fit, shift and the perspective or orthographic model, so one
inversion serves both: a raster point unprojected at the near and far clip
planes gives the ray's start (rays start at the clip start, as in Cycles)
and its direction.
"""

from dataclasses import dataclass

import numpy as np

from . import sampling


@dataclass
class CameraRays:
    origins: np.ndarray     # (3, n)
    directions: np.ndarray  # (3, n) unit
    tmax: np.ndarray        # (n,) distance to the far clip plane


class RayGenerator:
    def __init__(self, camera):
        self.camera = camera
        self.width = camera.width
        self.height = camera.height
        m = np.asarray(camera.to_world, np.float64) @ np.linalg.inv(np.asarray(camera.projection, np.float64))
        # Clip -> world is linear in (x, y, 1) once z is fixed at -1 (near) or +1 (far).
        self.near_map = np.stack([m[:, 0], m[:, 1], m[:, 3] - m[:, 2]], axis=1)   # (4, 3)
        self.far_map = np.stack([m[:, 0], m[:, 1], m[:, 3] + m[:, 2]], axis=1)
        self.position = np.asarray(camera.to_world, np.float64)[:3, 3]
        forward = -np.asarray(camera.to_world, np.float64)[:3, 2]
        self.forward = forward / np.linalg.norm(forward)

    def rays(self, x, y):
        """Rays through raster positions x in [0, width), y in [0, height) (y down), arrays (n,).

        Computed in the dtype of x (float32 for rendering: the scene is rebased
        near the origin, so a camera's rays keep their precision).
        """
        ndc = np.stack([(2.0 / self.width) * x - 1.0, 1.0 - (2.0 / self.height) * y, np.ones_like(x)])
        near = sampling.transform(self.near_map, ndc)
        far = sampling.transform(self.far_map, ndc)
        near = near[:3] / near[3]
        span = far[:3] / far[3] - near
        length = np.sqrt(sampling.dot(span, span))
        return CameraRays(near, span / length, length)

    def depth(self, points):
        """Distance of points (3, n) from the camera along its viewing axis (Blender's Depth pass)."""
        return sampling.dot(points - sampling.column(self.position, points.dtype),
                            sampling.column(self.forward, points.dtype))


# --- building cameras without Blender (tests, benchmarks) ------------------------

def look_at(eye, target, up=(0.0, 0.0, 1.0)):
    """Camera -> world matrix of a camera at eye looking at target (Blender: the camera looks along -Z)."""
    eye = np.asarray(eye, np.float64)
    back = eye - np.asarray(target, np.float64)
    back /= np.linalg.norm(back)
    right = np.cross(np.asarray(up, np.float64), back)
    if np.linalg.norm(right) < 1e-9:
        right = np.cross((0.0, 1.0, 0.0), back)
    right /= np.linalg.norm(right)
    true_up = np.cross(back, right)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, true_up, back, eye
    return m


def perspective(fov_x, width, height, near=0.01, far=1000.0):
    """OpenGL projection with horizontal field of view fov_x [rad] and square pixels."""
    tx = np.tan(0.5 * fov_x)
    ty = tx * height / width
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = 1.0 / tx, 1.0 / ty
    m[2, 2], m[2, 3] = -(far + near) / (far - near), -2.0 * far * near / (far - near)
    m[3, 2] = -1.0
    return m


def orthographic(extent_x, width, height, near=0.01, far=1000.0):
    """OpenGL orthographic projection seeing extent_x scene units across."""
    ex = 0.5 * extent_x
    ey = ex * height / width
    m = np.eye(4)
    m[0, 0], m[1, 1] = 1.0 / ex, 1.0 / ey
    m[2, 2], m[2, 3] = -2.0 / (far - near), -(far + near) / (far - near)
    return m
