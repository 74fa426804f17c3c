"""The judge the accuracy tests use (tests/noise.py), on images whose noise and bias are known."""

import numpy as np
import pytest

import noise


def renders(rng, mean, n, sigma=0.1, blur=0, shape=(64, 64)):
    """n renders of a constant image `mean` with Gaussian pixel noise, correlated over 2 blur + 1 pixels."""
    out = []
    for _ in range(n):
        e = rng.normal(0.0, sigma, shape + (3,)) + rng.normal(0.0, sigma, shape + (1,))
        for axis in (0, 1):
            e = sum(np.roll(e, k, axis=axis) for k in range(-blur, blur + 1)) / np.sqrt(2 * blur + 1)
        out.append(mean + e)
    return out


@pytest.mark.parametrize("blur", [0, 2])
def test_renders_of_one_image_agree_and_their_variance_is_the_noise(blur):
    rng = np.random.default_rng(1)
    failures = 0
    for trial in range(40):
        j = noise.judge(renders(rng, 1.0, 2, blur=blur), renders(rng, 1.0, 3, blur=blur), size=8)
        failures += bool(j.failures())
    assert failures <= 1          # 1 in 1,000 per judgement, and a little for the mean's few seeds
    # The measured correlation. A box blur 5 pixels wide correlates pixels d apart by (5 - |d|) / 5, so along
    # one axis an 8-pixel row's sum varies as sum over d of (8 - |d|)(5 - |d|) / 5 = 32 pixels' worth, 4 times
    # 8 independent pixels': 16 times over an 8 x 8 block.
    j = noise.judge(renders(rng, 1.0, 4, blur=blur), renders(rng, 1.0, 4, blur=blur), size=8)
    expected = 1.0 if blur == 0 else 16.0
    assert j.ours.correlation == pytest.approx(expected, rel=0.3)


def test_a_bias_of_a_few_standard_errors_fails():
    rng = np.random.default_rng(2)
    # one block's standard error is 0.1 * sqrt(2) / 8 / sqrt(2 seeds) ~ 0.0125 per engine, the whole image's
    # 64 blocks' ~ 0.0016 each: a 3% bias is about 13 standard errors of the means' difference
    j = noise.judge(renders(rng, 1.03, 2), renders(rng, 1.0, 2), size=8)
    assert "the means differ by more than the noise allows" in j.failures()
    assert "the blocks' z^2 averages above what noise gives" in j.failures()


def test_one_block_moved_fails_though_the_mean_holds():
    rng = np.random.default_rng(3)
    ours = renders(rng, 1.0, 2)
    for image in ours:       # a feature moved by 8 pixels: two blocks off, the same total
        image[:8, :8] += 0.2
        image[8:16, :8] -= 0.2
    j = noise.judge(ours, renders(rng, 1.0, 2), size=8)
    assert "a block's difference is beyond the noise" in j.failures()
    assert abs(j.means()[2]) < noise.MEAN_Z


def test_one_seed_is_not_a_measure_of_noise():
    with pytest.raises(ValueError, match="two or more"):
        noise.blocks([np.zeros((8, 8, 3))], 4)


def test_against_an_exact_image_only_our_noise_counts():
    rng = np.random.default_rng(4)
    exact = noise.exact(np.ones((64, 64, 3)), 8)
    assert not noise.judge(renders(rng, 1.0, 2), exact, 8).failures()
    assert "the means differ by more than the noise allows" in noise.judge(renders(rng, 1.01, 2), exact, 8).failures()
