"""The compiled lookup of image textures (textures.py says what the images, coordinates and modes are)."""

import math

import numpy as np

from ..kernels.jit import compiled
from ..scene.textures import Textures


@compiled(inline="always")
def _wrap(i, n, extension):
    """Texel index i (any integer) along an axis of n texels, or -1 where CLIP leaves it out."""
    if extension == 0:                 # REPEAT
        return i % n
    if extension == 1:                 # EXTEND
        return min(max(i, 0), n - 1)
    if extension == 2:                 # CLIP
        return i if 0 <= i < n else -1
    period = i % (2 * n)               # MIRROR
    return period if period < n else 2 * n - 1 - period


@compiled(inline="always")
def _texel(texels, bytes_, offset, w, h, i, j, extension, encoding):
    """Texel (i, j) as stored (bytes as 0..1), wrapped by the extension."""
    x = _wrap(i, w, extension)
    y = _wrap(j, h, extension)
    if x < 0 or y < 0:
        return 0.0, 0.0, 0.0
    k = offset + y * w + x
    if encoding == 0:
        return np.float64(texels[k, 0]), np.float64(texels[k, 1]), np.float64(texels[k, 2])
    scale = 1.0 / 255.0
    return bytes_[k, 0] * scale, bytes_[k, 1] * scale, bytes_[k, 2] * scale


@compiled(inline="always")
def _linear(c):
    """sRGB's transfer function inverted."""
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


@compiled(inline="always")
def _decoded(r, g, b, encoding):
    if encoding == 1:
        return _linear(r), _linear(g), _linear(b)
    return r, g, b


@compiled(inline="always")
def _spline(t):
    """The uniform cubic B-spline's four weights at fraction t."""
    return ((((-1.0 / 6.0) * t + 0.5) * t - 0.5) * t + 1.0 / 6.0, (0.5 * t - 1.0) * t * t + 2.0 / 3.0,
            ((-0.5 * t + 0.5) * t + 0.5) * t + 1.0 / 6.0, (1.0 / 6.0) * t * t * t)


# Not inlined: the camera, photon and gather kernels each call it from several places, and inlining it
# into all of them tripled the kernels' compile time (72 s to 236 s on this machine).
@compiled()
def sample(info, texels, bytes_, image, s, t):
    """The linear colour (r, g, b) of image `image` at texture coordinates (s, t); black for non-finite ones.
    Interpolated as the texels are stored (8-bit sRGB before it is made linear, as Cycles does)."""
    if not (math.isfinite(s) and math.isfinite(t)):
        return 0.0, 0.0, 0.0
    offset, w, h, interpolation, extension = info[image, 0], info[image, 1], info[image, 2], info[image, 3], \
        info[image, 4]
    encoding = info[image, 5]
    # texel units, wrapped near the image for REPEAT and MIRROR so that far coordinates keep their precision
    x = s * w
    y = t * h
    if extension == 0 or extension == 3:
        period_x = w * (1 if extension == 0 else 2)
        period_y = h * (1 if extension == 0 else 2)
        x -= math.floor(x / period_x) * period_x
        y -= math.floor(y / period_y) * period_y
    if interpolation == 0:
        r, g, b = _texel(texels, bytes_, offset, w, h, int(math.floor(x)), int(math.floor(y)), extension, encoding)
        return _decoded(r, g, b, encoding)
    x -= 0.5
    y -= 0.5
    i = int(math.floor(x))
    j = int(math.floor(y))
    fx = x - i
    fy = y - j
    r = g = b = 0.0
    if interpolation == 1:
        for dj in range(2):
            wy = fy if dj else 1.0 - fy
            for di in range(2):
                weight = wy * (fx if di else 1.0 - fx)
                tr, tg, tb = _texel(texels, bytes_, offset, w, h, i + di, j + dj, extension, encoding)
                r += weight * tr
                g += weight * tg
                b += weight * tb
        return _decoded(r, g, b, encoding)
    ux = _spline(fx)
    uy = _spline(fy)
    for dj in range(4):
        for di in range(4):
            weight = uy[dj] * ux[di]
            tr, tg, tb = _texel(texels, bytes_, offset, w, h, i + di - 1, j + dj - 1, extension, encoding)
            r += weight * tr
            g += weight * tg
            b += weight * tb
    # the B-spline's weights are positive: the stored range holds, and so does the decoded one
    return _decoded(r, g, b, encoding)


def _lookup_examples():
    tiny = Textures.build([("warm", np.zeros((2, 2, 3), np.float32), "LINEAR", "REPEAT")])
    return [(tiny.info, tiny.texels, tiny.bytes, np.zeros(1, np.int64), np.zeros(1), np.zeros(1), np.zeros((3, 1)))]


@compiled(examples=_lookup_examples)
def _lookup(info, texels, bytes_, image, s, t, out):
    for k in range(s.shape[0]):
        r, g, b = sample(info, texels, bytes_, image[k], s[k], t[k])
        out[0, k] = r
        out[1, k] = g
        out[2, k] = b


def lookup(textures, image, s, t):
    """Colours (3, n) float64 of images image (n,) at coordinates s, t (n,): the kernels' lookup, for numpy."""
    s = np.ascontiguousarray(s, np.float64)
    out = np.zeros((3, len(s)), np.float64)
    _lookup(textures.info, textures.texels, textures.bytes, np.broadcast_to(np.asarray(image, np.int64), s.shape).copy(), s,
            np.ascontiguousarray(t, np.float64), out)
    return out
