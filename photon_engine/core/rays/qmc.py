"""Stratified numbers for the camera's samples: Owen-scrambled Sobol points, two dimensions at a time.

A pixel's samples integrate nearly the same functions (the light over the
same area light, the indirect light over nearly the same hemisphere), so
numbers spread evenly over [0, 1)^2 across a pixel's samples leave much less
noise than independent ones: each 2D use of numbers (the pixel filter's
offset, an area light's point, a gather ray's direction) takes the first two
dimensions of the Sobol sequence, which are a (0, 2)-sequence: every
power-of-two run of its points has one point in each of as many equal
rectangles of any shape.

The points are randomised as Burley (2020, "Practical Hash-based Owen
Scrambling") describes: for each pixel and each use, the sample index is
shuffled and each coordinate Owen-scrambled (a nested uniform scramble by
hashing, after Laine and Karras), with seeds hashed from the render's seed,
the pixel and the use. Each number stays uniform on [0, 1) and the uses are
independent of one another, so every estimate stays unbiased; only the
pixel's own samples are stratified against each other. Everything depends
on the seed, the pixel and the sample's index alone, not on batches or
threads.
"""

import numpy as np

from ..kernels.jit import compiled
MASK = np.uint64(0xFFFFFFFF)
K_00FF00FF = np.uint64(0x00FF00FF)
K_0F0F0F0F = np.uint64(0x0F0F0F0F)
K_33333333 = np.uint64(0x33333333)
K_55555555 = np.uint64(0x55555555)
K_6C50B47C = np.uint64(0x6C50B47C)
K_7FEB352D = np.uint64(0x7FEB352D)
K_846CA68B = np.uint64(0x846CA68B)
K_8D22F6E6 = np.uint64(0x8D22F6E6)
K_9E3779B9 = np.uint64(0x9E3779B9)
K_B82F1E52 = np.uint64(0xB82F1E52)
K_C7AFE638 = np.uint64(0xC7AFE638)


@compiled(inline="always")
def _mix(x):
    """A 32-bit integer hash (a multiply-xorshift finaliser) of x < 2^32."""
    x ^= x >> 16
    x = (x * K_7FEB352D) & MASK
    x ^= x >> 15
    x = (x * K_846CA68B) & MASK
    x ^= x >> 16
    return x


@compiled(inline="always")
def _combine(seed, value):
    """A hash of a seed and a further value (both < 2^32)."""
    return _mix((seed ^ ((value + K_9E3779B9 + ((seed << 6) & MASK) + (seed >> 2)) & MASK)) & MASK)


@compiled(inline="always")
def _reverse(x):
    """The 32 bits of x in reverse order."""
    x = ((x >> 1) & K_55555555) | ((x & K_55555555) << 1)
    x = ((x >> 2) & K_33333333) | ((x & K_33333333) << 2)
    x = ((x >> 4) & K_0F0F0F0F) | ((x & K_0F0F0F0F) << 4)
    x = ((x >> 8) & K_00FF00FF) | ((x & K_00FF00FF) << 8)
    return ((x >> 16) | (x << 16)) & MASK


@compiled(inline="always")
def _permute(x, seed):
    """Laine and Karras' permutation of x < 2^32 with Burley's constants: each bit flipped by a hash of the
    bits below it. On the reversed bits of a number it is a nested uniform (Owen) scramble of that number."""
    x = (x + seed) & MASK
    x ^= (x * K_6C50B47C) & MASK
    x ^= (x * K_B82F1E52) & MASK
    x ^= (x * K_C7AFE638) & MASK
    x ^= (x * K_8D22F6E6) & MASK
    return x


@compiled(inline="always")
def _owen(x, seed):
    """A nested uniform scramble of the bits of x: each bit flipped by a hash of the bits above it."""
    return _reverse(_permute(_reverse(x), seed))


@compiled(inline="always")
def _pascal_reversed(i):
    """The second coordinate of Sobol point i (the dimension whose generator matrix is Pascal's triangle mod
    2) as a 32-bit fraction, with its bits reversed: the XOR of the reversed columns 1, 11, 101, 1111, ...
    (each the one before XOR itself shifted by one) of the bits set in i."""
    y = np.uint64(0)
    w = np.uint64(1)
    while i:
        if i & np.uint64(1):
            y ^= w
        i >>= np.uint64(1)
        w = (w ^ (w << np.uint64(1))) & MASK
    return y


TO_UNIT = np.float32(1.0 / (1 << 24))


@compiled(allocates=True, examples=lambda: [(1, 0, 1, 0, 1, np.zeros(1, np.int64), 0, 1, np.empty((2, 1), np.float32))])
def fill(seed, p0, spp, first, per, columns, use, bits, out):
    """out (2 * pairs, len(columns) * per) float32: pairs of stratified numbers for the batch's samples
    `columns` (spp samples of each pixel from pixel p0 on, stored pixel by pixel, the pixel's samples
    first, first + 1, ... of its sequence), `per` of them for each (column j's k-th at j * per + k, the
    point (sample index x per + k) of the pixel's sequence), the pair
    r being use + r (one use of numbers, and the pairs after it). Every index is below 2^bits.

    The shuffled index keeps its low `bits` bits: the first 2^m indices (m <= bits) shuffle to an aligned
    block of 2^m Sobol points whichever the high bits, and Sobol points are linear in the index's bits,
    so the high bits only XOR a constant into the point, which the Owen scramble after it absorbs (a
    nested uniform scramble of x XOR c is one of x). The Sobol loop then runs over `bits` bits, not 32."""
    pairs = out.shape[0] // 2
    s = _mix(np.uint64(seed) & MASK)
    low = (np.uint64(1) << np.uint64(bits)) - np.uint64(1)
    # per pair: the index's shuffle and the two coordinates' scrambles, hashed once per pixel (a batch holds
    # a pixel's samples one after another)
    seeds = np.empty((pairs, 3), np.uint64)
    base = -spp - 1                       # the first column of the pixel whose seeds are in `seeds`
    for j in range(columns.shape[0]):
        sample = columns[j] - base
        if sample < 0 or sample >= spp:
            pixel = columns[j] // spp
            base = pixel * spp
            sample = columns[j] - base
            pixel_seed = _combine(s, np.uint64(p0 + pixel) & MASK)
            for r in range(pairs):
                h = _combine(pixel_seed, np.uint64(use + r) & MASK)
                seeds[r, 0], seeds[r, 1], seeds[r, 2] = h, _combine(h, np.uint64(1)), _combine(h, np.uint64(2))
        for k in range(per):
            index = (first + sample) * per + k
            at = j * per + k
            for r in range(pairs):
                shuffled = _owen(np.uint64(index) & MASK, seeds[r, 0]) & low
                # the first coordinate is the radical inverse, the reversed bits of the index, so its
                # scramble reverses them once, and the second is made reversed
                x = _reverse(_permute(shuffled, seeds[r, 1]))
                y = _reverse(_permute(_pascal_reversed(shuffled), seeds[r, 2]))
                out[2 * r, at] = np.float32(x >> 8) * TO_UNIT
                out[2 * r + 1, at] = np.float32(y >> 8) * TO_UNIT


class PixelSampler:
    """The numbers of one batch of camera samples, stored pixel by pixel (spp samples from pixel p0 on).

    pairs(use, columns, count, per) gives stratified numbers for the batch's samples `columns`; random
    draws what no pixel's samples share (it is the batch's own generator, so a sampler stands in for one
    wherever numbers are drawn as rng.random).
    """

    def __init__(self, seed, p0, spp, rng, first=0, total=None):
        self.seed, self.p0, self.spp, self.rng = int(seed) & 0xFFFFFFFF, int(p0), int(spp), rng
        # the samples are first.. of each pixel's sequence, of `total` the render takes (a progressive
        # render's passes continue one sequence, so that all of a pixel's samples are stratified together)
        self.first = int(first)
        self.total = int(total) if total is not None else self.first + self.spp

    def random(self, shape, dtype=np.float64):
        return self.rng.random(shape, dtype=dtype)

    def pairs(self, use, columns, count, per=1):
        """(count, len(columns) * per) float32 numbers of the uses use, use + 1, ... (two dimensions each),
        for the batch's samples `columns`; with per > 1, `per` points of the pixel's sequence for each
        sample (column j's k-th at j * per + k), so that all of a pixel's are stratified together."""
        columns = np.ascontiguousarray(columns, np.int64)
        out = np.empty((2 * ((count + 1) // 2), len(columns) * per), np.float32)
        bits = max(1, int(self.total * per - 1).bit_length())
        fill(self.seed, self.p0, self.spp, self.first, int(per), columns, int(use), bits, out)
        return out[:count]
