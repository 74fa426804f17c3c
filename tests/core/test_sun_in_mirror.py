"""A sun with an angle is a disk in the sky: a mirror shows it at its radiance, E / (pi sin^2(angle / 2))."""

import numpy as np
import pytest

import noise
from photon_engine.core import SceneBuilder, Settings, SunLight, render
from test_full_image import top_view
from scenes import quad

REFLECTANCE = 0.9


def mirror_under_a_sun(tilt_degrees, angle_degrees, irradiance=3.0):
    """A horizontal mirror seen from straight above (orthographic), under a sun tilted from the zenith."""
    b = SceneBuilder()
    mirror = b.material("Mirror", diffuse=(0, 0, 0), specular=(REFLECTANCE,) * 3, roughness=0.0)
    v, f = quad(6.0)
    b.add_mesh("Mirror", v, f, material=mirror)
    tilt = np.radians(tilt_degrees)
    sun = SunLight("Sun", np.array([np.sin(tilt), 0.0, -np.cos(tilt)]), np.full(3, irradiance),
                   angle=np.radians(angle_degrees))
    return b.build(camera=top_view(width=16, height=16, view=4.0), lights=[sun], rebase=False)


@pytest.mark.parametrize("angle", [2.0, 10.0])
def test_a_mirror_facing_the_sun_shows_its_disk_at_its_radiance(angle):
    scene = mirror_under_a_sun(0.0, angle)
    outs = [render(scene, Settings(samples=16, global_photons=1000, caustic_photons=0, seed=seed)) for seed in (1, 2)]
    radiance = 3.0 / (np.pi * np.sin(np.radians(angle) / 2) ** 2)
    # Russian roulette keeps a reflected path with probability 0.9 at weight 1: each sample sees the disk's
    # radiance or nothing. Per 4 x 4 block and in the mean 0.9 L, within the noise of two seeds.
    speculars = [out.passes["Specular"][..., :3] for out in outs]
    noise.assert_agree(speculars, noise.exact(np.full(speculars[0].shape, REFLECTANCE * radiance), 4), 4,
                       what="the sun's disk in the mirror")
    for out, specular in zip(outs, speculars):
        assert specular.max() <= radiance * (1 + 1e-4)
        assert np.all(out.passes["Emission"][..., :3] == 0.0)     # the camera does not see the sun directly


def test_a_mirror_shows_no_sun_outside_its_disk():
    # the reflected rays go straight up; the sun's disk, 10 degrees across, is 20 degrees away
    out = render(mirror_under_a_sun(20.0, 10.0), Settings(samples=2, global_photons=1000, caustic_photons=0))
    assert np.all(out.passes["Specular"][..., :3] == 0.0)
