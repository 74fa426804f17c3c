"""Camera rays: raster positions through Blender's projection to world-space rays.

The projection matrix (from Blender's `calc_matrix_camera`) already holds the
lens, sensor fit, shift and the perspective or orthographic model, so one
inversion serves both: a raster point unprojected at the near and far clip
planes gives the ray's start (rays start at the clip start, as in Cycles)
and its direction.

Depth of field is a thin lens, as Cycles models Blender's camera: the
pinhole ray's point on the plane in focus (focus_distance along the view
axis) stays where it is, and the ray starts instead from a point of the
aperture (a disk, or a regular polygon of the blades' count, in the
camera's x / y plane), so that what is off that plane blurs by the
aperture's shape.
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
        to_world = np.asarray(camera.to_world, np.float64)
        m = to_world @ np.linalg.inv(np.asarray(camera.projection, np.float64))
        # Clip -> world is linear in (x, y, 1) once z is fixed at -1 (near) or +1 (far).
        self.near_map = np.stack([m[:, 0], m[:, 1], m[:, 3] - m[:, 2]], axis=1)   # (4, 3)
        self.far_map = np.stack([m[:, 0], m[:, 1], m[:, 3] + m[:, 2]], axis=1)
        self.position = to_world[:3, 3]
        # the camera's axes: it looks along its -Z, with X to the right of the image and Y up
        self.forward, self.right, self.up = (axis / np.linalg.norm(axis)
                                             for axis in (-to_world[:3, 2], to_world[:3, 0], to_world[:3, 1]))
        self.aperture = float(camera.aperture)
        self.focus_distance = float(camera.focus_distance)
        self.blades = int(camera.blades)
        self.blade_rotation = float(camera.blade_rotation)
        self.aperture_ratio = float(camera.aperture_ratio)
        self.orthographic = bool(camera.orthographic)

    @property
    def has_lens(self):
        """Whether rays start across an aperture (depth of field), and so take two numbers each."""
        return self.aperture > 0.0

    def rays(self, x, y, lens=None):
        """Rays through raster positions x in [0, width), y in [0, height) (y down), arrays (n,); with depth
        of field, from the points of the aperture that the uniform numbers lens (2, n) give.

        Computed in the dtype of x (float32 for rendering: the scene is rebased
        near the origin, so a camera's rays keep their precision).
        """
        ndc = np.stack([(2.0 / self.width) * x - 1.0, 1.0 - (2.0 / self.height) * y, np.ones_like(x)])
        near = sampling.transform(self.near_map, ndc)
        far = sampling.transform(self.far_map, ndc)
        near = near[:3] / near[3]
        span = far[:3] / far[3] - near
        length = np.sqrt(sampling.dot(span, span))
        d = span / length
        if not self.has_lens or lens is None:
            return CameraRays(near, d, length)
        return self._through_lens(near, d, length, lens)

    def _through_lens(self, near, d, length, lens):
        """The pinhole rays (near, d, length) made to start across the aperture and meet on the plane in focus."""
        dtype = near.dtype
        forward = sampling.column(self.forward, dtype)
        position = sampling.column(self.position, dtype)
        clip = sampling.dot(near - position, forward)     # the near clip plane's distance along the view axis
        along = sampling.dot(d, forward)                  # the pinhole ray's cosine to the axis (1: orthographic)
        # the lens's centre for this ray, in the plane through the camera across the view axis: the camera
        # itself (perspective; every pinhole ray passes it), or the ray's own foot there (orthographic)
        centre = near - forward * clip if self.orthographic else np.broadcast_to(position, near.shape)
        focus = centre + d * (np.asarray(self.focus_distance, dtype) / along)
        bx, by = aperture_points(lens[0], lens[1], self.blades, self.blade_rotation)
        size = np.asarray(self.aperture, dtype)
        ratio = np.asarray(self.aperture_ratio, dtype)
        origin = (centre + sampling.column(self.right, dtype) * (bx.astype(dtype) * (size / ratio))
                  + sampling.column(self.up, dtype) * (by.astype(dtype) * size))
        to_focus = focus - origin
        d_lens = to_focus / np.sqrt(sampling.dot(to_focus, to_focus))
        cosine = np.maximum(sampling.dot(d_lens, forward), np.asarray(1e-6, dtype))
        # from the near clip plane to the far one, as the pinhole ray went
        return CameraRays(origin + d_lens * (clip / cosine), d_lens, length * (along / cosine))

    def depth(self, points):
        """Distance of points (3, n) from the camera along its viewing axis (Blender's Depth pass)."""
        return sampling.dot(points - sampling.column(self.position, points.dtype),
                            sampling.column(self.forward, points.dtype))


def aperture_points(u, v, blades, rotation):
    """Points (x, y) of the unit aperture for uniform numbers u, v (n,): uniform on the unit disk
    (blades 0, by the concentric map), or on the regular polygon of `blades` corners on the unit circle
    with its first corner turned rotation + pi / blades from the x axis (Blender's blades and rotation)."""
    if blades < 3:
        a, b = 2.0 * u - 1.0, 2.0 * v - 1.0
        wide = np.abs(a) > np.abs(b)
        r = np.where(wide, a, b)
        safe_a = np.where(a == 0.0, 1.0, a)
        safe_b = np.where(b == 0.0, 1.0, b)
        phi = np.where(wide, (np.pi / 4.0) * (b / safe_a), (np.pi / 2.0) - (np.pi / 4.0) * (a / safe_b))
        return r * np.cos(phi), r * np.sin(phi)
    # one of the polygon's triangles (the centre and two neighbouring corners), then a point uniform in it:
    # s of the way out towards the far edge (s = sqrt of a uniform number), at v along that edge
    t = u * blades
    corner = np.minimum(np.floor(t), blades - 1)
    s = np.sqrt(t - corner)
    half = np.pi / blades
    # the triangle with its corners at angles -half and +half, turned to its place
    px = s * np.cos(half)
    py = (2.0 * v - 1.0) * s * np.sin(half)
    angle = rotation + corner * (2.0 * half)
    c, sn = np.cos(angle), np.sin(angle)
    return c * px - sn * py, sn * px + c * py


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
