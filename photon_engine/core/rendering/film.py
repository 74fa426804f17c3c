"""Pass buffers, the pixel filter, and EXR files.

Images are (height, width, channels) float32 with row 0 at the top. The pixel
filter is applied by importance sampling: each camera sample is offset from
its pixel centre with the filter's own distribution, so every sample weighs
the same and a pixel is the plain mean of its samples (as Cycles does).
"""

from functools import lru_cache

import numpy as np

from ..kernels import native

# (name, channel names) of every pass, in the order the engine registers them.
PASSES = (
    ("Combined", "RGBA"),
    ("Direct", "RGB"),
    ("Specular", "RGB"),
    ("Caustics", "RGB"),
    ("Indirect", "RGB"),
    ("Emission", "RGB"),
    ("Volume Direct", "RGB"),
    ("Volume Indirect", "RGB"),
    ("Photon Map", "RGB"),
    ("Depth", "Z"),
    ("Normal", "XYZ"),
    ("Albedo", "RGB"),
)

# The light terms whose sum is Combined, in the order they are added.
LIGHT_TERMS = ("Emission", "Direct", "Specular", "Caustics", "Indirect", "Volume Direct", "Volume Indirect")

# Depth of a pixel that sees nothing, as Blender writes it.
DEPTH_OF_BACKGROUND = 1e10


def new_passes(width, height):
    return {name: np.zeros((height, width, len(ch)), np.float32) for name, ch in PASSES}


def combine(passes):
    """Set Combined's RGB to the exact float32 sum of the light terms, in LIGHT_TERMS order."""
    total = np.zeros_like(passes["Direct"])
    for name in LIGHT_TERMS:
        total += passes[name]
    passes["Combined"][..., :3] = total
    return passes


class Sum:
    """The passes of a progressive render's passes added up; mean() is the image they make together.

    Every pass is a mean over its pixels' samples, all passes take as many, so the image is their plain
    mean (in float64), with Combined made again from it; Depth is the first pass's (it is not a light
    quantity: an average would put edges at depths between the surfaces)."""

    def __init__(self):
        self.count, self._sums, self._first = 0, None, None

    def add(self, passes):
        self.count += 1
        if self._first is None:
            self._first = passes
            return
        if self._sums is None:
            self._sums = {name: image.astype(np.float64) for name, image in self._first.items() if name != "Depth"}
        for name, total in self._sums.items():
            total += passes[name]

    def mean(self, last=False):
        """The mean of the passes so far (passes as new_passes makes them), or None before the first.

        last: nothing is added or read after it, so the first pass's own arrays go into the image rather
        than copies of them (a one-pass render at 1024 x 1024 peaked 116 MiB higher with the copies)."""
        if self._sums is None:
            if self._first is None:
                return None
            return combine(self._first if last else {name: image.copy() for name, image in self._first.items()})
        out = {name: (total * (1.0 / self.count)).astype(np.float32) for name, total in self._sums.items()}
        out["Depth"] = self._first["Depth"] if last else self._first["Depth"].copy()
        return combine(out)


def pixel_means(values, spp):
    """Per-pixel means (k, c) float64 of samples (c, k * spp) stored pixel by pixel (summed in float64)."""
    c = values.shape[0]
    return np.einsum("cks->kc", values.reshape(c, -1, spp), dtype=np.float64) * (1.0 / spp)


# --- pixel filter ------------------------------------------------------------

# Entries of the filter's inverse-CDF table. The window vanishes like a high
# power at its edges, so the first and last entries stretch over a wide
# stretch of offsets; with 2^16 entries they hold 1.5e-5 of the samples each.
FILTER_TABLE_SIZE = 1 << 16


def blackman_harris(x, width):
    """The Blackman-Harris window over [-width/2, width/2] (zero outside)."""
    t = 2.0 * np.pi * (x / width + 0.5)
    w = 0.35875 - 0.48829 * np.cos(t) + 0.14128 * np.cos(2 * t) - 0.01168 * np.cos(3 * t)
    return np.where(np.abs(x) <= 0.5 * width, w, 0.0)


@lru_cache(maxsize=8)
def _filter_table(width):
    """Offsets [px] at FILTER_TABLE_SIZE + 1 evenly spaced values of the filter's CDF."""
    # Blender's filter size w is the window's half-support, as in Cycles: the
    # Blackman-Harris window spans [-w, w].
    x = np.linspace(-width, width, 4 * FILTER_TABLE_SIZE + 1)
    w = blackman_harris(x, 2.0 * width)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]))])
    cdf /= cdf[-1]
    return np.interp(np.linspace(0.0, 1.0, FILTER_TABLE_SIZE + 1), cdf, x).astype(np.float32)


def filter_offsets(u, width):
    """Offsets from the pixel centre [px] for uniform numbers u, along one axis (the filter is separable)."""
    if width <= 1e-6:
        return np.zeros_like(u)
    table = _filter_table(float(width))
    t = u * np.float32(FILTER_TABLE_SIZE)
    i = np.minimum(t.astype(np.int32), FILTER_TABLE_SIZE - 1)
    f = t - i.astype(np.float32)
    lo = np.take(table, i)
    return lo + f * (np.take(table, i + 1) - lo)


# --- EXR -------------------------------------------------------------------------

def write_exr(path, passes, layer=""):
    """A multilayer float32 EXR with channels '<layer>.<pass>.<channel>' (Blender's naming)."""
    OpenEXR = native.openexr()
    prefix = f"{layer}." if layer else ""
    channels = {}
    for name, chans in PASSES:
        if name not in passes:
            continue
        image = np.asarray(passes[name], dtype=np.float32)
        for i, c in enumerate(chans[:image.shape[-1]]):
            channels[f"{prefix}{name}.{c}"] = np.ascontiguousarray(image[..., i])
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, channels).write(str(path))


def read_exr(path):
    """{'<layer>.<pass>.<channel>' or '<pass>.<channel>': (h, w) float32} from any EXR, every part."""
    OpenEXR = native.openexr()
    f = OpenEXR.File(str(path), separate_channels=True)
    out = {}
    for part in f.parts:
        for key, channel in part.channels.items():
            out[key] = np.asarray(channel.pixels, dtype=np.float32)
    return out


def passes_from_channels(channels, layer=None):
    """Regroup read_exr's channels into {pass: (h, w, c)} for one layer (the first if None)."""
    groups = {}
    for key, pixels in channels.items():
        parts = key.split(".")
        if len(parts) < 2:
            continue
        lay, name, chan = (".".join(parts[:-2]), parts[-2], parts[-1])
        groups.setdefault(lay, {}).setdefault(name, {})[chan] = pixels
    if not groups:
        return {}
    lay = layer if layer is not None else sorted(groups)[0]
    order = dict(PASSES)
    canonical = "RGBAXYZUVW"
    out = {}
    for name, chans in groups[lay].items():
        names = order.get(name) or sorted(chans, key=lambda c: (canonical.find(c) % len(canonical + " "), c))
        out[name] = np.stack([chans[c] for c in names if c in chans], axis=-1)
    return out
