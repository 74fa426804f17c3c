"""Participating media against closed forms: Beer-Lambert transmittance through an absorbing slab, single
scattering from a lamp and from the sun against numerical integrals, and a furnace filled with a medium."""

import numpy as np
import pytest
from scipy import integrate

from photon_engine.core import Camera, PointLight, SceneBuilder, Settings, SunLight, render
from photon_engine.core.lights.build import build_lights
from photon_engine.core.maps.maps import Maps
from photon_engine.core.media import transport
from photon_engine.core.media.crossings import MediaScene
from photon_engine.core.rays.camera import look_at, orthographic
from photon_engine.core.rays.geometry import Geometry
from photon_engine.core.rendering.context import Context
from photon_engine.core.rendering.volume import CameraMedia
from photon_engine.core.scene.records import validate

from scenes import box_mesh, icosphere, quad


def _camera(eye=(0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0), size=2.0, pixels=8):
    return Camera(look_at(eye, target, up=(0.0, 1.0, 0.0)), orthographic(size, pixels, pixels), pixels, pixels,
                  orthographic=True)


def test_an_absorbing_slab_lets_through_exp_minus_sigma_a_times_its_thickness():
    sigma_a = np.array([0.5, 1.0, 2.0])
    b = SceneBuilder()
    m = b.medium("Smoked glass", (0.0, 0.0, 0.0), sigma_a)
    v, f = box_mesh((4.0, 4.0, 1.0), (0.0, 0.0, -0.5))
    b.add_medium_boundary("Slab", v, f, m)
    scene = b.build(camera=_camera(), world=(1.0, 1.0, 1.0), rebase=False)
    out = render(scene, Settings(samples=4, global_photons=1000, caustic_photons=0))
    seen = out.passes["Combined"][..., :3].reshape(-1, 3)
    np.testing.assert_allclose(seen, np.broadcast_to(np.exp(-sigma_a), seen.shape), rtol=5e-3)
    # the world is seen through the slab: the Emission pass; nothing scatters
    np.testing.assert_array_equal(out.passes["Volume Direct"], 0.0)


def _single_scattering_setup(light, medium, box=None, pixels=4):
    """A scene of nothing but a medium (a boundary box, or the world's) and one light, as the camera pass's
    media see it: (CameraMedia, Context)."""
    b = SceneBuilder()
    m = b.medium("Fog", *medium)
    if box is None:
        b.world_medium(m)
    else:
        v, f = box_mesh(*box)
        b.add_medium_boundary("Fog box", v, f, m)
    scene, _ = validate(b.build(camera=_camera(pixels=pixels), lights=[light], rebase=False))
    geometry = Geometry(scene.positions, scene.triangles)
    lights = build_lights(scene, geometry)
    media = MediaScene(scene, geometry)
    ctx = Context(scene, geometry, lights, Maps(max_radius=1.0), Settings(), None)
    ctx.media = CameraMedia(media, np.zeros(3), ctx.maps, ctx.settings)
    return ctx


def _scattered_once(ctx, o, d, tmax, n):
    """The mean over n rays o, d (3,) to tmax of the light scattered once towards o, the distance's numbers
    stratified (the lamp's own numbers at random)."""
    media = ctx.media
    origins = np.repeat(np.asarray(o, np.float32)[:, None], n, axis=1)
    directions = np.repeat(np.asarray(d, np.float32)[:, None], n, axis=1)
    t = np.full(n, tmax, np.float64)
    masks = media.scene.masks_at(origins[:, :1]).repeat(n)
    crossings, _, _ = media.segments(origins, directions, t, masks)
    u = np.random.default_rng(3).random((5, 1, n)).astype(np.float32)
    u[3, 0] = (np.arange(n) + 0.5) / n
    found = media.single_scattering(ctx, crossings, origins, directions, t, masks, None, u)
    return found.astype(np.float64).mean(axis=1)


def _phase(g, cos):
    return (1.0 - g * g) / (4.0 * np.pi * (1.0 + g * g - 2.0 * g * cos) ** 1.5)


def test_single_scattering_from_a_lamp_matches_the_integral_along_the_ray():
    sigma_s, sigma_a, g = np.array([0.3, 0.5, 0.8]), np.array([0.2, 0.1, 0.05]), 0.4
    q = np.array([2.0, 1.0, 0.5])
    ctx = _single_scattering_setup(PointLight("Lamp", q, np.full(3, 100.0)), (sigma_s, sigma_a, (0, 0, 0), g))
    intensity = ctx.light_table.rows[0, 3:6]            # the lamp's intensity [W/sr] as the kernels have it
    o, d, tmax = np.zeros(3), np.array([1.0, 0.0, 0.0]), 6.0
    found = _scattered_once(ctx, o, d, tmax, 200_000)
    sigma_t = sigma_s + sigma_a
    for c in range(3):
        def integrand(t):
            x = o + t * d
            to = q - x
            r = np.linalg.norm(to)
            return (sigma_s[c] * np.exp(-sigma_t[c] * t) * _phase(g, to @ d / r) * intensity[c]
                    * np.exp(-sigma_t[c] * r) / r ** 2)
        expected, _ = integrate.quad(integrand, 0.0, tmax, points=[2.0], epsabs=0, epsrel=1e-10, limit=200)
        assert found[c] == pytest.approx(expected, rel=1e-4)


def test_single_scattering_from_the_sun_through_a_box_of_fog_matches_the_integral():
    """The sun's light crosses the box's side to the ray (a shadow ray through the boundary), and the
    distance is sampled by the extinction (the sun has no place)."""
    sigma_s, sigma_a, g = np.array([0.4, 0.4, 0.4]), np.array([0.1, 0.3, 0.6]), -0.3
    toward = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])
    sun = SunLight("Sun", -toward, np.full(3, 3.0), 0.0)   # (the way its light travels)
    size, place = (4.0, 4.0, 2.0), (0.0, 0.0, -1.0)          # the box [-2, 2] x [-2, 2] x [-1, 1]
    ctx = _single_scattering_setup(sun, (sigma_s, sigma_a, (0, 0, 0), g), box=(size, place))
    irradiance = ctx.light_table.rows[0, 4:7]            # the sun's li
    o, d = np.array([-3.0, 0.2, 0.1]), np.array([1.0, 0.0, 0.0])
    found = _scattered_once(ctx, o, d, 100.0, 200_000)
    sigma_t = sigma_s + sigma_a
    for c in range(3):
        def integrand(t):
            x = o + t * d
            # the way out of the box towards the sun: the nearest face ahead
            exits = [(2.0 - x[0]) / toward[0], (2.0 - x[1]) / toward[1], (1.0 - x[2]) / toward[2]]
            inside = t - 1.0
            return (sigma_s[c] * np.exp(-sigma_t[c] * inside) * _phase(g, toward @ d) * irradiance[c]
                    * np.exp(-sigma_t[c] * min(exits)))
        expected, _ = integrate.quad(integrand, 1.0, 5.0, epsabs=0, epsrel=1e-10, limit=200)
        assert found[c] == pytest.approx(expected, rel=1e-4)


def test_a_furnace_filled_with_a_scattering_medium_stays_at_emission_over_one_minus_albedo():
    """A closed sphere whose walls emit L_e and reflect diffusely with albedo rho, filled with a medium that
    scatters and does not absorb: the radiance everywhere inside is L_e / (1 - rho), with the medium as
    without it."""
    rho, emitted = 0.5, 1.0
    expected = emitted / (1.0 - rho)
    images = {}
    for sigma in (0.0, 1.5):
        b = SceneBuilder()
        wall = b.material("Wall", diffuse=(rho,) * 3, emission=(emitted,) * 3)
        v, f = icosphere(2.0, subdivisions=4)
        inward = f[:, ::-1]
        b.add_mesh("Furnace", v, inward, corner_normals=(-v / 2.0)[inward], material=wall)
        if sigma > 0.0:
            m = b.medium("Fog", (sigma,) * 3, (0.0,) * 3, anisotropy=0.3)
            b.world_medium(m)
        scene = b.build(camera=Camera(look_at((0.0, -0.5, 0.0), (0.0, 1.0, 0.0), up=(0.0, 0.0, 1.0)),
                                      orthographic(1.0, 16, 16), 16, 16, orthographic=True), rebase=False)
        out = render(scene, Settings(samples=16, global_photons=100_000, caustic_photons=0))
        images[sigma] = out.passes["Combined"][..., :3]
        if sigma > 0.0:
            # most of what the camera sees is the medium's light, once and many times scattered
            volume = out.passes["Volume Direct"].mean() + out.passes["Volume Indirect"].mean()
            assert volume > 0.5 * expected
            assert out.passes["Volume Direct"].mean() > 0.01 * expected
    for sigma, image in images.items():
        assert image.mean() == pytest.approx(expected, rel=0.03), sigma


def test_the_part_of_a_ray_inside_a_spots_cone_is_found_as_a_walk_along_it_finds_it():
    """Single scattering from a spot samples its distances within the spot's cone only: the span found for
    random rays against the points along each ray that lie inside the cone."""
    from photon_engine.core.lights import direct
    from photon_engine.core.rendering import volume
    row = np.zeros(direct.ROW)
    row[direct.R_POSITION:direct.R_POSITION + 3] = (0.3, -0.2, 2.0)
    turn = np.linalg.qr(np.random.default_rng(5).normal(size=(3, 3)))[0]
    row[direct.R_FRAME:direct.R_FRAME + 9] = turn.ravel()        # its axis: -(the frame's third row)
    rng = np.random.default_rng(1)
    walk = np.linspace(0.0, 30.0, 6001)
    for degrees in (10.0, 45.0, 120.0):
        row[direct.R_COS_HALF] = np.cos(np.radians(degrees) / 2)
        for _ in range(300):
            o = row[direct.R_POSITION:direct.R_POSITION + 3] + rng.normal(size=3) * 2.0
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
            lo, hi = volume._in_cone.py_func(row, *o, *d)
            v = o[None, :] + walk[:, None] * d - row[direct.R_POSITION:direct.R_POSITION + 3]
            inside = -(v @ turn[2]) > row[direct.R_COS_HALF] * np.linalg.norm(v, axis=1)
            if not inside.any():
                assert not hi - lo > 1e-2 or lo > 29.0
                continue
            step = walk[1]
            assert lo <= walk[inside].min() + step and lo >= walk[inside].min() - step
            assert hi >= walk[inside].max() - step
            if walk[inside].max() < walk[-1] - step:
                assert hi <= walk[inside].max() + step


def test_two_overlapping_objects_of_one_fog_material_add_up_where_they_overlap():
    """Each boundary holds its own medium: a ray through two overlapping boxes of one medium is dimmed by
    the sum of its lengths in each (the overlap twice), and leaving one box keeps it in the other."""
    b = SceneBuilder()
    m = b.medium("Cloud", (0.0, 0.0, 0.0), (0.3, 0.3, 0.3))
    for name, x in (("Puff A", -0.5), ("Puff B", 0.5)):
        v, f = box_mesh((2.0, 2.0, 2.0), (x, 0.0, -1.0))
        b.add_medium_boundary(name, v, f, m)
    scene, _ = validate(b.build(camera=_camera(), world=(1.0, 1.0, 1.0), rebase=False))
    media = MediaScene(scene, Geometry(scene.positions, scene.triangles))
    o, d = np.array([[-4.0], [0.1], [0.2]], np.float32), np.array([[1.0], [0.0], [0.0]], np.float32)
    crossings = media.crossings(o, d, np.array([10.0]))
    tr, after = np.empty((3, 1), np.float32), np.empty(1, np.int64)
    transport.transmit(media.tables, crossings, np.zeros(1, np.int64), np.array([10.0]), tr, after)
    # A spans x in [-1.5, 0.5], B [-0.5, 1.5]: 2 + 2 units of fog
    np.testing.assert_allclose(tr[:, 0], np.exp(-0.3 * 4.0), rtol=1e-5)
    assert after[0] == 0


def test_a_fog_box_the_size_of_its_room_renders_as_one_a_little_inside_it():
    """A boundary flush with the walls is not crossed where rays meet the walls: the room is lit as with the
    fog's faces a millimetre inside them."""
    means = []
    for inset in (0.0, 1e-3):
        b = SceneBuilder()
        wall = b.material("Wall", diffuse=(0.6,) * 3)
        # turned and moved off the axes, so that the two meshes' hits round apart
        v, f = box_mesh((4.0, 4.0, 3.0), (0.1234, 0.0567, 0.0), rotation_z=0.37)
        b.add_mesh("Room", v, f[:, ::-1], material=wall)          # seen from inside
        m = b.medium("Fog", (0.15,) * 3, (0.05,) * 3)
        v, f = box_mesh((4.0 - 2 * inset, 4.0 - 2 * inset, 3.0 - 2 * inset), (0.1234, 0.0567, inset),
                        rotation_z=0.37)
        b.add_medium_boundary("Fog", v, f[:, [1, 2, 0]], m)
        camera = Camera(look_at((0.0, -1.8, 1.5), (0.0, 1.0, 1.2), up=(0.0, 0.0, 1.0)),
                        orthographic(3.0, 16, 16), 16, 16, orthographic=True)
        scene = b.build(camera=camera, lights=[PointLight("Lamp", np.array([0.5, 0.5, 2.5]), np.full(3, 200.0))],
                        rebase=False)
        out = render(scene, Settings(samples=8, global_photons=50_000, caustic_photons=0))
        means.append(out.passes["Combined"][..., :3].mean())
        assert out.passes["Volume Direct"].mean() > 0.0
    assert means[0] == pytest.approx(means[1], rel=0.03)


def test_a_lamp_seen_through_an_absorbing_medium_is_dimmed_by_the_way_to_it():
    """A camera-visible area light 3 units away in a world medium that absorbs: it is seen at its radiance
    times exp(-sigma_a 3), not dimmed by the medium beyond it (the world behind it, seen through the endless
    medium, is black)."""
    from photon_engine.core import AreaLight
    sigma_a = np.array([0.1, 0.2, 0.4])
    b = SceneBuilder()
    m = b.medium("Haze", (0.0, 0.0, 0.0), sigma_a)
    b.world_medium(m)
    power = np.full(3, 50.0)
    lamp = AreaLight("Panel", np.array([0.0, 0.0, 2.0]), np.array([2.0, 0, 0]), np.array([0, 2.0, 0]),
                     np.array([0.0, 0.0, 1.0]), power, camera_visible=True)
    scene = b.build(camera=_camera(eye=(0.0, 0.0, 5.0), size=1.0), lights=[lamp], world=(1.0, 1.0, 1.0),
                    rebase=False)
    out = render(scene, Settings(samples=4, global_photons=1000, caustic_photons=0))
    radiance = power / (np.pi * 16.0)          # a Lambertian emitter of 4 x 4 units: P / (pi A)
    seen = out.passes["Emission"][..., :3].reshape(-1, 3)
    np.testing.assert_allclose(seen, np.broadcast_to(radiance * np.exp(-3.0 * sigma_a), seen.shape), rtol=5e-3)


def _indirect_beside_a_filled_glass_cube(sigma_a):
    """The Indirect pass of a floor patch beside a glass cube filled with a medium of absorption sigma_a, a
    lamp-lit wall behind the cube: the patch sees the wall only through the cube's glass and medium."""
    b = SceneBuilder()
    white = b.material("White", diffuse=(0.8, 0.8, 0.8))
    glass = b.material("Glass", diffuse=(0.0,) * 3, transmission=(1.0,) * 3, ior=1.33, roughness=0.0)
    b.fill(glass, b.medium("Ink", (0.0,) * 3, (sigma_a,) * 3))
    v, f = quad(3.0)
    b.add_mesh("Floor", v, f, material=white)
    wall = np.array([(2.0, -3.0, 0.0), (2.0, 3.0, 0.0), (2.0, 3.0, 3.0), (2.0, -3.0, 3.0)])
    b.add_mesh("Wall", wall, np.array([(0, 2, 1), (0, 3, 2)]), material=white)
    v, f = box_mesh((1.2, 4.0, 2.5), (0.9, 0.0, 0.0))
    b.add_mesh("Cube", v, f, material=glass)
    camera = Camera(look_at((0.0, 0.0, 4.0), (0.0, 0.0, 0.0), up=(1.0, 0.0, 0.0)), orthographic(0.6, 8, 8), 8, 8,
                    orthographic=True)
    scene = b.build(camera=camera, lights=[PointLight("Lamp", (1.7, 0.0, 2.8), np.full(3, 300.0))], rebase=False)
    out = render(scene, Settings(samples=8, global_photons=100_000, caustic_photons=0, seed=3))
    return out.passes["Indirect"][..., :3].mean()


def test_gather_rays_through_a_glass_are_dimmed_by_the_medium_it_holds():
    """A floor's indirect light from a wall seen through a glass cube: with ink in the cube the wall is
    hidden (the gather rays' segments inside the glass are dimmed), with clear water it is not."""
    clear = _indirect_beside_a_filled_glass_cube(1e-4)
    ink = _indirect_beside_a_filled_glass_cube(50.0)
    assert clear > 0.0
    assert ink < 0.5 * clear
