"""The world's image: its table's directions and densities, and the light it brings, against quadratures
of the pixels themselves."""

import numpy as np
import pytest

import noise

from photon_engine.core import Camera, Environment, SceneBuilder, Settings, render, validate
from photon_engine.core.lights import environment
from photon_engine.core.rays.camera import look_at, orthographic, perspective
from photon_engine.core.lights.world import World
from photon_engine.core.scene.textures import Textures
from scenes import quad

H, W = 32, 64


def sky(sun=(24, 40), sun_value=400.0, base=0.25):
    """An equirectangular image: a blue-white gradient, a sun of 2 x 2 pixels, a red patch low down."""
    v = (np.arange(H) + 0.5) / H
    img = np.empty((H, W, 3), np.float32)
    img[...] = (base * (0.6 + 0.4 * v))[:, None, None] * np.array([0.7, 0.85, 1.0])
    img[4:8, 10:20] = (0.8, 0.1, 0.05)
    j, i = sun
    img[j:j + 2, i:i + 2] = sun_value
    return img


def world_of(img, strength=(1.0, 1.0, 1.0), frame=np.eye(3), interpolation="CLOSEST"):
    tex = Textures.build([("sky", img, interpolation, "REPEAT")])
    light = World(np.zeros(3), Environment(0, np.asarray(strength, float), np.asarray(frame, float)), tex)
    light.preprocess((np.zeros(3), 1.0))
    return light


def pixel_directions(h, w):
    """Unit directions (h, w, 3) of the pixel centres by Cycles' layout, written out here: the image's centre
    column looks along +X, u grows towards -Y, the top row looks up +Z."""
    u = (np.arange(w) + 0.5) / w
    v = (np.arange(h) + 0.5) / h
    phi = np.pi - 2.0 * np.pi * u
    theta = np.pi * (1.0 - v)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    return np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)


def upward_cosine_integrals(h, w):
    """(h,) the integral of max(cos theta, 0) over one pixel of each row: (2 pi / w) (z1^2 - z0^2) / 2."""
    z = np.cos(np.pi * (1.0 - np.arange(h + 1) / h))
    z = np.maximum(z, 0.0)
    return (2.0 * np.pi / w) * 0.5 * (z[1:] ** 2 - z[:-1] ** 2)


def test_the_radiance_is_the_pixel_in_cycles_layout_turned_by_the_frame():
    img = sky()
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])     # world -> image: 90 degrees about Z
    light = world_of(img, strength=(2.0, 1.0, 0.5), frame=turn)
    d = pixel_directions(H, W).reshape(-1, 3)
    got = light.radiance_from(turn.T @ d.T)          # the world's directions that the frame takes to d
    want = img.reshape(-1, 3).T * np.array([[2.0], [1.0], [0.5]])
    np.testing.assert_allclose(got, want, rtol=1e-5)


def test_drawn_directions_have_the_density_the_table_gives_and_estimate_the_integral():
    light = world_of(sky(), interpolation="LINEAR")
    n = 400_000
    rng = np.random.default_rng(3)
    d, pdf = np.empty((3, n)), np.empty(n)
    environment.draw_many(light.row, light.tables, rng.random((2, n)), d, pdf)
    np.testing.assert_allclose(np.linalg.norm(d, axis=0), 1.0, atol=1e-9)
    again = np.empty(n)
    environment.density_of(light.row, light.tables, d, again)
    np.testing.assert_allclose(again, pdf, rtol=1e-6)
    # the density integrates to one over the sphere: a midpoint rule over (u, v), 3 x 3 points a pixel,
    # d omega = 2 pi^2 sin theta du dv
    q = pixel_directions(3 * H, 3 * W).reshape(-1, 3).T
    dens = np.empty(q.shape[1])
    environment.density_of(light.row, light.tables, q, dens)
    sin_theta = np.sqrt(np.maximum(0.0, 1.0 - q[2] ** 2))
    assert (dens * sin_theta).sum() * 2.0 * np.pi ** 2 / q.shape[1] == pytest.approx(1.0, abs=1e-9)
    # L / pdf estimates the radiance's integral over the sphere, which the pixels give in closed form
    estimate = (light.radiance_from(d) / pdf).mean(axis=1)
    want = environment.integral(sky(), np.ones(3))
    np.testing.assert_allclose(estimate, want, rtol=0.01)
    # most directions go to the sun, which brings most of the light
    sun = (d * pixel_directions(H, W)[24, 41][:, None]).sum(axis=0) > np.cos(np.radians(12.0))
    assert sun.mean() > 0.5


def floor_scene(img, strength=1.0, albedo=0.5, interpolation="CLOSEST", frame=np.eye(3)):
    b = SceneBuilder()
    m = b.material("floor", diffuse=(albedo,) * 3)
    v, f = quad(0.5)
    b.add_mesh("Floor", v, f, material=m)
    image = b.texture("sky", img, interpolation, "REPEAT")
    camera = Camera(look_at((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)), orthographic(0.5, 8, 8), 8, 8,
                    orthographic=True)
    return b.build(camera=camera, rebase=False, environment=Environment(image, np.full(3, strength), frame))


def test_a_floor_under_the_image_receives_the_irradiance_its_pixels_give():
    """Direct light on a small floor: albedo / pi x the sum over the upper pixels of L x their cosine
    integral (exact for Closest pixels), through the mixture of the table and the cosine."""
    img = sky()
    want = 0.5 / np.pi * np.einsum("hwc,h->c", img, upward_cosine_integrals(H, W))
    out = render(floor_scene(img), Settings(samples=256, global_photons=20_000, caustic_photons=0,
                                            final_gather_rays=1))
    direct = out.passes["Direct"].reshape(-1, 3).mean(axis=0)
    np.testing.assert_allclose(direct, want, rtol=0.01)
    # and turned by the frame: the sun set below the horizon leaves the sky alone
    down = np.diag([1.0, -1.0, -1.0])          # about X: up and down swap
    lit = render(floor_scene(img, frame=down), Settings(samples=64, global_photons=20_000, caustic_photons=0,
                                                        final_gather_rays=1))
    flipped = img[::-1]
    want = 0.5 / np.pi * np.einsum("hwc,h->c", flipped, upward_cosine_integrals(H, W))
    np.testing.assert_allclose(lit.passes["Direct"].reshape(-1, 3).mean(axis=0), want, rtol=0.02)


def test_photons_from_the_image_carry_its_light_into_the_photon_map():
    """The Photon Map pass of an open floor reads albedo / pi x its irradiance: the photons drawn from the
    image's table carry the right power."""
    img = sky()
    want = 0.5 / np.pi * np.einsum("hwc,h->c", img, upward_cosine_integrals(H, W))
    scene = floor_scene(img)
    views = [render(scene, Settings(samples=4, global_photons=200_000, caustic_photons=0, final_gather_rays=0,
                                    global_gather=200, max_radius=0.2, seed=seed)).passes["Photon Map"]
             for seed in (1, 2)]
    # per 2 x 2 block and in the mean, within the noise of two seeds
    exact = noise.exact(np.broadcast_to(want, views[0].shape[:2] + (3,)), 2)
    noise.assert_agree(views, exact, 2, what="the Photon Map pass")


def test_the_camera_sees_the_image_where_it_sees_nothing_else():
    img = sky()
    b = SceneBuilder()
    image = b.texture("sky", img, "CLOSEST", "REPEAT")
    # looking along +X at the horizon, up is +Z
    camera = Camera(look_at((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), up=(0.0, 0.0, 1.0)),
                    perspective(np.radians(30.0), 16, 16), 16, 16)
    scene = b.build(camera=camera, rebase=False, environment=Environment(image, np.ones(3)))
    out = render(scene, Settings(samples=1, global_photons=1000, caustic_photons=0, filter_width=0.01))
    seen = out.passes["Emission"]
    # the centre of the view looks along +X: the image's centre column, at the horizon's rows
    centre = seen[7:9, 7:9].reshape(-1, 3).mean(axis=0)
    np.testing.assert_allclose(centre, img[15:17, 31:33].reshape(-1, 3).mean(axis=0), rtol=1e-4)
    assert np.all(np.isfinite(seen))


def test_a_broken_image_is_named_and_the_render_goes_on():
    img = sky()
    img[0, 0] = np.nan
    img[1, 1] = -3.0
    scene, warnings = validate(floor_scene(img))
    assert any("not finite" in w for w in warnings) and any("negative radiance" in w for w in warnings)
    assert np.all(np.isfinite(scene.textures.texels)) and scene.textures.texels.max() == pytest.approx(400.0)
    _, warnings = validate(floor_scene(sky(), strength=-1.0))
    assert any("strength" in w for w in warnings)
    out = render(floor_scene(img), Settings(samples=4, global_photons=5000, caustic_photons=0))
    assert all(np.all(np.isfinite(p)) for p in out.passes.values())
