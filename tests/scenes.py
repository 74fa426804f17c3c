"""Core scenes for tests, built without Blender."""

import numpy as np

from photon_engine.core import Camera, SceneBuilder
from photon_engine.core.rays.camera import look_at, orthographic, perspective


def quad(half, z=0.0):
    """Vertices and triangles of the square [-half, half]^2 at height z, facing +z."""
    v = [(-half, -half, z), (half, -half, z), (half, half, z), (-half, half, z)]
    return np.array(v, dtype=np.float64), np.array([(0, 1, 2), (0, 2, 3)])


def icosphere(radius=1.0, center=(0.0, 0.0, 0.0), subdivisions=3):
    """A triangulated sphere, outward winding."""
    t = (1.0 + 5 ** 0.5) / 2.0
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
         (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11),
         (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    for _ in range(subdivisions):
        cache, faces = {}, []

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]
        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            faces += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        f = faces
    return np.array(verts) * radius + np.asarray(center, float), np.array(f)


def plane_scene(lights, albedo=0.5, size=100.0, width=64, height=64, view=8.0, ortho=True):
    """A large diffuse floor at z = 0 seen from above by a camera at height 10."""
    b = SceneBuilder()
    m = b.material("floor", diffuse=(albedo,) * 3)
    v, f = quad(size / 2.0)
    b.add_mesh("Floor", v, f, material=m)
    to_world = look_at((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))
    proj = orthographic(view, width, height) if ortho else perspective(np.radians(45.0), width, height)
    # rebase=False: tests compute answers in the coordinates they wrote
    return b.build(camera=Camera(to_world, proj, width, height, orthographic=ortho), lights=lights, rebase=False)


def floor_points(width=64, height=64, view=8.0):
    """World positions (h, w, 3) of the pixel centres on the floor of plane_scene (orthographic, from above).

    Worked out from the camera's definition, not with the renderer's code: the
    view spans `view` units across, x to the right, y up the image.
    """
    step = view / width
    xs = -view / 2.0 + (np.arange(width) + 0.5) * step
    ys = view * height / width / 2.0 - (np.arange(height) + 0.5) * step
    x, y = np.meshgrid(xs, ys)
    return np.stack([x, y, np.zeros_like(x)], axis=-1)


def box_mesh(size, location=(0.0, 0.0, 0.0), rotation_z=0.0):
    """Vertices and outward-wound triangles of a box standing on z = location z (as the samples' box_object)."""
    sx, sy, sz = (0.5 * s for s in size)
    v = np.array([(x, y, z) for z in (0.0, 2 * sz) for y in (-sy, sy) for x in (-sx, sx)], float)
    c, s = np.cos(rotation_z), np.sin(rotation_z)
    v = v @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) + np.asarray(location, float)
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    return v, np.array([t for a, b, c_, d in quads for t in ((a, b, c_), (a, c_, d))])


def cornell_box(scale=1.0, offset=(0.0, 0.0, 0.0), width=32, height=32, light_power=40.0, boxes=True,
                rebase=True, spheres=False):
    """The Cornell box sample (sample_blends/make_samples.py) as a core scene, scaled by `scale` about the
    floor's centre and moved by `offset`; the light's power is scaled by scale^2 so that radiance is unchanged.
    spheres=True: the glass-and-mirror box instead (its two spheres for the two boxes)."""
    from photon_engine.core import AreaLight
    from scene_data import COLORS, CORNELL_BOXES, CORNELL_WALLS
    s, offset = float(scale), np.asarray(offset, float)
    place = lambda p: np.asarray(p, float) * s + offset
    b = SceneBuilder()
    materials = {name: b.material(name, diffuse=color) for name, color in COLORS.items()}
    white = materials["White"]
    for name, (v, color) in CORNELL_WALLS.items():
        b.add_mesh(name, place(v), [(0, 1, 2), (0, 2, 3)], material=materials[color])
    if spheres:
        boxes = False
        mirror = b.material("Mirror", diffuse=(0.0,) * 3, specular=(0.9,) * 3, roughness=0.0)
        glass = b.material("Glass", diffuse=(0.0,) * 3, transmission=(1.0,) * 3, ior=1.5, roughness=0.0)
        for name, center, m in (("Mirror Sphere", (-0.45, 0.35, 0.35), mirror), ("Glass Sphere", (0.45, -0.3, 0.35), glass)):
            v, f = icosphere(0.35, center, subdivisions=3)
            b.add_mesh(name, place(v), f, corner_normals=(place(v) - place(center))[f] / (0.35 * s), material=m)
    if boxes:
        for name, (size, loc, rot) in CORNELL_BOXES.items():
            v, f = box_mesh(size, loc, np.radians(rot))
            b.add_mesh(name, place(v), f, material=white)
    light = AreaLight("Area Light", place((0.0, 0.0, 1.98)), np.array([0.25 * s, 0, 0]), np.array([0, 0.25 * s, 0]),
                      np.array([0.0, 0.0, -1.0]), np.full(3, light_power * s * s))
    # the sample's 50 mm lens on a 36 mm sensor, clip planes scaled with the scene
    to_world = look_at(place((0.0, -4.0, 1.0)), place((0.0, 0.0, 1.0)))
    proj = perspective(2.0 * np.arctan(18.0 / 50.0), width, height, near=0.01 * s, far=100.0 * s)
    return b.build(camera=Camera(to_world, proj, width, height), lights=[light], rebase=rebase)


def window_room(width=48, height=48):
    """The window room sample (sample_blends/scene_data.ROOM_*) as a core scene: a closed room of thick walls
    on a wide ground, lit through one window by a low sun and a constant sky."""
    from photon_engine.core import SunLight
    from scene_data import (ROOM_BLOCKS, ROOM_CAMERA, ROOM_COLORS, ROOM_GROUND, ROOM_SKY, ROOM_SUN,
                            sun_direction)
    b = SceneBuilder()
    materials = {name: b.material(name, diffuse=color) for name, color in ROOM_COLORS.items()}
    for name, (size, location, rotation, material) in ROOM_BLOCKS.items():
        v, f = box_mesh(size, location, np.radians(rotation))
        b.add_mesh(name, v, f, material=materials[material])
    v, f = quad(0.5 * ROOM_GROUND[0], ROOM_GROUND[1])
    b.add_mesh("Ground", v, f, material=materials[ROOM_GROUND[2]])
    sun = SunLight("Sun", np.array(sun_direction(ROOM_SUN["elevation"], ROOM_SUN["azimuth"])),
                   np.full(3, ROOM_SUN["strength"]), np.radians(ROOM_SUN["angle"]))
    # Blender's lens on a 36 mm sensor (sensor fit: the wider side)
    to_world = look_at(ROOM_CAMERA["eye"], ROOM_CAMERA["target"])
    proj = perspective(2.0 * np.arctan(18.0 / ROOM_CAMERA["lens"]), width, height)
    return b.build(camera=Camera(to_world, proj, width, height), lights=[sun],
                   world=np.asarray(ROOM_SKY[0]) * ROOM_SKY[1])


def block_means(image, size):
    """Means over size x size blocks of an (h, w, c) image: (h / size, w / size, c)."""
    h, w = image.shape[:2]
    return image[:h - h % size, :w - w % size].reshape(h // size, size, w // size, size, -1).mean(axis=(1, 3))


def assert_alike(image, reference, noise, blocks=8, factor=5.0, what=""):
    """Block means of image and reference agree within `factor` x `noise` (the RMS block difference
    of two renders of the reference with different seeds), and their means within that over the
    square root of the number of blocks."""
    a, b = block_means(image, blocks), block_means(reference, blocks)
    worst = np.abs(a - b).max()
    assert worst <= factor * noise + 1e-7, f"{what}: largest block difference {worst:.4g}, noise {noise:.4g}"
    assert abs(image.mean() - reference.mean()) <= factor * noise / np.sqrt(a[..., 0].size) + 1e-7, what
