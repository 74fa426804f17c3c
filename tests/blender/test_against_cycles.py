"""Photon Map against Cycles rendering the same scene in the same process.

Cycles' direct diffuse radiance is its Diffuse Direct pass times its Diffuse
Color pass; ours is the Direct pass. Each engine renders twice with different
seeds: the difference of the two gives each engine's own noise, so a block of
pixels is judged against the noise of both rather than a hand-picked tolerance.
"""

import math

import numpy as np
import pytest

import blend
import make_samples
from scenes import block_means

pytestmark = [pytest.mark.blender, pytest.mark.slow]

BLOCK = 8


def two_renders(bpy, scene, tmp_path, engine, samples):
    """Direct diffuse radiance of two renders with seeds 1 and 2."""
    images = []
    for seed in (1, 2):
        if engine == "CYCLES":
            blend.use_cycles(scene, samples, seed=seed)
            passes = blend.render_passes(bpy, scene, tmp_path / f"cycles_{seed}.exr", "CYCLES")
            images.append(blend.cycles_direct_diffuse(passes))
        else:
            scene.photon_map.samples = samples
            scene.photon_map.seed = seed
            # only Direct is compared: keep the photon terms cheap
            scene.photon_map.global_photons = 10_000
            scene.photon_map.final_gather_rays = 1
            passes = blend.render_passes(bpy, scene, tmp_path / f"photon_{seed}.exr")
            images.append(passes["Direct"])
    return images


def block_statistics(*renders, size):
    """Block means of the average of two or more independent renders, and the variance of those means.

    Pixels are independent (each sample lands in one pixel), so the variance of
    a block's mean is the pixel variance / pixels, and the pixel variance is
    estimated from the renders' spread about their mean over the block.
    """
    n = len(renders)
    x = np.stack(renders)
    mean = block_means(x.mean(axis=0), size)
    # E[sum (x_i - mean)^2 / (n - 1)] = var(pixel); the mean of n renders has var(pixel) / n
    spread = block_means(((x - x.mean(axis=0)) ** 2).sum(axis=0) / (n - 1) / n, size)
    var_of_mean = spread * (size * size) / (size * size - 1) / (size * size)
    return mean, var_of_mean


def compare(ours, theirs, size=BLOCK):
    """Block means of both engines (lists of two or more renders with different seeds) and the z-score of
    their difference (on the mean of RGB)."""
    m1, v1 = block_statistics(*ours, size=size)
    m2, v2 = block_statistics(*theirs, size=size)
    grey = lambda x: x.mean(axis=-1)
    # the RGB channels' noise is almost perfectly correlated, so the grey
    # value's variance is close to the mean of the channels' variances
    z = (grey(m1) - grey(m2)) / np.sqrt(grey(v1) + grey(v2) + 1e-12)
    return m1, m2, z


def assert_direct_matches(bpy, scene, tmp_path, our_samples=64, cycles_samples=128):
    """Our Direct pass against Cycles' Diffuse Direct x Color: the means within 2%, and per block the
    difference is noise (|z| beyond 4.5 has odds of 7e-6 per block, and the spread of z is that of noise,
    not of a bias that grows with brightness). Returns (ours, theirs, z of the lit blocks)."""
    ours = two_renders(bpy, scene, tmp_path, "PHOTON_MAP", samples=our_samples)
    theirs = two_renders(bpy, scene, tmp_path, "CYCLES", samples=cycles_samples)
    m1, m2, z = compare(ours, theirs)
    assert np.mean(ours) == pytest.approx(np.mean(theirs), rel=0.02)
    lit = (m1.mean(-1) > 1e-3) | (m2.mean(-1) > 1e-3)
    assert lit.sum() >= 32                  # enough blocks to judge by
    worst = np.abs(z[lit]).max()
    assert worst < 4.5 and np.mean(z[lit] ** 2) < 2.0, (worst, np.mean(z[lit] ** 2))
    return ours, theirs, lit


def test_cornell_box_direct_light_matches_cycles(bpy, tmp_path):
    scene = make_samples.cornell_box(resolution=128)
    _, _, lit = assert_direct_matches(bpy, scene, tmp_path)
    assert lit.sum() > 100


def light_plane(bpy, kind, **props):
    """A grey floor, a camera looking down on it from 6 m, and one light."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    blend.add_plane(bpy, scene, size=30.0, material=blend.diffuse_material(bpy, "Grey", (0.5, 0.5, 0.5)))
    blend.add_camera(bpy, scene, location=(0.0, 0.0, 6.0), lens=24.0)
    transform = {k: props.pop(k) for k in ("location", "rotation", "scale") if k in props}
    light = blend.add_light(bpy, scene, kind, location=transform.get("location", (0.3, -0.2, 2.0)),
                            rotation=transform.get("rotation", (0.0, 0.0, 0.0)), **props)
    if "scale" in transform:
        light.scale = transform["scale"]
    world = bpy.data.worlds.new("Black")
    world.color = (0.0, 0.0, 0.0)
    scene.world = world
    if world.node_tree is not None:
        world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    blend.small_render(scene, 48, 48)
    return scene


LIGHTS = {
    "point with radius, soft falloff": ("POINT", dict(energy=300.0, shadow_soft_size=0.5)),
    "point as a sphere": ("POINT", dict(energy=300.0, shadow_soft_size=0.5, use_soft_falloff=False)),
    "point with exposure and temperature": ("POINT", dict(energy=100.0, exposure=1.5, use_temperature=True,
                                                          temperature=3500.0, color=(0.9, 1.0, 0.8))),
    "point not normalized": ("POINT", dict(energy=30.0, shadow_soft_size=0.3, normalize=False)),
    "spot with blend": ("SPOT", dict(energy=800.0, spot_size=math.radians(70), spot_blend=0.4)),
    "spot scaled into an ellipse": ("SPOT", dict(energy=800.0, spot_size=math.radians(50), spot_blend=0.2,
                                                 scale=(2.0, 1.0, 1.0))),
    "sun with an angle": ("SUN", dict(energy=2.0, angle=math.radians(30), rotation=(0.4, 0.2, 0.0))),
    "sun not normalized": ("SUN", dict(energy=2.0, angle=math.radians(20), normalize=False)),
    "disk area light": ("AREA", dict(energy=200.0, shape="DISK", size=1.5, rotation=(0.3, 0.0, 0.0))),
    "rectangle with a narrow spread": ("AREA", dict(energy=200.0, shape="RECTANGLE", size=1.0, size_y=0.5,
                                                    spread=math.radians(60))),
    "square not normalized, scaled": ("AREA", dict(energy=40.0, size=0.5, normalize=False, scale=(2.0, 1.0, 1.0))),
}


@pytest.mark.parametrize("case", list(LIGHTS))
def test_each_light_has_the_brightness_cycles_gives_it(bpy, tmp_path, case):
    from photon_engine.blender import compat
    kind, props = LIGHTS[case]
    light_type = getattr(bpy.types, kind.title() + "Light")
    missing = [name for name in props if name not in ("location", "rotation", "scale")
               and not compat.has_property(light_type, name)]
    if missing:
        pytest.skip(f"Blender {bpy.app.version_string}'s {light_type.__name__} has no {', '.join(missing)}")
    scene = light_plane(bpy, kind, **dict(props))
    ours = two_renders(bpy, scene, tmp_path, "PHOTON_MAP", samples=32)
    theirs = two_renders(bpy, scene, tmp_path, "CYCLES", samples=64)
    mean_ours = np.mean(ours[0] + ours[1]) / 2
    mean_cycles = np.mean(theirs[0] + theirs[1]) / 2
    assert mean_cycles > 1e-3
    assert mean_ours == pytest.approx(mean_cycles, rel=0.02)
    _, _, z = compare(ours, theirs, size=6)
    assert np.abs(z).max() < 5.0, f"block z-scores up to {np.abs(z).max():.1f}"


# --- the full image ------------------------------------------------------------------

def downsample(image, factor=4):
    return block_means(image, factor)


def relative_rmse(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.mean(b))


def combined_blocks(bpy, scene, tmp_path, cycles_samples=512, our_samples=16):
    """4 x 4 block means of Combined, by (engine, seed), of two renders with each engine."""
    combined = {}
    for engine, samples in (("CYCLES", cycles_samples), ("PHOTON_MAP", our_samples)):
        for seed in (1, 2):
            if engine == "CYCLES":
                blend.use_cycles(scene, samples, seed=seed, bounces=64)
            else:
                scene.photon_map.samples = samples
                scene.photon_map.seed = seed
            passes = blend.render_passes(bpy, scene, tmp_path / f"{engine}_{seed}.exr", engine)
            combined[engine, seed] = downsample(passes["Combined"][..., :3])
    return combined


def assert_combined_matches(combined):
    """combined_blocks' images agree with Cycles': the mean within 2%, and the blocks within both engines'
    noise and the photon map's blur."""
    cycles = 0.5 * (combined["CYCLES", 1] + combined["CYCLES", 2])
    ours = combined["PHOTON_MAP", 1]
    # the brightness of both our renders against both of Cycles'
    assert 0.5 * (ours.mean() + combined["PHOTON_MAP", 2].mean()) == pytest.approx(cycles.mean(), rel=0.02)
    # Each engine's own noise, from the difference of its two renders: rmse(a - b) / sqrt(2).
    noise_cycles = relative_rmse(combined["CYCLES", 1], combined["CYCLES", 2]) / np.sqrt(2)
    noise_ours = relative_rmse(combined["PHOTON_MAP", 1], combined["PHOTON_MAP", 2]) / np.sqrt(2)
    # Against the mean of Cycles' two renders, pure noise would give
    # sqrt(ours^2 + cycles^2 / 2). Allowed beyond it: 3% for what a photon map
    # does by design, blurring light over its gather radius (the corners of the
    # box, the edges of shadows).
    expected_noise = np.sqrt(noise_ours ** 2 + noise_cycles ** 2 / 2)
    error = relative_rmse(ours, cycles)
    assert error < np.sqrt(expected_noise ** 2 + 0.03 ** 2), (error, noise_ours, noise_cycles)


def test_cornell_box_combined_matches_cycles(bpy, tmp_path):
    scene = make_samples.cornell_box(resolution=128)
    assert_combined_matches(combined_blocks(bpy, scene, tmp_path))


def test_glass_and_mirror_spheres_terms_match_cycles_passes(bpy, tmp_path):
    scene = make_samples.cornell_spheres(resolution=96)
    blend.use_cycles(scene, 512, seed=1, bounces=64)
    layer = scene.view_layers[0]
    for name in ("glossy_direct", "glossy_indirect", "glossy_color", "transmission_direct",
                 "transmission_indirect", "transmission_color"):
        setattr(layer, f"use_pass_{name}", True)
    c = blend.render_passes(bpy, scene, tmp_path / "cycles.exr", "CYCLES")
    # The Specular pass holds the light's reflections in the spheres: a few
    # pixels of radiance 40, whose share of a pixel takes many samples to settle.
    scene.photon_map.samples = 64
    scene.photon_map.final_gather_rays = 1
    o = blend.render_passes(bpy, scene, tmp_path / "ours.exr")
    glossy = (c["Glossy Direct"] + c["Glossy Indirect"]) * c["Glossy Color"]
    transmission = (c["Transmission Direct"] + c["Transmission Indirect"]) * c["Transmission Color"]
    pairs = {
        "Direct": (o["Direct"], c["Diffuse Direct"] * c["Diffuse Color"]),
        "Indirect + Caustics": (o["Indirect"] + o["Caustics"], c["Diffuse Indirect"] * c["Diffuse Color"]),
        "Specular": (o["Specular"], glossy + transmission),
        "Combined": (o["Combined"][..., :3], c["Combined"][..., :3]),
    }
    for name, (ours, theirs) in pairs.items():
        assert theirs.mean() > 1e-3, name
        np.testing.assert_allclose(ours.mean(axis=(0, 1)), theirs.mean(axis=(0, 1)), rtol=0.05, err_msg=name)
    assert o["Caustics"].mean() > 0.01 * o["Combined"][..., :3].mean()   # the caustic map did contribute


def test_window_room_combined_matches_cycles(bpy, tmp_path):
    """A room lit through a window by a low sun and the sky, on a ground 30 m wide: the photons are aimed
    through the window and kept where the camera and its final gather look, and the image is Cycles'."""
    from photon_engine.blender import engine
    scene = make_samples.window_room(resolution=96)
    # One pass at the default settings spreads by 3% in mean brightness from seed to seed (0.98 to 1.05 of
    # Cycles' over six seeds: the sun's and the sky's photons through the window are few). Four passes
    # still spread 1.004 to 1.042 over seeds 1 and 2 (the mean of the two at 1.023 failed), and eight come
    # out 1.006 to 1.026 over four seeds (the fewer the passes, the brighter on average, as their estimates
    # narrow). Sixteen give 1.001 to 1.017 over four seeds (1.010 for seeds 1 and 2).
    scene.photon_map.passes = 16
    combined = combined_blocks(bpy, scene, tmp_path, cycles_samples=512)
    assert_combined_matches(combined)
    notes = engine.LAST_RENDER[(scene.name, scene.view_layers[0].name)]["notes"]
    assert any(line.startswith("importance:") for line in notes)
    stats = engine.LAST_RENDER[(scene.name, scene.view_layers[0].name)]["stats"]
    # (87% measured: of the photons landing where nothing is marked one in four is kept, at 4x power)
    assert stats["global_stored_seen"] >= 0.8 * stats["global_stored"]
