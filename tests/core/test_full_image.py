"""The full image against closed forms: caustics off a mirror and through glass, energy, the sum of passes."""

from dataclasses import replace

import numpy as np
import pytest

from photon_engine.core import Camera, PointLight, SceneBuilder, Settings, SunLight, render
from photon_engine.core.rendering import film
from photon_engine.core.rays.camera import look_at, orthographic
import noise
from scenes import block_means, floor_points, quad

ALBEDO = 0.5
SEEDS = (1, 2)
BLOCK = 4


def renders(scene, settings):
    """The passes of renders of `scene` with each of SEEDS."""
    return [render(scene, replace(settings, seed=seed)).passes for seed in SEEDS]


def blocks_within(mask):
    """The BLOCK x BLOCK blocks wholly inside a mask of pixels."""
    return block_means(mask[..., None].astype(float), BLOCK)[..., 0] == 1.0


def box(lo, hi):
    """Vertices and outward-wound triangles of an axis-aligned box."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array([(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0),
                  (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)], float)
    f = np.array([(0, 2, 1), (0, 3, 2), (4, 5, 6), (4, 6, 7), (0, 1, 5), (0, 5, 4),
                  (1, 2, 6), (1, 6, 5), (2, 3, 7), (2, 7, 6), (3, 0, 4), (3, 4, 7)])
    return v, f


def top_view(width=64, height=64, view=8.0, height_above=10.0):
    to_world = look_at((0.0, 0.0, height_above), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))
    return Camera(to_world, orthographic(view, width, height), width, height, orthographic=True)


def test_a_flat_mirror_adds_the_light_of_its_mirror_image():
    # a floor z = 0 and a vertical mirror at x = 2 (facing -x); the lamp at x = 0.5
    b = SceneBuilder()
    floor = b.material("Floor", diffuse=(ALBEDO,) * 3)
    reflectance = 0.9
    mirror = b.material("Mirror", diffuse=(0, 0, 0), specular=(reflectance,) * 3, roughness=0.0)
    v, f = quad(6.0)
    b.add_mesh("Floor", v, f, material=floor)
    mv = np.array([(2.0, -6.0, 0.0), (2.0, 6.0, 0.0), (2.0, 6.0, 4.0), (2.0, -6.0, 4.0)])
    b.add_mesh("Mirror", mv, np.array([(0, 1, 2), (0, 2, 3)]), material=mirror)
    lamp = np.array([0.5, 0.0, 1.5])
    power = 200.0
    scene = b.build(camera=top_view(), lights=[PointLight("Lamp", lamp, np.full(3, power))], rebase=False)
    passes = renders(scene, Settings(samples=4, filter_width=0.0, caustic_photons=400_000, caustic_gather=200,
                                     global_photons=10_000))
    points = floor_points()
    intensity = power / (4 * np.pi)

    def irradiance(source):
        to = source - points
        r2 = (to ** 2).sum(-1)
        return intensity * (to[..., 2] / np.sqrt(r2)) / r2
    image = np.array([2 * 2.0 - lamp[0], lamp[1], lamp[2]])   # the lamp mirrored in x = 2
    expected = ALBEDO / np.pi * (irradiance(lamp) + reflectance * irradiance(image))
    # the floor in front of the mirror, away from the mirror's foot where the
    # caustic estimate's disk reaches past the floor's edge: per block and in the mean within the noise
    # (measured: the mean 0.09% +- 0.07% high, mean z^2 1.1)
    region = (points[..., 0] > -2.5) & (points[..., 0] < 1.6) & (np.abs(points[..., 1]) < 2.5)
    noise.assert_agree([(p["Direct"] + p["Caustics"])[..., 0] for p in passes], noise.exact(expected, BLOCK),
                       BLOCK, region=blocks_within(region), what="the floor's light")
    # the mirror's share is in the Caustics pass, not Direct
    for p in passes:
        np.testing.assert_allclose(p["Direct"][..., 0][region], (ALBEDO / np.pi * irradiance(lamp))[region],
                                   rtol=1e-3)


def test_light_through_a_glass_slab_is_the_fresnel_transmission():
    # a sun straight down through a slab of glass (IOR 1.5) onto a floor; all the
    # floor's light under the slab comes through the glass: a caustic
    b = SceneBuilder()
    floor = b.material("Floor", diffuse=(ALBEDO,) * 3)
    glass = b.material("Glass", diffuse=(0, 0, 0), transmission=(1, 1, 1), ior=1.5, roughness=0.0)
    v, f = quad(6.0)
    b.add_mesh("Floor", v, f, material=floor)
    v, f = box((-3.0, -3.0, 1.0), (3.0, 3.0, 1.3))
    b.add_mesh("Slab", v, f, material=glass)
    strength = 2.0
    sun = SunLight("Sun", np.array([0.0, 0.0, -1.0]), np.full(3, strength))
    # the camera looks down from under the slab, so it sees the floor itself
    scene = b.build(camera=top_view(height_above=0.6), lights=[sun], rebase=False)
    settings = Settings(samples=4, filter_width=0.0, caustic_photons=400_000, caustic_gather=200,
                        global_photons=10_000)
    passes = renders(scene, settings)
    points = floor_points()
    inside = (np.abs(points[..., 0]) < 2.0) & (np.abs(points[..., 1]) < 2.0)
    under = blocks_within(inside)
    # each interface transmits 1 - F, F = ((n - 1) / (n + 1))^2; summing the
    # light that reflects back and forth inside: T = (1 - F)^2 / (1 - F^2)
    fresnel = (0.5 / 2.5) ** 2
    transmitted = (1 - fresnel) ** 2 / (1 - fresnel ** 2)
    expected = ALBEDO / np.pi * strength * transmitted
    for p in passes:
        assert np.all(p["Direct"][inside] == 0.0)   # the slab shadows the floor from the sun itself
    flat = np.full(points.shape[:2], expected)
    noise.assert_agree([p["Caustics"] for p in passes], noise.exact(flat, BLOCK), BLOCK, region=under,
                       what="the caustic under the slab")

    # Seen from above through the slab, the floor's light comes back through the
    # glass (attenuated by T again): the Specular pass. The floor's light there
    # also holds what the slab reflects back down (R = 1 - T of it, again and
    # again): its radiance is the caustic's / (1 - albedo R).
    scene = b.build(camera=top_view(), lights=[sun], rebase=False)
    passes = renders(scene, settings)
    for p in passes:
        assert np.all(p["Caustics"][inside] == 0.0)
    floor_light = expected / (1 - ALBEDO * (1 - transmitted))
    noise.assert_agree([p["Specular"] for p in passes], noise.exact(flat * floor_light / expected * transmitted,
                       BLOCK), BLOCK, region=under, what="the floor seen through the slab")


def closed_box(wall_albedo, camera):
    b = SceneBuilder()
    m = b.material("Walls", diffuse=(wall_albedo,) * 3)
    v, f = box((-1, -1, 0), (1, 1, 2))
    b.add_mesh("Box", v, f[:, ::-1], material=m)   # facing inwards
    return b.build(camera=camera, lights=[PointLight("Lamp", np.array([0.2, 0.1, 1.2]), np.full(3, 50.0))])


@pytest.mark.slow
def test_a_closed_scene_never_brightens_when_its_albedo_is_lowered():
    from photon_engine.core.rays.camera import perspective
    camera = Camera(look_at((0, -0.9, 1.0), (0, 1, 1.0)), perspective(np.radians(80), 48, 48), 48, 48)
    means = []
    for albedo in (0.8, 0.6, 0.4, 0.2):
        out = render(closed_box(albedo, camera), Settings(samples=8, final_gather_rays=8, global_photons=50_000))
        for name, image in out.passes.items():
            assert np.all(np.isfinite(image)), name
            if name in film.LIGHT_TERMS:
                assert image.min() >= 0.0, name
        means.append({name: float(out.passes[name].mean()) for name in ("Indirect", "Combined")})
    # (Direct scales with the albedo by construction; the photon-map terms are what could go wrong.)
    for brighter, darker in zip(means, means[1:]):
        assert darker["Combined"] < brighter["Combined"]
        assert darker["Indirect"] < brighter["Indirect"]
