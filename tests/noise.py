"""Judging a render against a reference by the noise both carry, measured from renders with different seeds.

Each engine renders a scene two or more times with different seeds. Per block of pixels:
- the mean over its seeds' renders (of the grey value, the mean of R, G and B: the channels' noise is
  almost perfectly correlated, so the grey value's variance is about the mean of theirs);
- the variance of that mean. The pixels' own spread from seed to seed gives its shape (a block of P
  pixels holds P estimates of the pixel variance, where the seeds alone give n - 1 per block); pixels
  that are not independent (a photon map spreads each photon over a gather radius, a pixel filter
  spreads each sample over its neighbours) make a block's mean vary more than P independent pixels
  would, by a factor measured from how the blocks' means themselves spread from seed to seed, averaged
  over all blocks (at least 1), and give fewer independent estimates of the variance by the same factor.
The difference of two engines' block means over the square root of the sum of their variances follows
Student's t; taken to the standard normal number of the same odds it is a z-score, standard normal where
the engines agree. A claim is judged in standard errors:
- no block beyond the |z| that pure noise exceeds anywhere in the image with odds of 1 in 1,000;
- the mean of z^2 over the blocks within 4 of its own standard errors (sqrt(2 / blocks)) of 1: a bias
  too small for any one block to show, spread over many, shows here;
- the mean of a region within 4 standard errors, its variance the larger of the blocks' (summed as
  independent) and the seeds' spread of the region's mean (which holds what moves a whole image at
  once, such as the number of photons a window lets through).
"""

from dataclasses import dataclass

import numpy as np
from scipy import stats

from scenes import block_means

# Odds that noise alone fails a judgement, per test: 1 in 1,000 for the blocks' worst z.
FALSE_ALARM = 1e-3
MEAN_Z = 4.0        # standard errors allowed on a region's mean and on the blocks' mean z^2
EXACT = 1e-4        # relative: the least standard error of a block, the float arithmetic's own spread


@dataclass
class Blocks:
    """One engine's renders of a scene, per block: the mean over seeds and the variance of that mean."""
    mean: np.ndarray            # (H, W) block means of the grey value, averaged over the seeds
    variance: np.ndarray        # (H, W) variance of `mean`
    seed_means: np.ndarray      # (n, H, W) each seed's block means
    correlation: float          # measured factor by which a block's variance exceeds P independent pixels'
    degrees: np.ndarray         # (H, W) degrees of freedom of each block's variance, at most (n - 1) P

    @property
    def seeds(self):
        return len(self.seed_means)

    def region_mean(self, region):
        """(mean, variance of it) over the blocks of boolean mask `region`."""
        count = int(region.sum())
        from_blocks = self.variance[region].sum() / count ** 2
        per_seed = self.seed_means[:, region].mean(axis=1)
        from_seeds = per_seed.var(ddof=1) / self.seeds if self.seeds > 1 else 0.0
        return float(self.mean[region].mean()), float(max(from_blocks, from_seeds))


def grey(image):
    image = np.asarray(image, np.float64)
    return image[..., :3].mean(axis=-1) if image.ndim == 3 else image


def blocks(renders, size):
    """Blocks of `renders`, a list of two or more (h, w[, c]) images of one scene with different seeds."""
    x = np.stack([grey(r) for r in renders])
    n = len(x)
    if n < 2:
        raise ValueError("the noise is measured from two or more renders with different seeds")
    seed_means = np.stack([block_means(r[..., None], size)[..., 0] for r in x])
    pixel_variance = ((x - x.mean(axis=0)) ** 2).sum(axis=0) / (n - 1)
    independent = block_means(pixel_variance[..., None], size)[..., 0] / (size * size)  # one seed's block mean
    spread = seed_means.var(axis=0, ddof=1)
    noisy = independent > 0
    # Each block's ratio weighs the same (a sum would be decided by the few brightest blocks); below 1 a
    # ratio is taken for the chance spread of n - 1 degrees of freedom per block, not for pixels that
    # vary against each other, which nothing in either renderer makes them do.
    correlation = max(1.0, float(np.mean(spread[noisy] / independent[noisy]))) if noisy.any() else 1.0
    # Satterthwaite's degrees of freedom of a block's summed pixel variances: P (n - 1) where the pixels vary
    # alike, fewer where a few of them carry most of the block's variance (a shadow's edge, a highlight).
    # E[s^4] = sigma^4 (1 + 2 / (n - 1)) for an estimate s^2 of n - 1 degrees of freedom.
    squares = block_means(pixel_variance[..., None] ** 2, size)[..., 0] * (size * size) / (1.0 + 2.0 / (n - 1))
    sums = independent * size ** 4
    degrees = (n - 1) * np.minimum(sums ** 2 / np.maximum(squares, 1e-300), size * size) / correlation
    return Blocks(seed_means.mean(axis=0), correlation * independent / n, seed_means, correlation, degrees)


def exact(image, size):
    """Blocks of a noiseless reference (a closed form evaluated per pixel)."""
    mean = block_means(grey(image)[..., None], size)[..., 0]
    return Blocks(mean, np.zeros_like(mean), mean[None], 1.0, np.full(mean.shape, np.inf))


def worst_z_allowed(count):
    """The |z| that `count` standard normal numbers all stay below with odds 1 - FALSE_ALARM."""
    return float(stats.norm.isf(0.5 * FALSE_ALARM / max(count, 1)))


def z_scores(a, b):
    """Per block, the difference of a's and b's means in standard errors, as the standard normal number of the
    same odds: each variance is estimated from a limited number of pixels (fewer in effect where they are
    correlated), so the raw ratio follows Student's t with the Welch-Satterthwaite degrees of freedom."""
    # Where neither has noise (a sunlit floor without shadows), two renderers' float32 arithmetic still
    # differ: by up to EXACT of the value, taken as a standard error.
    floor = (EXACT * np.maximum(np.abs(a.mean), np.abs(b.mean))) ** 2 + 1e-30
    total = a.variance + b.variance + floor
    t = (a.mean - b.mean) / np.sqrt(total)
    with np.errstate(invalid="ignore", divide="ignore"):
        degrees = np.nan_to_num(total ** 2 / (a.variance ** 2 / a.degrees + b.variance ** 2 / b.degrees), nan=1.0)
    return np.sign(t) * stats.norm.isf(stats.t.sf(np.abs(t), np.maximum(degrees, 1.0)))


@dataclass
class Judgement:
    """Two engines' blocks compared, over the blocks of `region`."""
    ours: Blocks
    theirs: Blocks
    region: np.ndarray
    z: np.ndarray               # per block

    @property
    def blocks(self):
        return int(self.region.sum())

    @property
    def worst(self):
        return float(np.abs(self.z[self.region]).max())

    @property
    def mean_z2(self):
        return float(np.mean(self.z[self.region] ** 2))

    def means(self):
        """(our mean, their mean, z of the difference) over the region."""
        m1, v1 = self.ours.region_mean(self.region)
        m2, v2 = self.theirs.region_mean(self.region)
        return m1, m2, (m1 - m2) / np.sqrt(v1 + v2 + (EXACT * max(abs(m1), abs(m2))) ** 2 + 1e-30)

    def __str__(self):
        m1, m2, zm = self.means()
        return (f"{self.blocks} blocks: worst |z| {self.worst:.2f} (noise allows {worst_z_allowed(self.blocks):.2f}), "
                f"mean z^2 {self.mean_z2:.2f} (allowed {1 + MEAN_Z * np.sqrt(2 / self.blocks):.2f}); means "
                f"{m1:.5g} against {m2:.5g} ({m1 / m2 - 1:+.2%} = {zm:+.1f} standard errors); pixel correlation "
                f"{self.ours.correlation:.2f} and {self.theirs.correlation:.2f}")

    def failures(self, blocks=True, mean=True):
        """What noise does not explain, as sentences; empty where the engines agree."""
        out = []
        if blocks and self.worst >= worst_z_allowed(self.blocks):
            out.append("a block's difference is beyond the noise")
        if blocks and self.mean_z2 >= 1.0 + MEAN_Z * np.sqrt(2.0 / self.blocks):
            out.append("the blocks' z^2 averages above what noise gives")
        if mean and abs(self.means()[2]) >= MEAN_Z:
            out.append("the means differ by more than the noise allows")
        return out


def judge(ours, theirs, size, region=None, lit=1e-3):
    """Compare lists of renders (two or more seeds each) per size x size block; `theirs` may also be the
    Blocks of exact(). `region` (a boolean mask of blocks) defaults to the blocks where either engine's
    mean exceeds `lit`."""
    a = blocks(ours, size)
    b = theirs if isinstance(theirs, Blocks) else blocks(theirs, size)
    z = z_scores(a, b)
    if region is None:
        region = (a.mean > lit) | (b.mean > lit)
    return Judgement(a, b, np.asarray(region, bool), z)


def assert_agree(ours, theirs, size, region=None, lit=1e-3, what="", min_blocks=16, blocks=True, mean=True):
    """judge(), and fail naming what noise does not explain. Returns the Judgement."""
    j = judge(ours, theirs, size, region, lit)
    assert j.blocks >= min_blocks, f"{what}: {j.blocks} blocks to judge by, fewer than {min_blocks}"
    failures = j.failures(blocks=blocks, mean=mean)
    print(f"{what}: {j}")       # the measured figures, in pytest's report of a passing test with -rP
    assert not failures, f"{what}: {'; '.join(failures)}: {j}"
    return j
