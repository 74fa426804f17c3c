"""Lights aim their global photons where they matter (importance.py), learned from a few pilot photons.

Before the first photon pass, each light traces a few check photons as it
would without aiming (a sixty-fourth of its pilot): one whose photons land
nearly all where they are seen (a lamp in a closed room seen whole) is not
aimed, and when every light's land so, the global map keeps every photon
that lands (and a first look of a few camera paths is all the importance
the render needs: rendering.seen.where_seen). Each other light that can aim emits
PILOT_PHOTONS photons as it would without aiming (fewer each when there are
more than PILOT_LIGHTS).
Each pilot photon's emission cell goes with it (its id through
shading.photon_bounce), and every pilot photon stored where the importance
says the map is read earns its cell a share of the photons the grid cell it
landed in should hold (_credit: as (R E^2)^(1/3), R the camera paths' reads
there, E the irradiance the pilot finds). Blurred over the neighbouring
cells, those earnings are what the light then emits by:

- a sun or the world (lights at infinity) by cells of beam position and
  direction: a photon's direction falls in one of a few direction bins (one:
  the sun's cone), and its path crosses the plane through the scene's centre
  square to the bin's middle direction in one of GRID x GRID cells. A window
  is such a cell, and the photons travel in through it;
- a point or spot light by cells of direction (equal areas on the sphere).

Each photon is drawn from the mixture of the light's own emission (a share
DEFENSIVE of them) and the learned cells, and carries its radiance x cos /
(count x the mixture's density): unbiased, with every direction and position
the light sends photons along still drawn with some probability. Lights whose
photons the pilot never saw stored anywhere seen emit as before.

The photon count is shared among the lights by the flux the pilot found them
to send to what is seen (at least SHARE_FLOOR of their share by power), not by
their whole power: a street lamp behind a building gets few photons. Any
fixed split is unbiased; this one puts the photons where they are read.
Area lights and emissive surfaces are not aimed (they lie where they are
seen, as a rule).
"""

from dataclasses import dataclass

import numpy as np

from ..rays import sampling
from .importance import spread
from .tracing import GLOBAL, MAX_PHOTON_BOUNCES, trace
from ..lights.emission import Photons

PILOT_PHOTONS = 1 << 16        # per light, for up to PILOT_LIGHTS lights; beyond, shared among them
PILOT_LIGHTS = 4
MIN_PILOT_PHOTONS = 1 << 12
# Before its pilot, a light traces a share 1 / CHECK_SHARE of its photons as a check (MIN_CHECK at least),
# from a stream of their own; when at least SEEN_ENOUGH of those that land land where they are seen, the
# light is not aimed and has no pilot. When that holds for every light, the global map stores every photon
# that lands, untested: the test costs 0.2 us a landing (in the furnace), and leaves out three in forty
# photons at most, whose kd-tree would take 0.35 us a photon. The shares seen lie far from the line: 1.0 in
# the Cornell boxes and the furnace, 0.23 and 0.12 for the window room's sun and sky, with 1,024 check
# photons as with 4,096 (which took 0.016 s in the furnace, against 0.005 s).
CHECK_SHARE = 64
MIN_CHECK = 256
SEEN_ENOUGH = 0.9
DEFENSIVE = 0.1
GRID = 64                      # a sun's beam: cells across
WORLD_GRID = 16                # the world's beams: cells across each direction bin's plane
# The world's direction bins: bands of equal height in z, slices of phi. A window is a cell's part in each
# bin, and the pilot finds a few photons through it in all: with 6 x 12 bins, many bins had none, and the
# world's photons through those came in by the defensive share alone, at ten times a plain photon's power.
# In the window room (the core scene at 128 x 128, 64 passes of 50k photons at 8 samples, seeds 1 to 8)
# two seeds of eight had passes that came out far too bright (seed 1: its passes 36 and 37 twice as bright,
# by one world photon of 130 times the median power stored on the room's walls), and the errors at 64
# passes averaged 0.071 (the worst 0.138); with 3 x 6 they average 0.059 (the worst 0.070), with 2 x 4 0.080
# (seeds 1 to 4).
WORLD_BANDS, WORLD_SLICES = 3, 6
POINT_BANDS, POINT_SLICES = 32, 64  # a point or spot light's direction cells
BLUR = 1                       # cells the learned flux is spread over on each side (a box)
SHARE_FLOOR = 0.02             # the least share of its photons by power a light keeps


def _luminance(power):
    return power @ np.array([0.2126, 0.7152, 0.0722], np.float64)


def _blur(grid):
    """A box blur of BLUR cells on each side over the last two axes of grid (..., a, b), zero outside."""
    return spread(grid, BLUR, (-1, -2), np.add)


def _bands(directions, bands, slices):
    """(n,) cell of each unit direction (3, n) in `bands` bands of equal height in z x `slices` of phi."""
    z = np.clip(directions[2], -1.0, 1.0)
    i = np.minimum(((1.0 - z) * 0.5 * bands).astype(np.int64), bands - 1)
    phi = np.mod(np.arctan2(directions[1], directions[0]), 2.0 * np.pi)
    j = np.minimum((phi * slices / (2.0 * np.pi)).astype(np.int64), slices - 1)
    return i * slices + j


def _in_band(cell, u, bands, slices):
    """Uniform unit directions (3, n) within band cells `cell` (n,) from numbers u (2, n)."""
    i, j = cell // slices, cell % slices
    z = 1.0 - 2.0 * (i + u[0]) / bands
    phi = 2.0 * np.pi * (j + u[1]) / slices
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z])


def _middles(bands, slices):
    """(3, bands x slices) unit middle directions of the band cells."""
    cell = np.arange(bands * slices)
    return _in_band(cell, np.full((2, len(cell)), 0.5), bands, slices)


@dataclass
class Learned:
    """Cell probabilities (cells,) (they sum to 1), or None where the pilot found nothing."""

    p: np.ndarray


def _learn(acc):
    """The learned cell probabilities from the pilot's flux per cell (..., a, b), or None if it is all 0."""
    blurred = _blur(acc)
    total = blurred.sum()
    if not total > 0.0:
        return None
    return Learned((blurred / total).ravel())


def _pick(p, u):
    cdf = np.cumsum(p)
    return np.minimum(np.searchsorted(cdf, u * cdf[-1], side="right"), len(p) - 1)


class SkyAim:
    """A sun's or the world's photons by direction bin and cell of the plane across the bin's middle."""

    def __init__(self, light):
        self.light = light
        center, radius = light.scene_sphere
        self.center = np.asarray(center, np.float64)
        self.radius = float(radius)
        cone = light.travel_cone
        if cone is not None:
            axis = cone.axis.astype(np.float64)
            self.bands = None
            self.axes = axis / np.linalg.norm(axis)
            self.grid = GRID
            self.solid = np.array([cone.solid_angle])
            cos_min = np.array([cone.cos_max])
        else:
            self.bands = (WORLD_BANDS, WORLD_SLICES)
            self.axes = _middles(*self.bands)
            self.grid = WORLD_GRID
            k = self.axes.shape[1]
            self.solid = np.full(k, 4.0 * np.pi / k)
            # the widest angle between a bin's middle and its directions, from points along its edges
            edge = np.linspace(0.0, 1.0, 9)
            u = np.concatenate([np.stack([edge, np.zeros(9)]), np.stack([edge, np.ones(9)]),
                                np.stack([np.zeros(9), edge]), np.stack([np.ones(9), edge])], axis=1)
            cos_min = np.array([(_in_band(np.full(u.shape[1], c), u, *self.bands) * self.axes[:, c:c + 1]).sum(axis=0).min()
                                for c in range(k)])
        self.axes = self.axes.reshape(3, -1)
        self.t, self.b = sampling.orthonormal_basis(self.axes)
        # half the side of each bin's square: the scene sphere's shadow along any direction of the bin
        self.half = self.radius / cos_min * (1.0 + 1e-6)
        self.learned = None

    @staticmethod
    def suits(light):
        """Whether a light can be aimed this way: one at infinity, from every direction (the world) or from a cone
        narrower than 120 degrees (a sun)."""
        return light.at_infinity and (light.travel_cone is None or light.travel_cone.cos_max >= 0.5)

    @property
    def cells(self):
        return self.axes.shape[1] * self.grid * self.grid

    def _bin(self, d):
        return np.zeros(d.shape[1], np.int64) if self.bands is None else _bands(d, *self.bands)

    def _cell(self, k, x):
        """(cell (n,), inside (n,)) of points x (3, n) on the planes of their bins k (n,)."""
        rel = x - self.center[:, None]
        side = 2.0 * self.half[k]
        s = (rel * self.t[:, k]).sum(axis=0) / side + 0.5
        r = (rel * self.b[:, k]).sum(axis=0) / side + 0.5
        inside = (s >= 0.0) & (s < 1.0) & (r >= 0.0) & (r < 1.0)
        i = np.clip((s * self.grid).astype(np.int64), 0, self.grid - 1)
        j = np.clip((r * self.grid).astype(np.int64), 0, self.grid - 1)
        return (k * self.grid + i) * self.grid + j, inside

    def emit(self, n, rng, learned=None, ids=False):
        """n photons, from the learned cells (Learned) in the mixture, or as the light emits without one;
        with ids, also each photon's cell (n,) int32."""
        eps = 1.0 if learned is None else DEFENSIVE
        own = rng.random(n) < eps
        d = np.empty((3, n))
        x = np.empty((3, n))
        # the light's own photons: a direction, then a point on the disk the scene casts across it
        a = np.flatnonzero(own)
        da = self.light.pilot_directions(len(a), rng)
        d[:, a] = da
        if len(a):
            xy = sampling.uniform_disk(rng.random(len(a)), rng.random(len(a))) * self.radius
            t, b = sampling.orthonormal_basis(da)
            x[:, a] = self.center[:, None] + xy[0] * t + xy[1] * b
        # the learned photons: a cell, a direction in its bin, a point in it
        c = np.flatnonzero(~own)
        if len(c):
            cell = _pick(learned.p, rng.random(len(c)))
            k, rest = cell // (self.grid * self.grid), cell % (self.grid * self.grid)
            i, j = rest // self.grid, rest % self.grid
            if self.bands is None:
                d[:, c] = self.light.pilot_directions(len(c), rng)
            else:
                d[:, c] = _in_band(k, rng.random((2, len(c))), *self.bands)
            s = (i + rng.random(len(c))) / self.grid - 0.5
            r = (j + rng.random(len(c))) / self.grid - 0.5
            x[:, c] = self.center[:, None] + 2.0 * self.half[k] * (s * self.t[:, k] + r * self.b[:, k])
        # every photon's point on its bin's plane through the centre, along its direction
        k = self._bin(d)
        axis = self.axes[:, k]
        cos = (d * axis).sum(axis=0)
        rel = x - self.center[:, None]
        x_plane = x - ((rel * axis).sum(axis=0) / cos) * d
        cell, inside = self._cell(k, x_plane)
        # the mixture's density per steradian and unit area of the bin's plane
        rel = x_plane - self.center[:, None]
        across = rel - (rel * d).sum(axis=0) * d
        in_disk = (across * across).sum(axis=0) <= self.radius ** 2 * (1.0 + 1e-9)
        density = eps * self.light.direction_density(d) * np.where(in_disk, cos / (np.pi * self.radius ** 2), 0.0)
        if learned is not None:
            area = (2.0 * self.half[k] / self.grid) ** 2
            density = density + (1.0 - eps) * np.where(inside, learned.p[cell], 0.0) / (self.solid[k] * area)
        radiance = self.light.radiance_along(d)
        with np.errstate(divide="ignore", invalid="ignore"):
            power = np.where(density > 0.0, radiance * cos / (n * density), 0.0)
        back = (rel * d).sum(axis=0) + 1.01 * self.radius
        photons = Photons(np.array(x_plane - back * d, np.float32), np.array(d, np.float32),
                          np.array(power, np.float32))
        return (photons, cell.astype(np.int32)) if ids else photons

    def acc_shape(self):
        return (self.axes.shape[1], self.grid, self.grid)


class PointAim:
    """A point or spot light's photons by cells of direction."""

    def __init__(self, light):
        self.light = light
        self.bands = (POINT_BANDS, POINT_SLICES)
        self.learned = None

    @staticmethod
    def suits(light):
        """A small light whose photons leave in directions it can be aimed by (a point light, or a spot whose
        cone is round)."""
        return light.aimed_by_direction

    @property
    def cells(self):
        return self.bands[0] * self.bands[1]

    def acc_shape(self):
        return self.bands

    def emit(self, n, rng, learned=None, ids=False):
        light = self.light
        eps = 1.0 if learned is None else DEFENSIVE
        own = rng.random(n) < eps
        d = np.empty((3, n))
        a = np.flatnonzero(own)
        d[:, a] = light.pilot_directions(len(a), rng)
        c = np.flatnonzero(~own)
        if len(c):
            d[:, c] = _in_band(_pick(learned.p, rng.random(len(c))), rng.random((2, len(c))), *self.bands)
        cell = _bands(d, *self.bands)
        profile = light.profile(d)
        density = eps * light.direction_density(d)
        if learned is not None:
            density = density + (1.0 - eps) * learned.p[cell] * (self.cells / (4.0 * np.pi))
        intensity = light.intensity.astype(np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            weight = np.where(density > 0.0, profile / (n * density), 0.0)
        origins, factor = light.photon_origins(d, rng)
        photons = Photons(np.array(origins, np.float32), np.array(d, np.float32),
                          np.array(intensity * (weight * factor), np.float32))
        return (photons, cell.astype(np.int32)) if ids else photons


def aim_for(light):
    if SkyAim.suits(light):
        return SkyAim(light)
    if PointAim.suits(light):
        return PointAim(light)
    return None


# A photon landing where the importance has no mark is stored with this probability, its power divided by
# it: a place the camera paths missed still reads right in expectation, at a small cost in photons. (The
# render's gather rays land where the camera paths' did not now and then, on a sunlit ground seen through
# a window among others, and there the kept photons' larger power is noise: in the window room's
# benchmark ladder at 16 passes 1/16 gave a relative RMSE of 0.063, 1/4 0.052, keeping all 0.049.)
STORE_ELSEWHERE = 1.0 / 4.0


@dataclass
class Focus:
    """What the photon passes take from the importance: where to store (`importance`), how each light aims
    (`aims`, per light: SkyAim, PointAim or None), how the global map's photons are shared among the lights
    (`weights`), and what the check and pilot photons found (`seen_flux` per light; `pilot_photons`, how
    many of them were traced)."""

    importance: object
    aims: list
    weights: list
    seen_flux: list
    pilot_photons: int = 0
    global_everywhere: bool = False     # the pilot found the global map's photons landing nearly all where seen

    def storing(self, caustic=False):
        """store(points, normals, rng) -> (k,) factor for the photons landing there: 1 where the maps are
        read, 1 / STORE_ELSEWHERE for those kept elsewhere by roulette, 0 for the rest; None where every
        photon is stored (the global map's, when global_everywhere)."""
        if self.global_everywhere and not caustic:
            return None
        importance = self.importance

        def store(points, normals, rng):
            seen = importance.test(points, normals, caustic)
            kept = ~seen & (rng.random(len(seen)) < STORE_ELSEWHERE)
            return np.where(seen, 1.0, np.where(kept, 1.0 / STORE_ELSEWHERE, 0.0)).astype(np.float32)
        return store

    def describe(self):
        aimed = sum(1 for a in self.aims if a is not None and a.learned is not None)
        return (f"aiming: {self.pilot_photons:,} check and pilot photons; {aimed} of {len(self.aims)} light(s) "
                "aim at what is seen" + ("; they land where seen nearly all, and the global map keeps every "
                                         "photon" if self.global_everywhere else ""))


def _credit(importance, points, flux):
    """(n,) what each pilot photon stored at points (3, n) with luminous power flux (n,) earns its emission
    cell: a share of the photons its grid cell should have.

    Estimates of k photons err least over the image, for a given number of photons, where the photons'
    density goes as (R E^2)^(1/3), R the density of reads (the camera paths' landings) and E the
    irradiance: an estimate's bias goes as E times its area (k / density) squared, and is met R times.
    A cell's photons, as the pilot's stored power there gives E, are that share; each of the pilot's
    photons in it earns a part of it by its power (an equal part where the light's photons carry equal
    powers).
    """
    cells = importance.cells_of(points)
    inside = cells >= 0
    out = np.zeros(len(flux))
    if not np.any(inside):
        return out
    key, index = np.unique(cells[inside], return_inverse=True)
    power = np.bincount(index, weights=flux[inside])
    reads = importance.reads.ravel()[key].astype(np.float64) if importance.reads is not None else np.ones(len(key))
    want = np.cbrt(reads * power * power)
    with np.errstate(divide="ignore", invalid="ignore"):
        out[inside] = np.where(power > 0.0, want / power, 0.0)[index] * flux[inside]
    return out


def check_count(lights):
    """Check photons per light: a share 1 / CHECK_SHARE of its pilot, MIN_CHECK at least."""
    return max(MIN_CHECK, _pilot_count(lights) // CHECK_SHARE)


def _pilot_count(lights):
    return int(max(MIN_PILOT_PHOTONS, PILOT_PHOTONS * min(1.0, PILOT_LIGHTS / max(len(lights), 1))))


@dataclass
class Check:
    """Where a few photons of each light land as it emits them, aimed nowhere: per light, the landings'
    points and normals (3, k) and luminous powers (k,); `photons`, how many were traced in all."""

    points: list
    normals: list
    flux: list
    photons: int

    def verdicts(self, importance):
        """Per light (whether at least SEEN_ENOUGH of its landings lie where `importance` says the global map
        is read, the luminous flux landing there)."""
        out = []
        for points, normals, flux in zip(self.points, self.normals, self.flux):
            seen = importance.test(points, normals)
            out.append((int(np.count_nonzero(seen)) >= SEEN_ENOUGH * len(seen), float(flux[seen].sum())))
        return out

    def everywhere(self, importance):
        """Whether every light's check photons land where seen nearly all."""
        return all(lands for lands, _ in self.verdicts(importance))


def check(scene, geometry, lights, settings):
    """The Check of a render: check_count photons of each light, from a stream of their own. Where they land
    does not depend on the importance (only what is stored does), so that one check serves any marks."""
    n = check_count(lights)
    points, normals, flux = [], [], []
    for index, light in enumerate(lights):
        rng = sampling.rng(settings.seed, sampling.STREAM_CHECK, index)
        photons = light.emit(n, rng)
        stored, _, _ = trace(GLOBAL, scene, geometry, MAX_PHOTON_BOUNCES, photons.origins, photons.directions,
                             photons.power, rng)
        points.append(stored[0])
        normals.append(stored[3])
        flux.append(_luminance(stored[1].T.astype(np.float64)))
    return Check(points, normals, flux, n * len(lights))


def focus(scene, geometry, lights, settings, importance, checked=None):
    """The Focus of a render: a few check photons of every light (`checked`, a Check, when traced already),
    then the pilot photons of those worth aiming, traced once, teach the aims and the split."""
    power = np.array([float(np.mean(light.power())) for light in lights])
    if settings.global_photons <= 0:
        # only the caustic map: stored where seen, aimed as always at what can focus light
        return Focus(importance, [None] * len(lights), list(power), [0.0] * len(lights), 0)
    count = _pilot_count(lights)
    where = lambda points, normals, rng: importance.test(points, normals).astype(np.float32)
    if checked is None:
        checked = check(scene, geometry, lights, settings)
    verdicts = checked.verdicts(importance)
    aims, seen_flux, pilot = [], [], checked.photons
    for index, light in enumerate(lights):
        aim = aim_for(light)
        # A light whose photons land where seen nearly all (a lamp in a closed room) would gain little from
        # aiming, and is not aimed: its check tells, and gives its seen flux for the split.
        lands_seen, flux = verdicts[index]
        if aim is None or lands_seen:
            aims.append(None)
            seen_flux.append(flux)
            continue
        rng = sampling.rng(settings.seed, sampling.STREAM_PILOT, index)
        photons, cells = aim.emit(count, rng, ids=True)
        stored, _, _ = trace(GLOBAL, scene, geometry, MAX_PHOTON_BOUNCES, photons.origins, photons.directions,
                             photons.power, rng, where=where, ids=cells)
        flux = _luminance(stored[1].T.astype(np.float64))
        pilot += count
        seen_flux.append(float(flux.sum()))
        acc = np.bincount(stored[5], weights=_credit(importance, stored[0], flux), minlength=aim.cells)
        aim.learned = _learn(acc[:aim.cells].reshape(aim.acc_shape()))
        aims.append(aim)
    seen = np.array(seen_flux)
    if seen.sum() > 0.0 and power.sum() > 0.0:
        weights = seen + SHARE_FLOOR * power * (seen.sum() / power.sum())
    else:
        weights = power
    everywhere = all(lands for lands, _ in verdicts)
    return Focus(importance, aims, list(weights), seen_flux, pilot, global_everywhere=everywhere)
