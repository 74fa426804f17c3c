"""Image textures: the scene's images in one table, and their lookup at texture coordinates in compiled code.

An image is linear RGB (float32, rows from the bottom, as Blender's pixels
are), with an interpolation and an extension as Blender's Image Texture node
gives them. Texture coordinates (s, t) put the image's lower left corner at
(0, 0) and its upper right at (1, 1); texel (i, j) has its centre at
((i + 0.5) / width, (j + 0.5) / height).

- Interpolation: CLOSEST (the texel the point falls in), LINEAR (bilinear
  between the four nearest texel centres), CUBIC (the uniform cubic
  B-spline over the sixteen nearest, as Cycles' Cubic: smooth, and never
  beyond the texels' range).
- Extension, for coordinates outside [0, 1): REPEAT tiles the image, EXTEND
  repeats its edge texels, CLIP makes every texel outside black, MIRROR
  tiles it flipped every other time.

All images live in one flat texel array with a row of (offset, width,
height, interpolation, extension) per image, so that the kernels take two
arrays whatever the number of images. The lookup itself is compiled, in
texels.py; this module is plain data (the scene imports it).
"""

from dataclasses import dataclass, field

import numpy as np

INTERPOLATIONS = ("CLOSEST", "LINEAR", "CUBIC")
EXTENSIONS = ("REPEAT", "EXTEND", "CLIP", "MIRROR")

# What a texture that cannot be read shows, as Blender's renderers show a missing image.
MISSING = (1.0, 0.0, 1.0)


@dataclass(frozen=True)
class Textures:
    """The images of a scene: texels (n, 3) float32 of all images one after another, info (k, 5) int64 of
    (offset into texels, width, height, interpolation, extension), and each image's name."""

    texels: np.ndarray = field(default_factory=lambda: np.zeros((1, 3), np.float32))
    info: np.ndarray = field(default_factory=lambda: np.zeros((0, 5), np.int64))
    names: tuple = ()

    def __len__(self):
        return len(self.names)

    @property
    def nbytes(self):
        return int(self.texels.nbytes + self.info.nbytes)

    @staticmethod
    def build(images):
        """From (name, pixels (h, w, 3 or 4), interpolation, extension) tuples; the pixels' alpha is dropped."""
        texels, info, names, offset = [], [], [], 0
        for name, pixels, interpolation, extension in images:
            pixels = np.asarray(pixels, np.float32)
            if pixels.ndim != 3 or pixels.shape[2] < 3 or pixels.size == 0:
                pixels = missing_image()            # nothing to show: the missing image's magenta
            h, w = pixels.shape[:2]
            texels.append(pixels[..., :3].reshape(h * w, 3))
            info.append((offset, w, h, INTERPOLATIONS.index(interpolation), EXTENSIONS.index(extension)))
            names.append(str(name))
            offset += h * w
        if not texels:
            return Textures()
        return Textures(np.ascontiguousarray(np.concatenate(texels), np.float32),
                        np.array(info, np.int64).reshape(-1, 5), tuple(names))


def missing_image():
    """The pixels of a texture that cannot be read: one magenta texel."""
    return np.array(MISSING, np.float32).reshape(1, 1, 3)
