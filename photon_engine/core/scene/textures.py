"""Image textures: the scene's images in one table (surfaces/texels.py looks them up in compiled code).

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
# How an image's texels are held: linear float32; 8-bit sRGB (looked up as stored, then made linear, as
# Cycles reads 8-bit sRGB images); 8-bit linear (Non-Color data).
# A shader program (surfaces/programs.py) is a texture of a fourth kind: its row names its first word in
# `code`, and the hit runs it in place of a lookup.
ENCODINGS = ("LINEAR", "SRGB_BYTES", "LINEAR_BYTES", "PROGRAM")
PROGRAM = 3

# What a texture that cannot be read shows, as Blender's renderers show a missing image.
MISSING = (1.0, 0.0, 1.0)


@dataclass(frozen=True)
class Textures:
    """The images of a scene, each in the precision it is stored in: float texels (n, 3) float32 and byte
    texels (n', 3) uint8 of all images one after another, info (k, 6) int64 of (offset into its table,
    width, height, interpolation, extension, encoding), and each image's name; the shader programs' words
    code (int32) and constants data (float32), all programs one after another (a program's row: its first
    word, zeros, PROGRAM)."""

    texels: np.ndarray = field(default_factory=lambda: np.zeros((1, 3), np.float32))
    bytes: np.ndarray = field(default_factory=lambda: np.zeros((1, 3), np.uint8))
    info: np.ndarray = field(default_factory=lambda: np.zeros((0, 6), np.int64))
    names: tuple = ()
    code: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int32))
    data: np.ndarray = field(default_factory=lambda: np.zeros(1, np.float32))

    def programs(self):
        """Whether any texture is a shader program."""
        return bool(np.any(self.info[:, 5] == PROGRAM)) if len(self.info) else False

    def __len__(self):
        return len(self.names)

    @property
    def nbytes(self):
        return int(self.texels.nbytes + self.bytes.nbytes + self.info.nbytes + self.code.nbytes + self.data.nbytes)

    def linear_pixels(self, image):
        """Image `image`'s texels (h, w, 3) as linear colours (8-bit sRGB decoded texel by texel)."""
        values = self.pixels(image)
        return srgb_to_linear(values) if self.info[image, 5] == 1 else values

    def pixels(self, image):
        """Image `image`'s texels (h, w, 3) as stored (floats, or bytes / 255)."""
        offset, w, h, _, _, encoding = (int(x) for x in self.info[image])
        table = self.texels if encoding == 0 else self.bytes
        values = table[offset:offset + w * h].reshape(h, w, 3)
        return values if encoding == 0 else values.astype(np.float32) / np.float32(255.0)

    @staticmethod
    def build(images):
        """From (name, pixels (h, w, 3 or 4), interpolation, extension[, encoding]) tuples: float pixels for
        LINEAR, values 0..255 (or 0..1, rounded to bytes) for the byte encodings; alpha is dropped. For
        PROGRAM, `pixels` is (words, constants) of one program (its header's constants offset is set here)."""
        floats, bytes_, info, names = [], [], [], []
        code, data = [], []
        offsets = [0, 0]
        words = values = 0
        for entry in images:
            name, pixels, interpolation, extension = entry[:4]
            encoding = entry[4] if len(entry) > 4 else "LINEAR"
            if encoding == "PROGRAM":
                program, constants = (np.array(part) for part in pixels)
                program = program.astype(np.int32)
                program[2] = values
                code.append(program)
                data.append(np.asarray(constants, np.float32))
                info.append((words, 0, 0, 0, 0, PROGRAM))
                names.append(str(name))
                words += len(program)
                values += len(constants)
                continue
            pixels = np.asarray(pixels)
            if pixels.ndim != 3 or pixels.shape[2] < 3 or pixels.size == 0:
                pixels, encoding = missing_image(), "LINEAR"   # nothing to show: the missing image's magenta
            h, w = pixels.shape[:2]
            rgb = pixels[..., :3].reshape(h * w, 3)
            kind = ENCODINGS.index(encoding)
            if kind == 0:
                floats.append(np.asarray(rgb, np.float32))
            else:
                if rgb.dtype != np.uint8:
                    rgb = np.round(np.clip(np.nan_to_num(np.asarray(rgb, np.float64)), 0.0, 1.0) * 255.0)
                bytes_.append(np.asarray(rgb, np.uint8))
            table = 0 if kind == 0 else 1
            info.append((offsets[table], w, h, INTERPOLATIONS.index(interpolation), EXTENSIONS.index(extension),
                         kind))
            names.append(str(name))
            offsets[table] += h * w
        if not info:
            return Textures()
        empty = Textures()
        return Textures(np.ascontiguousarray(np.concatenate(floats), np.float32) if floats else empty.texels,
                        np.ascontiguousarray(np.concatenate(bytes_), np.uint8) if bytes_ else empty.bytes,
                        np.array(info, np.int64).reshape(-1, 6), tuple(names),
                        np.ascontiguousarray(np.concatenate(code), np.int32) if code else empty.code,
                        np.ascontiguousarray(np.concatenate(data + [np.zeros(1, np.float32)]), np.float32)
                        if data else empty.data)


def srgb_to_linear(x):
    """The sRGB transfer function's inverse, for numpy (the texel lookup has its compiled form)."""
    x = np.asarray(x)
    return np.where(x <= 0.04045, x / 12.92, ((np.maximum(x, 0.0) + 0.055) / 1.055) ** 2.4).astype(np.float32)


def missing_image():
    """The pixels of a texture that cannot be read: one magenta texel."""
    return np.array(MISSING, np.float32).reshape(1, 1, 3)
