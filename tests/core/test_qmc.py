"""The camera's stratified numbers (qmc): uniform, stratified within a pixel, independent across pixels and
uses, and a function of the seed, the pixel, the sample and the use alone."""

import numpy as np
import pytest

from photon_engine.core.rays import qmc


def numbers(seed, pixels, indices, use, pairs=1):
    """The numbers of sample indices[j] of pixel pixels[j] (through a sampler whose spp exceeds them)."""
    spp = 1 << max(1, int(np.max(indices)).bit_length())
    columns = np.asarray(pixels, np.int64) * spp + np.asarray(indices, np.int64)
    return qmc.PixelSampler(seed, 0, spp, None).pairs(use, columns, 2 * pairs)


@pytest.mark.parametrize("m", [4, 6, 8])
def test_a_pixels_first_power_of_two_samples_are_a_net(m):
    """Every elementary rectangle 2^-a x 2^-b with a + b = m holds one of the first 2^m points: the
    (0, m, 2)-net that Owen scrambling keeps."""
    n = 1 << m
    for pixel, use in ((0, 0), (12345, 7), (99, (3 << 24) | 5)):
        u = numbers(4, np.full(n, pixel), np.arange(n), use).astype(np.float64)
        for a in range(m + 1):
            cells = np.floor(u[0] * (1 << a)).astype(np.int64) * (1 << (m - a)) + \
                np.floor(u[1] * (1 << (m - a))).astype(np.int64)
            assert len(np.unique(cells)) == n, (pixel, use, a)


def test_numbers_are_uniform_and_independent_across_pixels_and_uses():
    pixels = np.arange(200_000)
    index = pixels % 37
    u = numbers(1, pixels, index, 3, pairs=2).astype(np.float64)
    assert u.min() >= 0.0 and u.max() < 1.0
    for row in u:
        # each decile within 4 standard deviations of a tenth
        counts = np.bincount(np.floor(row * 10).astype(int), minlength=10)
        assert np.all(np.abs(counts - len(row) / 10) < 4 * np.sqrt(len(row) * 0.09))
    other = numbers(1, pixels, index, 4).astype(np.float64)
    limit = 4 / np.sqrt(len(pixels))
    for a, b in ((u[0], u[1]), (u[0], u[2]), (u[1], u[3]), (u[0], other[0]), (u[1], other[1])):
        assert abs(np.corrcoef(a, b)[0, 1]) < limit
    # neighbouring pixels' same samples are not alike either
    assert abs(np.corrcoef(u[0][:-1], u[0][1:])[0, 1]) < limit


def test_a_smooth_integral_is_unbiased_and_far_less_noisy_than_with_independent_numbers():
    """The estimate of the integral of exp(x + y) over the unit square (closed form (e - 1)^2) from 64
    samples per pixel: its mean over pixels is right, and its spread is a small share of independent
    numbers' (which is sqrt(var / 64))."""
    pixels, spp = 4000, 64
    u = numbers(2, np.repeat(np.arange(pixels), spp), np.tile(np.arange(spp), pixels), 11).astype(np.float64)
    f = np.exp(u[0] + u[1]).reshape(pixels, spp).mean(axis=1)
    exact = (np.e - 1.0) ** 2
    random_sigma = np.sqrt((((np.e ** 2 - 1.0) / 2.0) ** 2 - exact ** 2) / spp)
    assert abs(f.mean() - exact) < 4 * f.std() / np.sqrt(pixels)
    assert f.std() < 0.05 * random_sigma


def test_the_same_sample_gets_the_same_numbers_in_any_batch():
    rng = np.random.default_rng(0)
    spp = 16
    whole = qmc.PixelSampler(9, 100, spp, rng).pairs(5, np.arange(8 * spp), 3)
    # the same samples reached from a batch that starts two pixels later, in another order
    columns = np.arange(2 * spp, 8 * spp)[::-1]
    part = qmc.PixelSampler(9, 102, spp, rng).pairs(5, columns - 2 * spp, 3)
    np.testing.assert_array_equal(part, whole[:, columns])
    assert qmc.PixelSampler(10, 100, spp, rng).pairs(5, np.arange(spp), 2).tolist() != whole[:2, :spp].tolist()


def test_several_numbers_per_sample_are_one_stratified_sequence_of_the_pixel():
    """per = 4 gather rays of each of a pixel's 16 samples: all 64 form one net."""
    spp, per = 16, 4
    u = qmc.PixelSampler(3, 0, spp, None).pairs(2, np.arange(spp), 2, per=per).astype(np.float64)
    assert u.shape == (2, spp * per)
    cells = np.floor(u[0] * 8).astype(int) * 8 + np.floor(u[1] * 8).astype(int)
    assert len(np.unique(cells)) == spp * per
