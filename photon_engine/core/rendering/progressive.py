"""Progressive rendering: photon passes and camera passes in turn, converging to the exact answer.

A render of one pass is the classic method: photons are traced once and
their maps read with estimates of k photons. Its error stops falling with
more photons per map where the estimate's blur is what is left (a caustic's
hotspot and edges, the irradiance grid's cells). A progressive render instead
makes passes, each with a fresh set of photons (its own random numbers) and
another `samples` camera samples per pixel (continuing each pixel's stratified
sequence), and reads pass i's maps with a gathering radius shrunk as Knaus and
Zwicker (2011, "Progressive photon mapping: a probabilistic approach") give:

    r_i^2 = r_0^2 prod_{j=1..i} (j + alpha) / (j + 1),   0 < alpha < 1.

Each pass is an independent estimate whose bias is proportional to r_i^2 and
whose variance to 1 / r_i^2; the image is the mean of the passes. The mean's
bias falls as N^(alpha - 1) over N passes and its variance as N^(-alpha),
so every photon-map term (the caustics, the irradiance that final gathering
reads, the Photon Map pass) converges to the exact value as passes grow.
Where the bias is proportional to r^2 (a smooth peak blurred), alpha = 2/3
balances the two: the mean squared error then falls as N^(-2/3) where the
maps' error dominates, and as N^(-1) where the camera's noise does. Both maps
take it. (A bias first order in r, as a disk reaching past a surface's edge
would give, would want 1/2; the precomputed irradiance divides its estimates
by the part of their disk on their surface, irradiance.disk_share, and
places each pass's bins after the first by the previous pass's photons, which
takes away most of the bias of estimates of few photons in late passes.)

Our estimates take the k nearest photons, with the maximum radius as a cap;
with a pass's photon count fixed, a k-nearest estimate's radius squared is
proportional to k, so the schedule shrinks k (global_gather, caustic_gather)
and the cap by the same factor. (The estimate is unbiased at any k for a
uniform density: its radius is the (k+1)-th photon's, photon_map.py.) Each
pass also moves the precomputed irradiance's grid by a random share of a
cell, so that its cells' edges average out.

Every pass after the first has settings.pass_index set: it picks that pass's
random streams (photons, camera, grid), and which of each pixel's samples
its camera samples are. Photon passes do not depend on the camera, so they
are kept in the map cache by key like the maps of a single pass.
"""

import math
import time
from dataclasses import replace

from ..scene.records import SettingsError

# Knaus and Zwicker's alpha: the share of the radius squared each pass keeps, in the limit. Their 2/3 balances a
# bias proportional to r^2 against the variance. Measured on the Cornell box (50k photons and 32 samples a pass,
# against Cycles at 32,768 samples): relative RMSE 0.0161 after 16 passes and 0.0089 after 64, against 0.0168 and
# 0.0099 at 1/2.
ALPHA = 2.0 / 3.0

# A render until a time limit makes at most this many passes (each pixel's sample sequence is laid out
# for that many passes' samples).
MAX_PASSES = 4096


def shrink(pass_index, alpha=ALPHA):
    """r_i^2 / r_0^2 for pass i (0-based): prod_{j=1..i} (j + alpha) / (j + 1)."""
    ratio = 1.0
    for j in range(1, int(pass_index) + 1):
        ratio *= (j + alpha) / (j + 1.0)
    return ratio


def pass_settings(settings, pass_index, radius):
    """The settings pass `pass_index` renders with: the first pass's with its photon estimates narrowed
    (the k of each map's estimates, and the largest radius, from `radius`, the first pass's), and its own
    random numbers."""
    if pass_index == 0:
        return settings
    ratio = shrink(pass_index)
    return replace(settings, global_gather=max(1, round(settings.global_gather * ratio)),
                   caustic_gather=max(1, round(settings.caustic_gather * ratio)),
                   max_radius=radius * math.sqrt(ratio), pass_index=pass_index)


class Plan:
    """How many passes a render makes: `passes` of them, or as many as `time_limit` seconds allow,
    whichever ends first. A pass starts only when one as long as the longest so far would end within
    the limit (the first always runs)."""

    def __init__(self, settings, started=None):
        self.started = time.perf_counter() if started is None else started
        self.limit = float(settings.time_limit)
        self.warning = None
        passes = int(settings.passes)
        if passes == 0 and self.limit <= 0.0:
            self.warning = ("passes is 0 (until the time limit) but there is no time limit: rendering one "
                            "pass; set time_limit, or a number of passes")
            passes = 1
        elif passes == 1 and self.limit > 0.0:
            self.warning = (f"time_limit = {self.limit:g} s does nothing with one pass (the first pass always "
                            "renders whole); set passes to 0 (until the time limit) or more than 1")
        self.passes = passes if passes > 0 else MAX_PASSES
        self.done = 0
        self.pass_seconds = []
        self._shown = 0.0

    def elapsed(self):
        return time.perf_counter() - self.started

    def more(self):
        """Whether to start another pass."""
        if self.done >= self.passes:
            return False
        if self.done == 0 or self.limit <= 0.0:
            return True
        longest = max(self.pass_seconds)
        return self.elapsed() + longest <= self.limit

    def finished(self, seconds):
        self.done += 1
        self.pass_seconds.append(seconds)

    def fraction(self, within):
        """Progress of the whole render, given the share `within` of the current pass done: the larger of
        the passes' share and the time limit's (the render ends at whichever comes first), never less than
        it said before."""
        share = (self.done + within) / self.passes if self.passes < MAX_PASSES else 0.0
        if self.limit > 0.0:
            share = max(share, self.elapsed() / self.limit)
        self._shown = max(self._shown, min(1.0, share))
        return self._shown

    def status(self):
        """"Pass 3 / 8" (or "Pass 3" when the time limit decides), with the time so far."""
        count = f"Pass {self.done + 1}" + (f" / {self.passes}" if self.passes < MAX_PASSES else "")
        return f"{count}, {self.elapsed():.1f} s"


# Each pixel's sample sequence holds at most this many points (passes x samples x gather rays).
MAX_SEQUENCE = 1 << 32


def check(settings):
    """Raise SettingsError for progressive settings that cannot render."""
    if settings.passes > MAX_PASSES:
        raise SettingsError(f"passes = {settings.passes} is more than {MAX_PASSES:,}: give a time limit, or "
                            f"more samples per pass")
    points = (settings.passes or MAX_PASSES) * settings.samples * max(1, settings.final_gather_rays)
    if points > MAX_SEQUENCE:
        raise SettingsError(f"{settings.passes or MAX_PASSES:,} passes of {settings.samples:,} samples with "
                            f"{settings.final_gather_rays:,} gather rays each are more than a pixel's sample "
                            f"sequence holds ({MAX_SEQUENCE:,} points): use fewer passes, samples or gather rays")
    return settings
