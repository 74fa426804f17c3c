"""The world's light from an equirectangular image: its radiance, and directions drawn where it is bright.

An environment (scene.Environment) gives the radiance arriving from direction
d as strength x the image at the equirectangular coordinates of frame @ d, laid
out as Cycles lays them: u = (pi - atan2(y, x)) / 2 pi, v = 1 - acos(z) / pi, so
that the image's centre looks along +X and its top row straight up.

Directions are drawn from a piecewise-constant table over the image's pixels
(at most MAX_COLUMNS across: larger images are reduced by the brightest pixel
of each block), a row picked by the marginal distribution, then a pixel in it,
then a point uniformly in the pixel's (u, v) rectangle. A pixel's weight is its
brightness, or half its brightest neighbour's if that is more (a Linear or Cubic
lookup blends neighbours, so a dark pixel next to the sun still shows some of
it), times sin(theta), the share of the sphere its row covers, plus a small floor: every direction from
which light arrives has a positive density, so that the estimates that divide
by it stay unbiased. The density per steradian of a point (u, v) is
p(pixel) x columns x rows / (2 pi^2 sin theta).

The world's row of the light table (direct.LightTable) holds the constants
(W_* below); the tables travel as one tuple (info, texels, bytes, marginal,
conditional), the image tables of textures.py and the two cumulative tables.
"""

import math

import numpy as np

from ..kernels.jit import compiled
from ..kernels.vectors import times3
from ..scene.textures import Textures
from ..surfaces.texels import sample as texel_sample

# the world's row in the light table
W_RADIANCE, W_MAP, W_IMAGE, W_STRENGTH, W_FRAME, W_COLUMNS, W_ROWS = 0, 3, 4, 5, 8, 17, 18

MAX_COLUMNS = 1024
# Each pixel's weight is at least this share of the mean weight: light from a dark part of the image is found
# now and then by the table, and always by the cosine-weighted half of direct.sample_light.
FLOOR = 1e-3
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def no_tables():
    """The tuple the kernels take when the world has no image."""
    return (np.zeros((1, 6), np.int64), np.zeros((1, 3), np.float32), np.zeros((1, 3), np.uint8), np.zeros(2),
            np.zeros((1, 2)))


def solid_angles(height, width):
    """The solid angle (height,) of one pixel in each row (row 0 at the bottom) of an equirectangular image."""
    v = np.arange(height + 1) / height
    cos_theta = np.cos(np.pi * (1.0 - v))           # theta from +Z: pi at v = 0, 0 at v = 1
    return (2.0 * np.pi / width) * (cos_theta[1:] - cos_theta[:-1])


def importance(pixels, strength, interpolated=True, max_columns=MAX_COLUMNS):
    """(marginal (rows + 1,), conditional (rows, columns + 1)) cumulative tables, float64, of an image's
    pixels (h, w, 3) linear, for directions drawn in proportion to the light they bring; `interpolated`
    when the lookup blends neighbouring pixels (Linear, Cubic), not for Closest."""
    rgb = np.nan_to_num(np.asarray(pixels, np.float64)[..., :3], nan=0.0, posinf=0.0, neginf=0.0)
    weight = np.maximum(rgb, 0.0) @ (LUMINANCE * np.asarray(strength, np.float64))
    h, w = weight.shape
    if interpolated:
        # half the brightest of the eight neighbours at least: the lookup carries up to about half of a
        # neighbour's value into a pixel's edge (the image wraps around in u)
        padded = np.pad(weight, ((1, 1), (0, 0)), mode="edge")
        padded = np.concatenate([padded[:, -1:], padded, padded[:, :1]], axis=1)
        around = np.max([padded[1 + dj:1 + dj + h, 1 + di:1 + di + w] for dj in (-1, 0, 1) for di in (-1, 0, 1)
                         if dj or di], axis=0)
        weight = np.maximum(weight, 0.5 * around)
    if w > max_columns:
        f = -(-w // max_columns)
        g = min(f, h)                       # square blocks: an equirectangular image is twice as wide as high
        weight = np.pad(weight, ((0, -h % g), (0, -w % f)), mode="edge")
        weight = weight.reshape(weight.shape[0] // g, g, weight.shape[1] // f, f).max(axis=(1, 3))
    rows, columns = weight.shape
    weight = weight * solid_angles(rows, columns)[:, None]
    mean = weight.mean()
    weight = weight + (FLOOR * mean if mean > 0.0 else 1.0)
    row_sums = weight.sum(axis=1)
    marginal = np.concatenate([[0.0], np.cumsum(row_sums)])
    marginal /= marginal[-1]
    conditional = np.concatenate([np.zeros((rows, 1)), np.cumsum(weight, axis=1)], axis=1)
    conditional /= conditional[:, -1:]
    marginal[-1] = 1.0
    conditional[:, -1] = 1.0
    return np.ascontiguousarray(marginal), np.ascontiguousarray(conditional)


def integral(pixels, strength):
    """(3,) the radiance integrated over the sphere: the irradiance a sphere's cross-section receives per
    unit area from all around (W / m^2 for each unit of area facing each way), from the pixels as stored."""
    rgb = np.maximum(np.nan_to_num(np.asarray(pixels, np.float64)[..., :3], nan=0.0, posinf=0.0), 0.0)
    h, w = rgb.shape[:2]
    return np.einsum("hwc,h->c", rgb, solid_angles(h, w)) * np.asarray(strength, np.float64)


# --- compiled -------------------------------------------------------------------------------

@compiled(inline="always")
def _to_map(row, dx, dy, dz):
    return times3(row, W_FRAME, dx, dy, dz)


@compiled(inline="always")
def _from_map(row, x, y, z):
    """The frame is orthogonal: its transpose takes the image's directions back to the world."""
    f = W_FRAME
    return (row[f] * x + row[f + 3] * y + row[f + 6] * z, row[f + 1] * x + row[f + 4] * y + row[f + 7] * z,
            row[f + 2] * x + row[f + 5] * y + row[f + 8] * z)


@compiled(inline="always")
def _coordinates(x, y, z):
    """(u, v, sin theta) of a unit direction in the image's frame."""
    u = (math.pi - math.atan2(y, x)) * (0.5 / math.pi)
    z = min(max(z, -1.0), 1.0)
    return u, 1.0 - math.acos(z) / math.pi, math.sqrt(max(0.0, 1.0 - z * z))


@compiled()
def radiance(row, tables, dx, dy, dz):
    """The radiance (r, g, b) arriving from direction d (any length but zero)."""
    if row[W_MAP] == 0.0:
        return row[W_RADIANCE], row[W_RADIANCE + 1], row[W_RADIANCE + 2]
    info, texels, bytes_ = tables[0], tables[1], tables[2]
    x, y, z = _to_map(row, dx, dy, dz)
    length = math.sqrt(x * x + y * y + z * z)
    if not length > 0.0:
        return 0.0, 0.0, 0.0
    u, v, _ = _coordinates(x / length, y / length, z / length)
    r, g, b = texel_sample(info, texels, bytes_, int(row[W_IMAGE]), u, v)
    return r * row[W_STRENGTH], g * row[W_STRENGTH + 1], b * row[W_STRENGTH + 2]


@compiled()
def density(row, tables, dx, dy, dz):
    """The density per steradian with which `draw` gives the unit direction d."""
    marginal, conditional = tables[3], tables[4]
    columns, rows = int(row[W_COLUMNS]), int(row[W_ROWS])
    x, y, z = _to_map(row, dx, dy, dz)
    u, v, sin_theta = _coordinates(x, y, z)
    if not sin_theta > 0.0:
        return 0.0
    i = min(max(int(u * columns), 0), columns - 1)
    j = min(max(int(v * rows), 0), rows - 1)
    p = (marginal[j + 1] - marginal[j]) * (conditional[j, i + 1] - conditional[j, i])
    return p * columns * rows / (2.0 * math.pi * math.pi * sin_theta)


@compiled(inline="always")
def _pick(cdf, u):
    """(index, remainder in [0, 1)) of u in the cumulative table cdf (0 .. 1)."""
    n = cdf.shape[0] - 1
    k = min(max(np.searchsorted(cdf, u, side="right") - 1, 0), n - 1)
    width = cdf[k + 1] - cdf[k]
    rest = (u - cdf[k]) / width if width > 0.0 else 0.5
    return k, min(max(rest, 0.0), 1.0)


@compiled()
def draw(row, tables, u0, u1):
    """A unit direction (x, y, z) towards the world, drawn from the image's table by two numbers in [0, 1),
    and its density per steradian."""
    marginal, conditional = tables[3], tables[4]
    columns, rows = int(row[W_COLUMNS]), int(row[W_ROWS])
    j, fv = _pick(marginal, u0)
    i, fu = _pick(conditional[j], u1)
    u = (i + fu) / columns
    v = (j + fv) / rows
    theta = math.pi * (1.0 - v)
    phi = math.pi - 2.0 * math.pi * u
    sin_theta = math.sin(theta)
    x, y, z = sin_theta * math.cos(phi), sin_theta * math.sin(phi), math.cos(theta)
    p = (marginal[j + 1] - marginal[j]) * (conditional[j, i + 1] - conditional[j, i])
    pdf = p * columns * rows / (2.0 * math.pi * math.pi * sin_theta) if sin_theta > 0.0 else 0.0
    wx, wy, wz = _from_map(row, x, y, z)
    return (wx, wy, wz), pdf


def _example():
    """A world image's row and tables (2 x 4 texels) and one direction, for the kernels' examples."""
    tiny = Textures.build([("warm", np.ones((2, 4, 3), np.float32), "LINEAR", "REPEAT")])
    marginal, conditional = importance(np.ones((2, 4, 3)), np.ones(3))
    tables = (tiny.info, tiny.texels, tiny.bytes, marginal, conditional)
    row = np.zeros(24)
    row[W_MAP], row[W_FRAME], row[W_FRAME + 4], row[W_FRAME + 8], row[W_COLUMNS], row[W_ROWS] = 1, 1, 1, 1, 4, 2
    d = np.zeros((3, 1))
    d[2] = 1.0
    return row, tables, d


@compiled(examples=lambda: [_example() + (np.zeros((3, 1)),)])
def radiance_of(row, tables, directions, out):
    """out (3, n) = the radiance arriving from each of directions (3, n)."""
    for k in range(directions.shape[1]):
        r = radiance(row, tables, directions[0, k], directions[1, k], directions[2, k])
        out[0, k], out[1, k], out[2, k] = r[0], r[1], r[2]


@compiled(examples=lambda: [_example()[:2] + (np.full((2, 1), 0.5), np.zeros((3, 1)), np.zeros(1))])
def draw_many(row, tables, u, directions, pdf):
    """Directions (3, n) and their densities (n,) from numbers u (2, n)."""
    for k in range(u.shape[1]):
        w, p = draw(row, tables, u[0, k], u[1, k])
        directions[0, k], directions[1, k], directions[2, k] = w[0], w[1], w[2]
        pdf[k] = p


@compiled(examples=lambda: [_example() + (np.zeros(1),)])
def density_of(row, tables, directions, out):
    for k in range(directions.shape[1]):
        out[k] = density(row, tables, directions[0, k], directions[1, k], directions[2, k])
