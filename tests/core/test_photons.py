"""Photon emission, Russian roulette, the photon maps and their estimates."""

import numpy as np
import pytest
from scipy import stats
from scipy.integrate import trapezoid

from photon_engine.core import (AreaLight, Camera, PointLight, SceneBuilder, Settings, SpotLight, SunLight, render)
from photon_engine.core.lights.area import Area
from photon_engine.core.lights.emissive import EmissiveTriangles
from photon_engine.core.lights.point import Point
from photon_engine.core.lights.emission import Targets
from photon_engine.core.lights.spot import Spot, spot_attenuation
from photon_engine.core.lights.sun import Sun
from photon_engine.core.lights.world import World
from photon_engine.core.surfaces import materials
from photon_engine.core.rays import sampling
from photon_engine.core.rays.camera import look_at, perspective
from photon_engine.core.rays.geometry import Geometry
from photon_engine.core.maps.irradiance import IrradianceCache
from photon_engine.core.maps.photon_map import PhotonMap, decode_octahedral, encode_octahedral, kernel_norm, kernel_weights
import noise
from scenes import icosphere, quad
import surface_reference

N = 200_000


def chi2_uniform(values, lo, hi, bins=40):
    """p-value of a chi-square test that values are uniform on [lo, hi]."""
    counts, _ = np.histogram(values, bins=bins, range=(lo, hi))
    return stats.chisquare(counts).pvalue


def chi2_against_cdf(values, cdf, edges):
    """p-value of a chi-square test of values against the distribution with CDF `cdf` on the bins `edges`."""
    counts, _ = np.histogram(values, bins=edges)
    expected = np.diff(cdf(edges)) * len(values)
    expected *= counts.sum() / expected.sum()
    return stats.chisquare(counts, expected).pvalue


def total(photons):
    return photons.power.astype(np.float64).sum(axis=1)


# --- emission ----------------------------------------------------------------------------

def test_point_light_emits_its_power_uniformly_over_the_sphere():
    light = Point(PointLight("P", np.array([1.0, 2.0, 3.0]), np.array([100.0, 50.0, 25.0])))
    ph = light.emit(N, sampling.rng(0, 0, 0))
    np.testing.assert_allclose(total(ph), [100.0, 50.0, 25.0], rtol=1e-5)
    np.testing.assert_allclose(ph.origins, np.broadcast_to([[1.0], [2.0], [3.0]], (3, N)))
    d = ph.directions.astype(np.float64)
    np.testing.assert_allclose(np.linalg.norm(d, axis=0), 1.0, atol=1e-6)
    assert chi2_uniform(d[2], -1, 1) > 1e-3                       # cos(theta) uniform
    assert chi2_uniform(np.arctan2(d[1], d[0]), -np.pi, np.pi) > 1e-3


def test_a_point_light_with_a_radius_emits_lambertian_light_from_its_sphere():
    center = np.array([0.0, 0.0, 1.0])
    light = Point(PointLight("P", center, np.full(3, 10.0), radius=0.25))
    ph = light.emit(N, sampling.rng(0, 0, 1))
    np.testing.assert_allclose(total(ph), 10.0, rtol=1e-5)
    r = ph.origins.astype(np.float64) - center[:, None]
    np.testing.assert_allclose(np.linalg.norm(r, axis=0), 0.25, rtol=1e-5)
    cos = (r / 0.25 * ph.directions).sum(axis=0)
    assert cos.min() >= -1e-6
    assert chi2_uniform(cos ** 2, 0, 1) > 1e-3                    # cosine-weighted: cos^2 uniform


@pytest.mark.parametrize("blend", [0.0, 0.3, 1.0])
def test_spot_emits_its_cone_power_with_blenders_falloff(blend):
    size = np.radians(60)
    record = SpotLight("S", np.zeros(3), np.full(3, 40.0), np.array([0.0, 0.0, -1.0]), size, blend)
    light = Spot(record)
    ph = light.emit(N, sampling.rng(0, 0, 2))
    cos_half = np.cos(size / 2)
    # the power is I times the integral of the attenuation over the sphere
    c = np.linspace(cos_half, 1, 200001)
    intensity = 40.0 / (4 * np.pi)
    expected = intensity * 2 * np.pi * trapezoid(spot_attenuation(c, size, blend), c)
    np.testing.assert_allclose(light.power(), expected, rtol=1e-5)   # the integral is numerical
    np.testing.assert_allclose(total(ph), light.power(), rtol=1e-5)
    cos_axis = -ph.directions[2].astype(np.float64)
    assert cos_axis.min() >= cos_half - 1e-6
    cdf_c = np.cumsum(spot_attenuation(c, size, blend))
    cdf = lambda x: np.interp(x, c, cdf_c / cdf_c[-1])
    assert chi2_against_cdf(cos_axis, cdf, np.linspace(cos_half, 1, 41)) > 1e-3


def test_sun_sends_its_strength_into_the_scene_from_within_its_angle():
    angle = np.radians(10)
    light = Sun(SunLight("Sun", np.array([0.0, 0.6, -0.8]), np.full(3, 3.0), angle))
    center, radius = np.array([0.0, 0.0, 1.0]), 4.0
    light.preprocess((center, radius))
    ph = light.emit(N, sampling.rng(0, 0, 3))
    # radiance E / (pi sin^2 a) over the cone's solid angle, through the sphere's cross-section
    half = angle / 2
    expected = 3.0 / (np.pi * np.sin(half) ** 2) * 2 * np.pi * (1 - np.cos(half)) * np.pi * radius ** 2
    np.testing.assert_allclose(total(ph), expected, rtol=1e-5)
    cos_axis = ph.directions.astype(np.float64).T @ np.array([0.0, 0.6, -0.8])
    assert cos_axis.min() >= np.cos(half) - 1e-6
    assert chi2_uniform(cos_axis, np.cos(half), 1.0) > 1e-3        # uniform within the sun's cone
    # every photon starts outside the scene's sphere and is aimed through it
    o = ph.origins.astype(np.float64) - center[:, None]
    d = ph.directions.astype(np.float64)
    along = (o * d).sum(axis=0)
    closest = np.linalg.norm(o - along * d, axis=0)
    assert np.all(np.linalg.norm(o, axis=0) >= radius) and np.all(closest <= radius * (1 + 1e-5))


@pytest.mark.parametrize("shape", ["RECTANGLE", "ELLIPSE"])
def test_area_light_emits_cosine_distributed_light_from_its_surface(shape):
    hu, hv = np.array([0.5, 0.0, 0.0]), np.array([0.0, 0.25, 0.0])
    record = AreaLight("A", np.array([0.0, 0.0, 2.0]), hu, hv, np.array([0.0, 0.0, -1.0]), np.full(3, 30.0), shape)
    light = Area(record)
    ph = light.emit(N, sampling.rng(0, 0, 4))
    np.testing.assert_allclose(total(ph), 30.0, rtol=1e-5)
    o = ph.origins.astype(np.float64)
    np.testing.assert_allclose(o[2], 2.0, atol=1e-6)
    x, y = o[0] / 0.5, o[1] / 0.25
    inside = (x * x + y * y <= 1 + 1e-6) if shape == "ELLIPSE" else (np.abs(x) <= 1 + 1e-6) & (np.abs(y) <= 1 + 1e-6)
    assert np.all(inside)
    cos = -ph.directions[2].astype(np.float64)
    assert cos.min() >= 0 and chi2_uniform(cos ** 2, 0, 1) > 1e-3


def test_emissive_triangles_and_the_world_emit_their_power():
    b = SceneBuilder()
    m = b.material("Glow", diffuse=(0, 0, 0), emission=(2.0, 2.0, 2.0))
    v, f = quad(0.5)
    b.add_mesh("Panel", v, f, material=m)
    scene = b.build(rebase=False)
    g = Geometry(scene.positions, scene.triangles)
    glow = EmissiveTriangles(g, scene.emissive_triangles(), np.full((2, 3), 2.0))
    ph = glow.emit(N, sampling.rng(0, 0, 5))
    np.testing.assert_allclose(total(ph), 2 * np.pi * 1.0 * 2.0, rtol=1e-5)   # two sides, area 1
    np.testing.assert_allclose(ph.origins[2], 0.0, atol=1e-6)
    cos = np.abs(ph.directions[2].astype(np.float64))
    assert chi2_uniform(cos ** 2, 0, 1) > 1e-3
    assert 0.48 < np.mean(ph.directions[2] > 0) < 0.52                       # both sides

    world = World(np.array([0.5, 0.5, 0.5]))
    world.preprocess((np.zeros(3), 3.0))
    ph = world.emit(N, sampling.rng(0, 0, 6))
    np.testing.assert_allclose(total(ph), 0.5 * 4 * np.pi ** 2 * 9.0, rtol=1e-5)
    assert chi2_uniform(ph.directions[2].astype(np.float64), -1, 1) > 1e-3


def _through_sphere(ph, center, radius):
    """Power of the photons whose ray passes through the sphere (ahead of the origin)."""
    o = ph.origins.astype(np.float64) - center[:, None]
    d = ph.directions.astype(np.float64)
    along = (o * d).sum(axis=0)
    miss2 = (o * o).sum(axis=0) - along ** 2
    ahead = (along < 0) | ((o * o).sum(axis=0) < radius ** 2)
    return ph.power.astype(np.float64)[:, (miss2 < radius ** 2) & ahead].sum(axis=1)


@pytest.mark.parametrize("make", ["point", "sphere light", "spot", "area", "sun", "world"])
def test_photons_aimed_at_a_target_carry_the_power_the_light_sends_through_it(make):
    center, radius = np.array([0.4, -0.3, 0.0]), 0.35
    lights = {
        "point": lambda: Point(PointLight("P", np.array([0.0, 0.0, 2.0]), np.full(3, 10.0))),
        "sphere light": lambda: Point(PointLight("P", np.array([0.0, 0.0, 2.0]), np.full(3, 10.0), 0.3)),
        "spot": lambda: Spot(SpotLight("S", np.array([0.0, 0.0, 2.0]), np.full(3, 10.0),
                                         np.array([0.0, 0.0, -1.0]), np.radians(40), 0.5)),
        "area": lambda: Area(AreaLight("A", np.array([0.0, 0.0, 2.0]), np.array([0.3, 0, 0]),
                                         np.array([0, 0.3, 0]), np.array([0.0, 0.0, -1.0]), np.full(3, 10.0))),
        "sun": lambda: Sun(SunLight("Sun", np.array([0.3, 0.0, -1.0]), np.full(3, 2.0), np.radians(5))),
        "world": lambda: World(np.array([0.5, 0.5, 0.5])),
    }
    light = lights[make]()
    light.preprocess((np.zeros(3), 3.0))
    targets = Targets(center[:, None], np.array([radius]))
    aimed = light.emit_toward(N, sampling.rng(1, 0, 0), targets)
    assert np.all(np.isfinite(aimed.power)) and aimed.power.min() >= 0
    # reference: the light's ordinary emission, counting what goes through the sphere
    many = light.emit(4 * N, sampling.rng(2, 0, 0))
    want = _through_sphere(many, center, radius)
    got = _through_sphere(aimed, center, radius)
    assert want[0] > 0
    # every aimed photon goes through the target (up to the sphere's own emission for world/sun)
    assert got[0] == pytest.approx(total(aimed)[0], rel=1e-3)
    assert got[0] == pytest.approx(want[0], rel=0.03)


# --- Russian roulette --------------------------------------------------------------------

def test_roulette_keeps_the_expected_power_per_channel_and_never_adds_power():
    b = SceneBuilder()
    b.material("Mixed", diffuse=(0.5, 0.1, 0.05), specular=(0.1, 0.3, 0.1), transmission=(0.2, 0.2, 0.6),
               roughness=0.0)
    v, f = quad(1.0)
    b.add_mesh("Floor", v, f, material=0)
    scene = b.build(rebase=False)
    n = 400_000
    m = np.zeros(n, np.int64)
    wo = np.tile(np.array([[0.3], [0.0], [0.954]], np.float32), (1, n))
    wo /= np.linalg.norm(wo, axis=0)
    ns = np.tile(np.array([[0.0], [0.0], [1.0]], np.float32), (1, n))
    power = np.tile(np.array([[1.0], [0.6], [0.3]], np.float32), (1, n))
    c = surface_reference.coefficients(scene.materials, m, wo[2])
    bounce = surface_reference.scatter(scene.materials, m, c, wo, ns, np.ones(n, bool), power, sampling.rng(0, 0, 0))
    out = power * bounce.weight
    coefficient = c.diffuse + c.specular + c.transmission
    mean = out.astype(np.float64).mean(axis=1)
    expected = power[:, 0] * coefficient[:, 0]
    se = out.astype(np.float64).std(axis=1) / np.sqrt(n)
    assert np.all(np.abs(mean - expected) < 4 * se), (mean, expected, se)
    # a surviving photon keeps its total power; nothing ever gains
    totals = out.sum(axis=0)
    assert np.all(totals <= power.sum(axis=0) * (1 + 1e-5))
    alive = bounce.lobe != materials.LOBE_NONE
    np.testing.assert_allclose(totals[alive], power.sum(axis=0)[alive], rtol=1e-5)


def test_fresnel_at_normal_incidence_and_total_internal_reflection():
    eta = np.float32(1.5)
    assert materials.fresnel_dielectric(np.float32(1.0), eta) == pytest.approx(0.04, rel=1e-5)
    critical = np.arcsin(1 / 1.5)
    inside = 1 / eta
    assert materials.fresnel_dielectric(np.float32(np.cos(critical + 0.01)), inside) == 1.0
    assert materials.fresnel_dielectric(np.float32(np.cos(critical - 0.05)), inside) < 1.0


# --- the maps and their estimates --------------------------------------------------------

def test_octahedral_directions_round_trip():
    v = sampling.uniform_sphere(*np.random.default_rng(0).random((2, 10000)))
    back = decode_octahedral(encode_octahedral(v))
    assert np.max(np.abs(back - v)) < 2e-4


@pytest.mark.parametrize("kernel", ["box", "cone", "gaussian"])
def test_each_kernel_is_normalised_exactly(kernel):
    s = np.linspace(0.0, 1.0, 400001)
    integral = trapezoid(kernel_weights(s, kernel) * 2 * np.pi * s, s)
    assert integral / np.pi == pytest.approx(kernel_norm(kernel), rel=1e-8)


def uniform_map(density, seed=0, size=2.0, n=400_000):
    """n photons of flux density `density` [W/m^2] spread uniformly over a square floor, arriving from above."""
    rng = np.random.default_rng(seed)
    pos = np.stack([rng.uniform(-size, size, n), rng.uniform(-size, size, n), np.zeros(n)])
    power = np.full((3, n), density * (2 * size) ** 2 / n)
    down = np.tile([[0.0], [0.0], [-1.0]], (1, n))
    up = np.tile([[0.0], [0.0], [1.0]], (1, n))
    return PhotonMap(pos, power, down, up, n)


@pytest.mark.parametrize("kernel", ["box", "cone", "gaussian"])
def test_the_estimate_of_a_uniform_flux_density_is_that_irradiance(kernel):
    photon_map = uniform_map(density=5.0)
    rng = np.random.default_rng(1)
    q = 4000
    points = np.stack([rng.uniform(-1, 1, q), rng.uniform(-1, 1, q), np.zeros(q)]).astype(np.float32)
    up = np.tile(np.array([[0.0], [0.0], [1.0]], np.float32), (1, q))
    e = photon_map.irradiance(points, up, k=50, max_radius=0.5, kernel=kernel)
    # mean over many estimates: the estimator is unbiased; each one has about 1/sqrt(k) noise
    assert e[0].mean() == pytest.approx(5.0, rel=0.01)
    assert 0.05 < e[0].std() / 5.0 < 0.3
    # photons on a surface facing the other way, or arriving from behind, do not count
    assert np.all(photon_map.irradiance(points, -up, k=50, max_radius=0.5) == 0.0)


def test_gathering_equals_a_brute_force_search():
    photon_map = uniform_map(1.0, size=1.0)
    rng = np.random.default_rng(2)
    points = rng.uniform(-1, 1, (3, 200)).astype(np.float32)
    points[2] *= 0.05
    dist, index = photon_map.nearest(points, k=20, max_radius=0.03)
    pos = photon_map.position.astype(np.float64)
    for i in range(points.shape[1]):
        d = np.linalg.norm(pos - points[:, i:i + 1].astype(np.float64), axis=0)
        inside = np.flatnonzero(d <= 0.03)
        want = inside[np.argsort(d[inside], kind="stable")][:20]
        got = index[i][index[i] < len(photon_map)]
        np.testing.assert_array_equal(np.sort(got), np.sort(want))
        np.testing.assert_allclose(dist[i][:len(got)], np.sort(d[want]), rtol=1e-6)


def test_precomputed_irradiance_is_unbiased_and_only_for_like_facing_surfaces():
    photon_map = uniform_map(density=3.0)
    cache = IrradianceCache.build(photon_map, k=50, max_radius=0.5)
    # a bin about one estimate radius across: far fewer estimates than photons
    assert 0 < len(cache) < len(photon_map) / 8
    rng = np.random.default_rng(3)
    q = 20000
    points = np.stack([rng.uniform(-1, 1, q), rng.uniform(-1, 1, q), np.zeros(q)]).astype(np.float32)
    up = np.tile(np.array([[0.0], [0.0], [1.0]], np.float32), (1, q))
    # the mean over the floor: each lookup is one estimate of k = 50 photons (14% noise),
    # and about 25,000 distinct estimates are averaged
    e, radius = cache.lookup(points, up, 0.5, with_radius=True)
    assert e[0].mean() == pytest.approx(3.0, rel=0.005)
    assert np.all(cache.lookup(points, -up, 0.5) == 0.0)
    # the estimate's radius is known where it was made: k photons at the map's density
    density = 3.0 / float(photon_map.power[0, 0])     # photons per square metre
    assert np.median(radius) == pytest.approx(np.sqrt(50 / (np.pi * density)), rel=0.1)


def photons_inside_a_ball(n, seed, geometry):
    """n photons of flux density 1 spread uniformly over the inside of a ball's facets, from its centre."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(3, n))
    d /= np.linalg.norm(d, axis=0)
    hits = geometry.intersect(np.zeros((3, n), np.float32), d.astype(np.float32))
    position = geometry.hit_points(hits.prim, hits.u, hits.v).astype(np.float64)
    return PhotonMap(position, np.full((3, n), 4 * np.pi / n), d, -d, n), position, -d


def test_precomputed_irradiance_of_few_photons_is_unbiased_with_the_bins_of_another_map():
    # estimates of k = 10 photons, as a progressive render's after some tens of passes
    v, f = icosphere(1.0, subdivisions=5)
    geometry = Geometry(v, f[:, ::-1])
    photons, _, _ = photons_inside_a_ball(200_000, 7, geometry)
    previous, _, _ = photons_inside_a_ball(200_000, 8, geometry)
    _, points, normals = photons_inside_a_ball(100_000, 9, geometry)
    points, normals = points.astype(np.float32), normals.astype(np.float32)
    k = 10
    fair = IrradianceCache.build(photons, k, 0.5, geometry=geometry, bins_from=previous).lookup(points, normals, 0.5)
    # about 70,000 bins of 32% noise each: the mean's noise is about 0.12%
    assert fair[0].mean() == pytest.approx(1.0, abs=0.006)
    # bins placed by the photons they estimate over read high (measured 1.9%)
    own = IrradianceCache.build(photons, k, 0.5, geometry=geometry).lookup(points, normals, 0.5)
    assert own[0].mean() > 1.01


def test_precomputed_irradiance_of_sparse_photons_is_unbiased_with_the_bins_of_another_map():
    # About one photon per estimate's disk (1,000 over the ball's 12.6 m^2, within 0.07 m): the other map
    # often has no photon near a query, and its bins then serve none. Such queries are estimated over this
    # map where they are; read as 0 they left the mean at 0.71.
    v, f = icosphere(1.0, subdivisions=5)
    geometry = Geometry(v, f[:, ::-1])
    _, points, normals = photons_inside_a_ball(20_000, 99, geometry)
    points, normals = points.astype(np.float32), normals.astype(np.float32)
    means = []
    for pair in range(20):
        photons, _, _ = photons_inside_a_ball(1000, 2 * pair, geometry)
        previous, _, _ = photons_inside_a_ball(1000, 2 * pair + 1, geometry)
        cache = IrradianceCache.build(photons, 100, 0.07, geometry=geometry, bins_from=previous)
        means.append(cache.lookup(points, normals, 0.07)[0].mean())
    # 20 independent pairs of maps: the mean's noise is about 0.3% (measured 1.008)
    assert np.mean(means) == pytest.approx(1.0, abs=0.02)


# --- whole scenes ------------------------------------------------------------------------

def furnace(rho, power=100.0, radius=1.0):
    b = SceneBuilder()
    m = b.material("Wall", diffuse=(rho,) * 3)
    v, f = icosphere(radius, subdivisions=5)
    b.add_mesh("Sphere", v, f[:, ::-1], material=m)   # facing inwards
    camera = Camera(look_at((0, 0, 0), (1, 0.2, 0.1)), perspective(np.radians(70), 48, 48), 48, 48)
    return b.build(camera=camera, lights=[PointLight("Lamp", np.zeros(3), np.full(3, power))])


@pytest.mark.slow
@pytest.mark.parametrize("rho", [0.5, 0.8])
def test_white_furnace_photon_map_pass_matches_the_closed_form(rho):
    """Every surface of a closed sphere of albedo rho around a lamp of power P has the radiance of all the
    light it ever reflects, rho P / (4 pi^2 R^2 (1 - rho)): per 8 x 8 block of the Photon Map pass and in
    the mean, within the noise of two seeds' renders."""
    power, radius = 100.0, 1.0
    scene = furnace(rho, power, radius)
    views = [render(scene, Settings(samples=4, global_photons=200_000, max_depth=100, seed=seed)
                    ).passes["Photon Map"][..., 0] for seed in (1, 2)]
    expected = rho * power / (4 * np.pi ** 2 * radius ** 2 * (1 - rho))
    noise.assert_agree(views, noise.exact(np.full(views[0].shape, expected), 8), 8, what="the furnace")


def test_a_diffuse_only_scene_traces_no_caustic_map():
    out = render(furnace(0.5), Settings(samples=1, global_photons=20_000))
    assert out.stats.maps.global_map is not None and out.stats.maps.caustic_map is None
    assert "global_stored" in out.stats.as_dict() and "caustic_stored" not in out.stats.as_dict()
    assert any("caustic map skipped" in line and "specular" in line for line in out.log)


def glass_ball_scene(ior=1.5):
    b = SceneBuilder()
    floor = b.material("Floor", diffuse=(0.8, 0.8, 0.8))
    glass = b.material("Glass", diffuse=(0, 0, 0), transmission=(1, 1, 1), ior=ior, roughness=0.0)
    v, f = quad(3.0)
    b.add_mesh("Floor", v, f, material=floor)
    v, f = icosphere(0.5, center=(0.0, 0.0, 1.0), subdivisions=4)
    b.add_mesh("Ball", v, f, material=glass)
    camera = Camera(look_at((0, -4, 3), (0, 0, 0.5)), perspective(np.radians(50), 64, 48), 64, 48)
    return b.build(camera=camera, lights=[PointLight("Lamp", np.array([0.0, 0.0, 3.5]), np.full(3, 100.0))],
                   rebase=False)


def test_a_glass_ball_focuses_caustic_photons_under_itself():
    from photon_engine.core.rays.geometry import Geometry
    from photon_engine.core.lights.build import build_lights
    from photon_engine.core.photons.tracing import CAUSTIC, specular_targets, trace_map
    scene = glass_ball_scene()
    g = Geometry(scene.positions, scene.triangles, scene.corner_normals)
    lights = build_lights(scene, g)
    targets = specular_targets(scene, g)
    assert targets.radii.size == 1 and targets.radii[0] == pytest.approx(0.5, rel=1e-3)
    cmap, st = trace_map(CAUSTIC, scene, g, lights, Settings(), 50_000, targets=targets)
    assert st.stored > 20_000                      # aimed photons: most go through the ball to the floor
    pos = cmap.position.astype(np.float64)
    assert np.allclose(pos[2], 0.0, atol=1e-4)     # stored only on the (diffuse) floor
    r = np.hypot(pos[0], pos[1])
    # the ball focuses the light into a spot much smaller than its own shadow
    assert np.median(r) < 0.25
    # the power through the ball is the lamp's intensity times the solid angle the ball subtends,
    # less what the glass reflects (about 4% at each of two interfaces)
    through = 100.0 / (4 * np.pi) * 2 * np.pi * (1 - np.sqrt(1 - (0.5 / 2.5) ** 2))
    assert cmap.power[0].astype(np.float64).sum() == pytest.approx(through, rel=0.15)
