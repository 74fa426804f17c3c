"""Direct light on a large diffuse plane against the closed-form answer for each light type."""

import numpy as np
import pytest

from photon_engine.core import AreaLight, PointLight, Settings, SpotLight, SunLight, render
from scenes import floor_points, plane_scene

ALBEDO = 0.5
# Pixels spread over the image (row, column); the analytic value is checked at each.
PIXELS = [(32, 32), (5, 7), (50, 20), (12, 58), (60, 60), (40, 3)]


def direct(lights, samples=1):
    scene = plane_scene(lights, albedo=ALBEDO)
    # filter width 0: every sample lands on its pixel's centre, where the answer is computed
    out = render(scene, Settings(samples=samples, filter_width=0.0))
    return out.passes["Direct"], out


def point_irradiance(position, intensity, points):
    to_light = np.asarray(position) - points
    r2 = (to_light ** 2).sum(-1)
    cos = to_light[..., 2] / np.sqrt(r2)
    return intensity * cos / r2


def check(image, expected, rtol):
    for (row, col) in PIXELS:
        got = image[row, col]
        want = expected[row, col]
        assert got == pytest.approx(np.full(3, want), rel=rtol), f"pixel {(row, col)}: {got} != {want}"


def test_point_light_matches_inverse_square_law():
    power = 150.0
    pos = (0.7, -0.4, 2.5)
    image, out = direct([PointLight("Lamp", np.array(pos), np.full(3, power))])
    expected = ALBEDO / np.pi * point_irradiance(pos, power / (4 * np.pi), floor_points())
    check(image, expected, 0.01)
    assert not out.warnings


def test_sun_gives_strength_times_cosine():
    strength = 3.0
    theta = np.radians(35.0)
    direction = np.array([np.sin(theta), 0.0, -np.cos(theta)])  # the way the light travels
    image, _ = direct([SunLight("Sun", direction, np.full(3, strength))])
    expected = np.full(image.shape[:2], ALBEDO / np.pi * strength * np.cos(theta))
    check(image, expected, 0.01)


def test_sun_with_an_angle_keeps_its_irradiance_on_a_facing_surface():
    strength = 2.0
    image, _ = direct([SunLight("Sun", np.array([0.0, 0.0, -1.0]), np.full(3, strength), angle=np.radians(20.0))],
                      samples=64)
    # a surface facing a sun of any angle receives the sun's strength (Blender's definition)
    assert image[..., 0].mean() == pytest.approx(ALBEDO / np.pi * strength, rel=0.01)


@pytest.mark.parametrize("seen", [False, True])
def test_a_sun_disc_is_seen_by_the_camera_only_when_its_record_says(seen):
    """A camera looking up at a sun of 4 degrees (a Sky Texture's disc, camera_visible) sees its radiance
    E / (pi sin^2(half)) in the Emission pass where its rays meet the disc, and the disc's area in pixels
    is its solid angle; a Blender sun lamp (not camera_visible) shows nothing."""
    from photon_engine.core import Camera, SceneBuilder
    from photon_engine.core.rays.camera import look_at, perspective
    angle, strength = np.radians(4.0), 3.0
    sun = SunLight("Sun", np.array([0.0, 0.0, -1.0]), np.full(3, strength), angle=angle, camera_visible=seen)
    fov = np.radians(10.0)
    camera = Camera(look_at((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), up=(0.0, 1.0, 0.0)), perspective(fov, 64, 64), 64, 64)
    scene = SceneBuilder().build(camera=camera, lights=[sun], rebase=False)
    emission = render(scene, Settings(samples=16, global_photons=1000, caustic_photons=0)).passes["Emission"][..., 0]
    if not seen:
        assert emission.max() == 0.0
        return
    radiance = strength / (np.pi * np.sin(angle / 2) ** 2)
    assert emission.max() == pytest.approx(radiance, rel=1e-4)
    # the disc's share of the pixels (each about (2 tan(fov / 2) / 64)^2 sr here)
    pixel = (2.0 * np.tan(fov / 2) / 64) ** 2
    solid = 2.0 * np.pi * (1.0 - np.cos(angle / 2))
    assert emission.sum() / radiance * pixel == pytest.approx(solid, rel=0.02)


def test_spot_inside_its_cone_is_a_point_light_and_dark_outside():
    power = 400.0
    pos = np.array([0.0, 0.0, 3.0])
    size = np.radians(60.0)  # cone half-angle 30 degrees: radius 3 tan 30 = 1.73 on the floor
    spot = SpotLight("Spot", pos, np.full(3, power), np.array([0.0, 0.0, -1.0]), size, 0.0)
    image, _ = direct([spot])
    points = floor_points()
    radius_on_floor = np.hypot(points[..., 0], points[..., 1])
    cone_edge = 3.0 * np.tan(size / 2)
    expected = ALBEDO / np.pi * point_irradiance(pos, power / (4 * np.pi), points)
    inside = radius_on_floor < 0.95 * cone_edge
    outside = radius_on_floor > 1.05 * cone_edge
    assert inside.sum() > 100 and outside.sum() > 100
    np.testing.assert_allclose(image[inside][:, 0], expected[inside], rtol=0.01)
    assert np.all(image[outside] == 0.0)


def test_spot_blend_fades_by_smoothstep_in_cosine():
    power = 400.0
    size, blend = np.radians(80.0), 0.5
    pos = np.array([0.0, 0.0, 3.0])
    spot = SpotLight("Spot", pos, np.full(3, power), np.array([0.0, 0.0, -1.0]), size, blend)
    image, _ = direct([spot])
    points = floor_points()
    to_point = points - pos
    cos_angle = -to_point[..., 2] / np.linalg.norm(to_point, axis=-1)
    cos_half = np.cos(size / 2)
    x = np.clip((cos_angle - cos_half) / ((1 - cos_half) * blend), 0, 1)
    fade = x * x * (3 - 2 * x)
    expected = fade * ALBEDO / np.pi * point_irradiance(pos, power / (4 * np.pi), points)
    band = (fade > 0.05) & (fade < 0.95)
    assert band.sum() > 50
    np.testing.assert_allclose(image[band][:, 0], expected[band], rtol=0.01)


@pytest.mark.parametrize("shape", ["RECTANGLE", "ELLIPSE"])
def test_small_area_light_matches_the_far_field_formula(shape):
    power = 80.0
    center = np.array([0.3, 0.2, 3.0])
    half = 0.03  # 6 cm across, 3 m up: the far-field error is below 1e-4
    light = AreaLight("Panel", center, np.array([half, 0, 0]), np.array([0, half, 0]), np.array([0, 0, -1.0]),
                      np.full(3, power), shape)
    image, _ = direct([light], samples=4)
    points = floor_points()
    to_light = center - points
    r2 = (to_light ** 2).sum(-1)
    cos = to_light[..., 2] / np.sqrt(r2)
    # radiance P / (pi A) times the solid angle A cos_l / r^2, times cos at the floor
    irradiance = power / (np.pi * light.area) * light.area * cos * cos / r2
    check(image, ALBEDO / np.pi * irradiance, 0.01)


def test_point_light_with_radius_far_away_is_a_point_and_soft_falloff_is_a_facing_disk():
    power, radius, height = 200.0, 0.4, 2.0
    pos = np.array([0.0, 0.0, height])
    sphere, _ = direct([PointLight("Sphere", pos, np.full(3, power), radius, soft_falloff=False)], samples=256)
    disk, _ = direct([PointLight("Disk", pos, np.full(3, power), radius, soft_falloff=True)], samples=256)
    centre = (31, 31)  # a pixel next to the point under the light
    p = floor_points()[centre]
    d2 = float(((pos - p) ** 2).sum())
    cos = (pos - p)[2] / np.sqrt(d2)
    intensity = power / (4 * np.pi)
    # A uniform circular source's vector irradiance points along its axis with
    # magnitude L pi sin^2(half-angle): for a Lambertian sphere that is I / d^2,
    assert sphere[centre][0] == pytest.approx(ALBEDO / np.pi * intensity * cos / d2, rel=0.02)
    # and for a disk of radius r facing the point it is I / (d^2 + r^2).
    assert disk[centre][0] == pytest.approx(ALBEDO / np.pi * intensity * cos / (d2 + radius ** 2), rel=0.02)


@pytest.mark.parametrize("roughness", [0.5, 0.9])
def test_a_white_rough_metal_under_a_white_sky_reflects_all_of_it_with_multiscatter(roughness):
    """A white GGX metal under a uniform sky of radiance 1, seen 20 and 70 degrees off its normal: with the
    light its single scattering loses returned (multiscatter), it reflects 1 within 2%; without, its
    directional albedo E alone, which is lower the rougher and the more grazing (measured against the
    table's integral, itself checked against a brute-force sum)."""
    from photon_engine.core import Camera, SceneBuilder
    from photon_engine.core.rays.camera import look_at, orthographic
    from photon_engine.core.surfaces.materials import ggx_albedo
    from surface_reference import ggx_reflection
    from scenes import quad
    seen = {}
    for multiscatter in (True, False):
        for tilt in (20.0, 70.0):
            b = SceneBuilder()
            m = b.material("metal", diffuse=(0.0, 0.0, 0.0), specular=(1.0, 1.0, 1.0), roughness=roughness,
                           multiscatter=multiscatter)
            v, f = quad(50.0)
            b.add_mesh("Floor", v, f, material=m)
            t = np.radians(tilt)
            eye = 10.0 * np.array([0.0, -np.sin(t), np.cos(t)])
            camera = Camera(look_at(tuple(eye), (0.0, 0.0, 0.0), up=(0.0, 0.0, 1.0)), orthographic(1.0, 16, 16),
                            16, 16, orthographic=True)
            scene = b.build(camera=camera, world=(1.0, 1.0, 1.0), rebase=False)
            out = render(scene, Settings(samples=256, global_photons=2000, caustic_photons=0, final_gather_rays=0))
            seen[multiscatter, tilt] = float(out.passes["Direct"][..., 0].mean() + out.passes["Specular"][..., 0].mean())
    rng = np.random.default_rng(1)
    for tilt in (20.0, 70.0):
        assert seen[True, tilt] == pytest.approx(1.0, rel=0.02), (tilt, seen)
        cos = np.cos(np.radians(tilt))
        e = float(ggx_albedo()[int(round(cos * 31)), int(round(roughness ** 2 * 31))])
        # the table's node against a brute-force sum of the lobe over cosine-distributed directions
        n = 400_000
        u1, u2 = rng.random(n), rng.random(n)
        wi = np.stack([np.sqrt(u1) * np.cos(2 * np.pi * u2), np.sqrt(u1) * np.sin(2 * np.pi * u2), np.sqrt(1 - u1)])
        wo = np.repeat([[np.sqrt(1 - cos * cos)], [0.0], [cos]], n, axis=1)
        up = np.repeat([[0.0], [0.0], [1.0]], n, axis=1)
        brute = float(np.mean(ggx_reflection(wo, wi, up, np.full(n, roughness ** 2)) * np.pi / wi[2]))
        assert e == pytest.approx(brute, rel=0.02), (tilt, e, brute)
        assert seen[False, tilt] == pytest.approx(e, rel=0.03), (tilt, seen, e)
    assert seen[False, 70.0] < 0.97
