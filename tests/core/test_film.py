"""Passes: Combined is the exact sum of the light terms, the pixel filter, EXR files, determinism."""


import numpy as np

from photon_engine.core import PointLight, SceneBuilder, Settings, render
from photon_engine.core.rendering import film
from scenes import plane_scene, quad



def emissive_scene():
    """Floor under a point light, an emissive panel and a grey world: every light term that exists is non-zero."""
    b = SceneBuilder()
    floor = b.material("Floor", diffuse=(0.6, 0.5, 0.4))
    glow = b.material("Glow", diffuse=(0.0, 0.0, 0.0), emission=(2.0, 1.0, 0.5))
    v, f = quad(3.0)
    b.add_mesh("Floor", v, f, material=floor)
    v, f = quad(0.5, z=1.0)
    b.add_mesh("Panel", v + (1.0, 0.0, 0.0), f[:, ::-1], material=glow)
    camera = plane_scene([], width=40, height=30, ortho=False).camera
    light = PointLight("Lamp", np.array([-1.0, 0.0, 2.0]), np.full(3, 50.0))
    return b.build(camera=camera, lights=[light], world=(0.05, 0.05, 0.1), rebase=False)


def test_combined_is_exactly_the_sum_of_the_light_terms():
    out = render(emissive_scene(), Settings(samples=4))
    p = out.passes
    assert p["Direct"].max() > 0 and p["Emission"].max() > 0
    total = np.zeros_like(p["Direct"])
    for name in ("Emission", "Direct", "Specular", "Caustics", "Indirect"):
        total += p[name]
    np.testing.assert_array_equal(p["Combined"][..., :3], total)
    np.testing.assert_array_equal(p["Combined"][..., 3], 1.0)


def test_every_pass_has_its_channels_and_no_negative_light():
    out = render(emissive_scene(), Settings(samples=2))
    for name, channels in film.PASSES:
        image = out.passes[name]
        assert image.shape == (30, 40, len(channels)) and image.dtype == np.float32
        if name in film.LIGHT_TERMS:
            assert image.min() >= 0.0


def test_the_pixel_filter_draws_offsets_from_the_blackman_harris_window():
    rng = np.random.default_rng(0)
    width = 1.5
    offsets = film.filter_offsets(rng.random(400_000, dtype=np.float32), width)
    assert offsets.min() >= -width and offsets.max() <= width
    counts, edges = np.histogram(offsets, bins=30, range=(-width, width))
    # the window over [-w, w] (centred form), integrated over each bin numerically
    x = np.linspace(-width, width, 30001)
    w = 0.35875 + 0.48829 * np.cos(np.pi * x / width) + 0.14128 * np.cos(2 * np.pi * x / width) \
        + 0.01168 * np.cos(3 * np.pi * x / width)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(x))])
    expected = np.diff(np.interp(edges, x, cdf / cdf[-1])) * len(offsets)
    chi2 = np.sum((counts - expected) ** 2 / expected)
    assert chi2 < 30 + 5 * np.sqrt(2 * 30)  # 30 bins: mean 30, sd 7.7


def test_exr_files_keep_every_pass_exactly(tmp_path):
    out = render(emissive_scene(), Settings(samples=1))
    path = tmp_path / "passes.exr"
    film.write_exr(path, out.passes, layer="ViewLayer")
    back = film.passes_from_channels(film.read_exr(path))
    assert set(back) == {name for name, _ in film.PASSES}
    for name, image in out.passes.items():
        np.testing.assert_array_equal(back[name], image)


def _render_with(threads, seed):
    """Every pass of a glass ball's render, flat: 64 x 48 pixels x 32 samples (six camera batches), photons in
    several batches, a caustic map; on `threads` threads."""
    from test_photons import glass_ball_scene
    from photon_engine.core import Settings, render
    from photon_engine.core.kernels import threads as parallel
    before = parallel.set_threads(threads)
    try:
        p = render(glass_ball_scene(), Settings(samples=32, seed=seed, global_photons=150_000,
                                                caustic_photons=150_000)).passes
    finally:
        parallel.set_threads(before)
    assert p["Caustics"].max() > 0
    return np.concatenate([p[k].reshape(-1) for k in sorted(p)])


def test_the_same_seed_gives_the_same_image_whatever_the_thread_count():
    one = _render_with(1, seed=7)
    two = _render_with(2, seed=7)
    three = _render_with(3, seed=7)
    other_seed = _render_with(2, seed=8)
    np.testing.assert_array_equal(one, two)
    np.testing.assert_array_equal(one, three)
    assert not np.array_equal(one, other_seed)
