"""Lights aiming their photons where they are seen (core/aiming.py): unbiased whatever they learned."""

import numpy as np
import pytest

from photon_engine.core import PointLight, SpotLight, SunLight
from photon_engine.core.photons import aiming
from photon_engine.core.lights.point import Point
from photon_engine.core.lights.spot import Spot
from photon_engine.core.lights.sun import Sun
from photon_engine.core.lights.world import World
from photon_engine.core.rays import sampling

N = 400_000


def _through_sphere(ph, center, radius):
    """Power (3,) of the photons whose ray passes through the sphere ahead of its origin."""
    return _through(ph, center, radius)[0]


def _through(ph, center, radius):
    """(power (3,) through the sphere, its standard error (3,)): the photons are independent, and each adds
    its power or nothing."""
    o = ph.origins.astype(np.float64) - center[:, None]
    d = ph.directions.astype(np.float64)
    along = (o * d).sum(axis=0)
    miss2 = (o * o).sum(axis=0) - along ** 2
    ahead = (along < 0) | ((o * o).sum(axis=0) < radius ** 2)
    power = np.where((miss2 < radius ** 2) & ahead, ph.power.astype(np.float64), 0.0)
    n = power.shape[1]
    return power.sum(axis=1), np.sqrt(n * power.var(axis=1))


LIGHTS = {
    "sun": lambda: Sun(SunLight("Sun", np.array([0.3, 0.1, -1.0]), np.full(3, 2.0), np.radians(5))),
    "sharp sun": lambda: Sun(SunLight("Sun", np.array([-0.2, 0.4, -1.0]), np.full(3, 2.0), 0.0)),
    "world": lambda: World(np.array([0.5, 0.4, 0.3])),
    "point": lambda: Point(PointLight("P", np.array([0.0, 0.0, 2.0]), np.full(3, 10.0))),
    "sphere light": lambda: Point(PointLight("P", np.array([0.0, 0.0, 2.0]), np.full(3, 10.0), 0.3)),
    "spot": lambda: Spot(SpotLight("S", np.array([0.0, 0.0, 2.0]), np.full(3, 10.0),
                                     np.array([0.2, 0.0, -1.0]), np.radians(70), 0.4)),
}


def _light(name):
    light = LIGHTS[name]()
    light.preprocess((np.zeros(3), 3.0))
    return light


def _learned(aim, share, seed):
    """A made-up learned distribution: random weights on a random `share` of the cells."""
    rng = np.random.default_rng(seed)
    p = rng.random(aim.cells) * (rng.random(aim.cells) < share)
    return aiming.Learned(p / p.sum())


# Spheres the photons are counted through: at the scene's middle, off to a side, and small and far out.
SPHERES = [(np.array([0.0, 0.0, 0.0]), 0.6), (np.array([1.2, -0.8, 0.3]), 0.5), (np.array([-1.5, 1.0, -1.2]), 0.3)]


@pytest.mark.parametrize("name", list(LIGHTS))
def test_aimed_photons_carry_the_light_power_through_every_region_whatever_was_learned(name):
    light = _light(name)
    aim = aiming.aim_for(light)
    assert aim is not None
    plain = light.emit(N, sampling.rng(3, 0, 0))
    whole = float(plain.power[0].astype(np.float64).sum())
    for share, seed in ((0.05, 1), (0.5, 2)):
        aimed = aim.emit(N, sampling.rng(4, 0, seed), _learned(aim, share, seed))
        assert np.all(np.isfinite(aimed.power)) and aimed.power.min() >= 0.0
        for center, radius in SPHERES:
            want, want_error = _through(plain, center, radius)
            got, got_error = _through(aimed, center, radius)
            if want[0] < 1e-4 * whole:
                assert got[0] < 1e-4 * whole, (name, center)   # nothing where the light sends nothing (a spot)
                continue
            # within 4 standard errors of the two estimates (a few percent where the learned cells cover the
            # sphere; where they miss it, a tenth of the photons reach it at ten times the power)
            bound = 4.0 * np.sqrt(want_error ** 2 + got_error ** 2)
            assert np.all(np.abs(got - want) <= bound), (name, center, got / want, bound / want)
            if want[0] > 0.01 * whole:
                assert np.all(bound < 0.6 * want)       # (the test can fail)


@pytest.mark.parametrize("name", list(LIGHTS))
def test_without_a_learned_distribution_an_aim_emits_as_the_light_does(name):
    light = _light(name)
    aim = aiming.aim_for(light)
    photons, cells = aim.emit(N, sampling.rng(5, 0, 0), ids=True)
    assert cells.min() >= 0 and cells.max() < aim.cells
    plain = light.emit(N, sampling.rng(6, 0, 0))
    np.testing.assert_allclose(photons.power.astype(np.float64).sum(axis=1),
                               plain.power.astype(np.float64).sum(axis=1), rtol=0.01)
    for center, radius in SPHERES:
        np.testing.assert_allclose(_through_sphere(photons, center, radius), _through_sphere(plain, center, radius),
                                   rtol=0.05)


def test_photons_from_learned_cells_go_where_those_cells_are():
    light = _light("sun")
    aim = aiming.aim_for(light)
    # all that was learned: one cell; nine tenths of the photons then start in it, the rest as the light
    p = np.zeros(aim.cells)
    p[aim.cells // 2 + aim.grid // 2] = 1.0
    photons, cells = aim.emit(N, sampling.rng(7, 0, 0), aiming.Learned(p), ids=True)
    share = np.mean(cells == aim.cells // 2 + aim.grid // 2)
    assert share == pytest.approx(1.0 - aiming.DEFENSIVE, abs=0.01)


def test_a_stretched_spot_and_lights_with_a_shape_of_their_own_are_not_aimed():
    stretched = Spot(SpotLight("S", np.array([0.0, 0.0, 2.0]), np.full(3, 10.0), np.array([0.0, 0.0, -1.0]),
                                 np.radians(40), 0.5, local_from_world=np.diag([2.0, 1.0, 1.0])))
    assert aiming.aim_for(stretched) is None
    wide = Sun(SunLight("Sun", np.array([0.0, 0.0, -1.0]), np.full(3, 2.0), np.radians(150)))
    assert aiming.aim_for(wide) is None
