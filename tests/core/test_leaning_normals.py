"""Mirrors whose shading normals lean away from their faces: the camera's reflection and the photons' agree."""

import numpy as np

from photon_engine.core import SceneBuilder, Settings, SunLight, render
from photon_engine.core.rays import sampling
import noise
from scenes import block_means, floor_points, quad
import surface_reference
from test_full_image import top_view

ALBEDO = 0.5
REFLECTANCE = 0.9


def test_a_raised_normal_lifts_the_reflection_just_to_the_threshold_and_no_further():
    rng = np.random.default_rng(7)
    k = 20_000
    ng = np.tile(np.array([[0.0], [0.0], [1.0]], np.float32), (1, k))
    ns = sampling.normalize((rng.normal(size=(3, k)) * [[1.0], [1.0], [0.3]] + [[0.0], [0.0], [0.2]])
                            .astype(np.float32))
    ns *= np.where(ns[2] < 0.0, -1.0, 1.0).astype(np.float32)
    wo = sampling.normalize(rng.normal(size=(3, k)).astype(np.float32))
    wo[2] = np.abs(wo[2])
    keep = sampling.dot(wo, ns) > 0.0
    ng, ns, wo = ng[:, keep], ns[:, keep], wo[:, keep]

    raised = surface_reference.valid_reflection_normal(ng, wo, ns)
    height = sampling.dot(surface_reference.reflect(wo, raised), ng)
    threshold = np.minimum(0.9 * wo[2], 0.01)
    before = sampling.dot(surface_reference.reflect(wo, ns), ng)
    low = before < threshold
    assert 0.2 < low.mean() < 0.9                                    # both cases are exercised
    np.testing.assert_array_equal(raised[:, ~low], ns[:, ~low])      # a reflection above the face is kept
    # where it was below, it now rises exactly to the threshold above the face ...
    np.testing.assert_allclose(height[low], threshold[low], atol=2e-5)
    # ... with a unit normal turned towards ng in the plane of ng and the old normal
    np.testing.assert_allclose(np.linalg.norm(raised, axis=0), 1.0, atol=1e-5)
    assert np.all(raised[2, low] >= ns[2, low] - 1e-6)
    assert np.abs(sampling.dot(sampling.cross(ns[:, low], ng[:, low]), raised[:, low])).max() < 1e-5


def leaning_mirror_scene(tilt_degrees, elevation_degrees, irradiance=2.0):
    """A floor z = 0, a vertical mirror x = 2 facing -x whose normals lean down by tilt, a sun from -x."""
    b = SceneBuilder()
    floor = b.material("Floor", diffuse=(ALBEDO,) * 3)
    mirror = b.material("Mirror", diffuse=(0, 0, 0), specular=(REFLECTANCE,) * 3, roughness=0.0)
    v, f = quad(6.0)
    b.add_mesh("Floor", v, f, material=floor)
    tilt = np.radians(tilt_degrees)
    lean = np.array([-np.cos(tilt), 0.0, -np.sin(tilt)])
    mv = np.array([(2.0, -6.0, 0.0), (2.0, 6.0, 0.0), (2.0, 6.0, 4.0), (2.0, -6.0, 4.0)])
    mf = np.array([(0, 1, 2), (0, 2, 3)])
    b.add_mesh("Mirror", mv, mf, corner_normals=np.broadcast_to(lean, (2, 3, 3)), material=mirror)
    e = np.radians(elevation_degrees)
    toward_sun = np.array([-np.cos(e), 0.0, np.sin(e)])
    sun = SunLight("Sun", -toward_sun, np.full(3, irradiance), angle=0.0)
    scene = b.build(camera=top_view(), lights=[sun], rebase=False)
    return scene, toward_sun, lean


def test_photons_off_a_leaning_mirror_bring_the_light_the_camera_sees_in_it():
    # The camera sees in the mirror whatever lies along the reflection about the shading normal, at
    # reflectance x its radiance: from the floor, the sun mirrored about the leaning normal, as a sun
    # of irradiance R E along d = reflect(s, n). Photons must bring the same: R E (-d . z) on the
    # floor where the reflected beam lands. They cross the face at its own cosines, so keeping their
    # power would give (s . ng) / (d . ng) = 2.24 times that here.
    irradiance = 2.0
    scene, s, n = leaning_mirror_scene(tilt_degrees=15.0, elevation_degrees=40.0, irradiance=irradiance)
    d = 2.0 * np.dot(s, n) * n - s
    assert d[2] < 0.0 and -d[0] > 0.0                      # down onto the floor, in front of the mirror
    outs = [render(scene, Settings(samples=4, filter_width=0.0, caustic_photons=300_000, caustic_gather=200,
                                   global_photons=10_000, seed=seed)) for seed in (1, 2)]
    points = floor_points()
    # the beam leaves the mirror (x = 2, 0 < z < 4) along d: it covers 2 - 4 d_x / d_z < x < 2
    reach = 2.0 - 4.0 * d[0] / d[2]
    region = (points[..., 0] > reach + 0.3) & (points[..., 0] < 1.6) & (np.abs(points[..., 1]) < 2.5)
    assert region.sum() > 100
    expected = ALBEDO / np.pi * REFLECTANCE * irradiance * -d[2]
    # per 4 x 4 block inside the beam and in the mean, within the noise of two seeds
    blocks = block_means(region[..., None].astype(float), 4)[..., 0] == 1.0
    caustics = [out.passes["Caustics"][..., 0] for out in outs]
    noise.assert_agree(caustics, noise.exact(np.full(region.shape, expected), 4), 4, region=blocks,
                       what="the beam off the mirror", min_blocks=8)
    # and nothing of the beam falls beyond it (x < reach), where the camera sees no sun in the mirror
    beyond = (points[..., 0] < reach - 0.6) & (np.abs(points[..., 1]) < 2.5)
    for caustic in caustics:
        assert caustic[beyond].mean() < 0.02 * expected


def test_photons_reflected_into_the_face_are_absorbed():
    # leaning down 40 degrees, the mirror would reflect the sun (20 degrees up) into its own face: no
    # camera ray can see that reflection (Cycles raises the camera's normal instead), so no light
    # reaches the floor through the mirror
    scene, s, n = leaning_mirror_scene(tilt_degrees=40.0, elevation_degrees=20.0)
    d = 2.0 * np.dot(s, n) * n - s
    assert d[0] > 0.0                                       # into the mirror's face (its normal is -x)
    out = render(scene, Settings(samples=2, caustic_photons=50_000, global_photons=20_000))
    # (before, they went on through the one-sided mirror, a caustic on the floor in its shadow)
    assert out.passes["Caustics"][..., :3].max() == 0.0
