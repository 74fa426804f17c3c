"""Image textures: the lookup against the texels it should read, and textured surfaces in renders."""

import numpy as np
import pytest

from photon_engine.core import Camera, SceneBuilder, Settings, SunLight, render, validate
from photon_engine.core.rays.camera import look_at, orthographic
from photon_engine.core.surfaces.texels import lookup
from photon_engine.core.scene.textures import Textures
from scenes import quad


def image(w=4, h=3, seed=0):
    return np.random.default_rng(seed).random((h, w, 3)).astype(np.float32)


def one(pixels, interpolation, extension):
    return Textures.build([("test", pixels, interpolation, extension)])


def test_closest_reads_the_texel_a_point_falls_in_with_rows_from_the_bottom():
    pixels = image()
    tex = one(pixels, "CLOSEST", "REPEAT")
    j, i = np.meshgrid(np.arange(3), np.arange(4), indexing="ij")
    s, t = ((i + 0.3) / 4).ravel(), ((j + 0.8) / 3).ravel()
    assert np.allclose(lookup(tex, 0, s, t).T, pixels[j.ravel(), i.ravel()])


def test_linear_is_bilinear_between_texel_centres():
    pixels = image()
    tex = one(pixels, "LINEAR", "EXTEND")
    # a third of the way from texel (1, 1)'s centre to (2, 1)'s, a quarter of the way up to (1, 2)'s
    s, t = (1.5 + 1 / 3) / 4, (1.5 + 0.25) / 3
    expected = ((1 - 1 / 3) * 0.75 * pixels[1, 1] + (1 / 3) * 0.75 * pixels[1, 2] + (1 - 1 / 3) * 0.25 * pixels[2, 1]
                + (1 / 3) * 0.25 * pixels[2, 2])
    assert np.allclose(lookup(tex, 0, [s], [t])[:, 0], expected)


def test_srgb_bytes_are_interpolated_as_stored_then_made_linear():
    """As Cycles reads 8-bit sRGB images: halfway between bytes 0 and 255 is sRGB 0.5, linear 0.214."""
    pixels = np.array([[[0, 0, 0], [255, 255, 255]]], np.uint8)
    tex = Textures.build([("bytes", pixels, "LINEAR", "EXTEND", "SRGB_BYTES"),
                          ("data", pixels, "LINEAR", "EXTEND", "LINEAR_BYTES")])
    assert tex.texels.size == 3 and tex.bytes.nbytes == 12       # held as bytes, once
    middle = lookup(tex, [0, 1], [0.5, 0.5], [0.5, 0.5])
    assert middle[:, 0] == pytest.approx(((0.5 + 0.055) / 1.055) ** 2.4)
    assert middle[:, 1] == pytest.approx(0.5)


def test_cubic_is_the_b_spline_which_reproduces_a_linear_ramp_and_stays_within_the_texels():
    ramp = np.repeat(np.linspace(0.1, 0.9, 16)[None, :, None], 8, axis=0).repeat(3, axis=2)
    tex = one(ramp, "CUBIC", "EXTEND")
    s = (np.linspace(3.0, 12.0, 50) + 0.5) / 16          # away from the clamped edges
    got = lookup(tex, 0, s, np.full(50, 0.5))[0]
    assert np.allclose(got, np.interp(s * 16 - 0.5, np.arange(16), ramp[0, :, 0]), atol=1e-6)
    noisy = one(image(9, 9, 3), "CUBIC", "REPEAT")
    values = lookup(noisy, 0, np.random.default_rng(1).random(2000), np.random.default_rng(2).random(2000))
    assert values.min() >= 0.0 and values.max() <= 1.0


@pytest.mark.parametrize("extension", ["REPEAT", "EXTEND", "CLIP", "MIRROR"])
def test_coordinates_outside_the_image_follow_the_extension(extension):
    pixels = image()
    tex = one(pixels, "CLOSEST", extension)
    s = np.array([1.1, -0.1, 2.6, -1.3])
    t = np.full(4, 0.5)
    got = lookup(tex, 0, s, t).T
    column = {"REPEAT": [0, 3, 2, 2], "EXTEND": [3, 0, 3, 0], "MIRROR": [3, 0, 2, 2]}
    if extension == "CLIP":
        assert np.all(got == 0.0)
    else:
        assert np.allclose(got, pixels[1, column[extension]])
    assert np.all(lookup(tex, 0, [np.nan], [0.5]) == 0.0)


def test_many_images_share_one_table():
    a, b = image(2, 2, 1), image(5, 3, 2)
    tex = Textures.build([("a", a, "CLOSEST", "REPEAT"), ("b", b, "CLOSEST", "REPEAT")])
    assert np.allclose(lookup(tex, [0, 1], [0.6, 0.9], [0.1, 0.5]).T, [a[0, 1], b[1, 4]])
    assert tex.texels.nbytes == (4 + 15) * 3 * 4


def checker_floor(interpolation="CLOSEST", albedo_scale=1.0, pixels=None):
    """A floor [-2, 2]^2 whose UVs map [0, 1]^2 onto it, textured by `pixels`, under a sun from straight above."""
    b = SceneBuilder()
    pixels = np.array([[[0.9, 0.2, 0.1], [0.1, 0.8, 0.3]], [[0.2, 0.3, 0.7], [0.6, 0.6, 0.6]]], np.float32) \
        if pixels is None else pixels
    texture = b.texture("checker", pixels, interpolation, "REPEAT")
    m = b.material("floor", diffuse=(albedo_scale,) * 3, texture=texture, texture_use=1)
    v, f = quad(2.0)
    uv = ((v[f][..., :2] + 2.0) / 4.0)          # (nt, 3, 2): x, y in [-2, 2] -> [0, 1]
    b.add_mesh("Floor", v, f, material=m, uv=uv)
    to_world = look_at((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))
    camera = Camera(to_world, orthographic(4.0, 32, 32), 32, 32, orthographic=True)
    sun = SunLight("Sun", np.array([0.0, 0.0, -1.0]), np.array([3.0, 3.0, 3.0]), 0.0)
    return b.build(camera=camera, lights=[sun], rebase=False), pixels


def test_a_textured_floor_under_a_sun_shows_each_texel_times_the_irradiance_over_pi():
    scene, pixels = checker_floor(albedo_scale=0.5)
    settings = Settings(global_photons=20_000, caustic_photons=0, final_gather_rays=0, samples=4, filter_width=0.0)
    out = render(scene, settings)
    direct = out.passes["Direct"]
    # the log says how much memory the textures hold
    assert any(line.startswith("textures: 1 image(s) held in 0.00 MiB (checker)") for line in out.log), out.log
    # image row 0 is the top (y = +2, the texture's upper row); each quarter of the image is one texel
    top_left, bottom_right = direct[4, 4], direct[27, 27]
    assert np.allclose(top_left, 0.5 * pixels[1, 0] * 3.0 / np.pi, rtol=1e-4)
    assert np.allclose(bottom_right, 0.5 * pixels[0, 1] * 3.0 / np.pi, rtol=1e-4)


def between_floor_and_ceiling(textured):
    """A red-textured floor (the material itself white) under a white ceiling 1 m above, a lamp between,
    a camera looking up at the ceiling: the ceiling's indirect light is the floor's reflected light."""
    from photon_engine.core import PointLight
    from photon_engine.core.rays.camera import perspective
    b = SceneBuilder()
    red = np.tile(np.array([0.8, 0.1, 0.1], np.float32), (2, 2, 1))
    texture = b.texture("red", red, "LINEAR", "REPEAT") if textured else -1
    floor = b.material("floor", diffuse=(1.0,) * 3, texture=texture, texture_use=1)
    v, f = quad(3.0)
    b.add_mesh("Floor", v, f, material=floor, uv=np.full((len(f), 3, 2), 0.5))
    v, f = quad(3.0, z=1.0)
    b.add_mesh("Ceiling", v, f[:, ::-1], material=b.material("ceiling", diffuse=(0.5,) * 3))
    camera = Camera(look_at((0.0, 0.0, 0.3), (0.0, 0.0, 1.0), up=(0.0, 1.0, 0.0)),
                    perspective(np.radians(60.0), 16, 16), 16, 16)
    lamp = PointLight("Lamp", np.array([0.0, 0.0, 0.5]), np.array([50.0, 50.0, 50.0]), 0.0)
    return b.build(camera=camera, lights=[lamp], rebase=False)


@pytest.mark.parametrize("gather", [0, 2])
def test_light_off_a_textured_floor_takes_its_colour_to_the_ceiling(gather):
    """The photons and the gather rays see the texture: the ceiling's indirect light is the red of the
    floor's texture (its green over its red near 0.1 / 0.8), where the untextured white floor gives grey."""
    settings = Settings(global_photons=40_000, caustic_photons=0, final_gather_rays=gather, samples=4)
    for textured, low, high in ((True, 0.05, 0.25), (False, 0.95, 1.05)):
        indirect = render(between_floor_and_ceiling(textured), settings).passes["Indirect"]
        red, green = indirect[..., 0].mean(), indirect[..., 1].mean()
        assert red > 0.0
        assert low < green / red < high, (textured, green / red)


def normal_mapped_floor(normal, strength=1.0, flip_v=False):
    """checker_floor's floor, white, with a normal map of one texel: the tangent-space normal `normal`."""
    b = SceneBuilder()
    colour = (np.asarray(normal, np.float64) / np.linalg.norm(normal) + 1.0) / 2.0
    bump = b.texture("normal", colour.reshape(1, 1, 3).astype(np.float32), "CLOSEST", "REPEAT")
    m = b.material("floor", diffuse=(0.5,) * 3, normal_texture=bump, normal_strength=strength)
    v, f = quad(2.0)
    uv = ((v[f][..., :2] + 2.0) / 4.0)
    if flip_v:
        uv[..., 1] = 1.0 - uv[..., 1]        # v runs along -y: the bitangent turns with it
    b.add_mesh("Floor", v, f, material=m, uv=uv)
    to_world = look_at((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))
    camera = Camera(to_world, orthographic(4.0, 16, 16), 16, 16, orthographic=True)
    return b, camera


@pytest.mark.parametrize("normal, strength, flip_v", [((0.3, 0.0, 1.0), 1.0, False), ((0.0, -0.5, 1.0), 1.0, False),
                                                       ((0.0, -0.5, 1.0), 1.0, True), ((0.6, 0.4, 1.0), 0.5, False)])
def test_a_normal_map_tilts_the_shading_normal_along_the_uvs_tangent_frame(normal, strength, flip_v):
    """A sun 40 degrees off the zenith towards +x and +y lights the floor as the map's normal (x along the
    UVs' u, +x here; y along v) faces it: Direct = rho E max(0, n . l) / pi."""
    b, camera = normal_mapped_floor(normal, strength, flip_v)
    to_sun = np.array([np.sin(np.radians(40.0)) * np.sqrt(0.5)] * 2 + [np.cos(np.radians(40.0))])
    sun = SunLight("Sun", -to_sun, np.array([2.0, 2.0, 2.0]), 0.0)
    scene = b.build(camera=camera, lights=[sun], rebase=False)
    settings = Settings(global_photons=5000, caustic_photons=0, final_gather_rays=0, samples=1, filter_width=0.0)
    direct = render(scene, settings).passes["Direct"][..., 0]
    n = np.asarray(normal, np.float64) / np.linalg.norm(normal)
    if flip_v:
        n[1] = -n[1]                           # the bitangent points along -y
    n = (1.0 - strength) * np.array([0.0, 0.0, 1.0]) + strength * n
    n /= np.linalg.norm(n)
    # E is the irradiance of a surface facing the sun: 2 W/m^2 over the floor's cosine's share
    expected = 0.5 * 2.0 * max(0.0, float(n @ to_sun)) / np.pi
    assert np.allclose(direct, expected, rtol=2e-3), (direct.mean(), expected)
    # and not what the flat floor gives
    assert abs(expected - 0.5 * 2.0 * to_sun[2] / np.pi) > 0.01


@pytest.mark.parametrize("distance, strength, flip_v", [(0.8, 1.0, False), (-0.5, 1.0, False), (0.8, 1.0, True),
                                                        (1.5, 0.4, False)])
def test_a_bump_map_tilts_the_normal_against_the_heights_gradient(distance, strength, flip_v):
    """A height ramp rising 0.5 across the floor's 4 m along u (+x) and 0.25 along v (+y, or -y when v is
    flipped): grad h = (0.125, +-0.0625, 0) per metre, the normal n = z - distance grad h (blended with z
    by the strength); a sun 40 degrees off the zenith gives Direct = rho E max(0, n . l) / pi exactly."""
    b = SceneBuilder()
    s, t = np.meshgrid((np.arange(64) + 0.5) / 64, (np.arange(32) + 0.5) / 32)
    height = np.repeat((0.5 * s + 0.25 * t)[..., None], 3, axis=2).astype(np.float32)
    ramp = b.texture("height", height, "LINEAR", "EXTEND")
    m = b.material("floor", diffuse=(0.5,) * 3, normal_texture=ramp, normal_strength=strength,
                   bump_distance=distance)
    v, f = quad(2.0)
    uv = (v[f][..., :2] + 2.0) / 4.0
    if flip_v:
        uv[..., 1] = 1.0 - uv[..., 1]
    b.add_mesh("Floor", v, f, material=m, uv=uv)
    camera = Camera(look_at((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)), orthographic(3.0, 12, 12),
                    12, 12, orthographic=True)
    to_sun = np.array([np.sin(np.radians(40.0)) * np.sqrt(0.5)] * 2 + [np.cos(np.radians(40.0))])
    scene = b.build(camera=camera, lights=[SunLight("Sun", -to_sun, np.array([2.0, 2.0, 2.0]), 0.0)], rebase=False)
    settings = Settings(global_photons=5000, caustic_photons=0, final_gather_rays=0, samples=1, filter_width=0.0)
    direct = render(scene, settings).passes["Direct"][..., 0]
    grad = np.array([0.5 / 4.0, (-0.25 if flip_v else 0.25) / 4.0, 0.0])
    n = np.array([0.0, 0.0, 1.0]) - distance * grad
    n /= np.linalg.norm(n)
    n = (1.0 - strength) * np.array([0.0, 0.0, 1.0]) + strength * n
    n /= np.linalg.norm(n)
    expected = 0.5 * 2.0 * max(0.0, float(n @ to_sun)) / np.pi
    assert np.allclose(direct, expected, rtol=2e-3), (direct.mean(), expected)
    assert abs(expected - 0.5 * 2.0 * to_sun[2] / np.pi) > 0.005


def two_halves(b, materials):
    """The builder's scene of a 4 m floor whose left and right halves have materials (left, right), its u
    across the floor; a sun, and a camera that sees a glossy highlight on it."""
    from photon_engine.core.rays.camera import perspective
    left, right = (np.array([(-2, -2, 0), (0, -2, 0), (0, 2, 0), (-2, 2, 0)], float),
                   np.array([(0, -2, 0), (2, -2, 0), (2, 2, 0), (0, 2, 0)], float))
    faces = np.array([(0, 1, 2), (0, 2, 3)])
    for name, v, m in (("Left", left, materials[0]), ("Right", right, materials[1])):
        b.add_mesh(name, v, faces, material=m, uv=np.stack([(v[faces][..., 0] + 2.0) / 4.0,
                                                            np.full((2, 3), 0.5)], axis=-1))
    camera = Camera(look_at((0.0, -5.0, 2.5), (0.0, 0.0, 0.0)), perspective(np.radians(50.0), 32, 24), 32, 24)
    sun = SunLight("Sun", np.array([0.0, -0.8, -0.6]) / 1.0, np.array([3.0, 3.0, 3.0]), 0.05)
    return b.build(camera=camera, lights=[sun], rebase=False)


def blended_halves(textured):
    """A floor whose left half is a red diffuse and right half a rough white mirror over a little diffuse:
    from a blend texture of two texels (0 and 1) between two rows, or from two materials; a sun, and a
    camera that sees the mirror's highlight."""
    b = SceneBuilder()
    red = dict(diffuse=(0.7, 0.1, 0.1))
    mirror = dict(diffuse=(0.1,) * 3, specular=(0.8,) * 3, roughness=0.3)
    if textured:
        mask = b.texture("mask", np.array([[[0.0] * 3, [1.0] * 3]], np.float32), "CLOSEST", "EXTEND")
        other = b.material("mirror", **mirror)
        m = b.material("floor", mix_with=other, mix_texture=mask, **red)
        materials = (m, m)
    else:
        materials = (b.material("left", **red), b.material("right", **mirror))
    return two_halves(b, materials)


def test_a_blend_texture_gives_each_texel_the_row_it_picks_as_two_materials_would():
    settings = Settings(global_photons=20_000, caustic_photons=20_000, final_gather_rays=2, samples=8)
    blended, separate = (render(blended_halves(t), settings).passes for t in (True, False))
    for name in ("Direct", "Specular", "Caustics", "Indirect"):
        np.testing.assert_allclose(blended[name], separate[name], atol=1e-5, err_msg=name)
    assert blended["Specular"].max() > 0.05 and blended["Direct"][..., 0].max() > 0.05


def test_a_blend_of_weight_w_is_in_expectation_w_of_one_row_and_1_w_of_the_other():
    """A floor whose blend texture is 0.25 everywhere between a diffuse of 0.8 and one of 0.2 under a sun
    straight above: the Direct pass's mean is (0.75 x 0.8 + 0.25 x 0.2) E / pi within 1% (40 000 hits), and
    its pixels take one row or the other (no pixel is the mean of both)."""
    b = SceneBuilder()
    weight = b.texture("quarter", np.full((1, 1, 3), 0.25, np.float32), "CLOSEST", "EXTEND")
    dark = b.material("dark", diffuse=(0.2,) * 3)
    m = b.material("floor", diffuse=(0.8,) * 3, mix_with=dark, mix_texture=weight)
    v, f = quad(2.0)
    b.add_mesh("Floor", v, f, material=m, uv=(v[f][..., :2] + 2.0) / 4.0)
    camera = Camera(look_at((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)), orthographic(3.0, 200, 200),
                    200, 200, orthographic=True)
    scene = b.build(camera=camera, lights=[SunLight("Sun", np.array([0.0, 0.0, -1.0]), np.array([2.0] * 3), 0.0)],
                    rebase=False)
    settings = Settings(global_photons=2000, caustic_photons=0, final_gather_rays=0, samples=1, filter_width=0.0)
    direct = render(scene, settings).passes["Direct"][..., 0]
    expected = (0.75 * 0.8 + 0.25 * 0.2) * 2.0 / np.pi
    assert direct.mean() == pytest.approx(expected, rel=0.01)
    bright, dim = np.isclose(direct, 0.8 * 2.0 / np.pi, rtol=1e-4), np.isclose(direct, 0.2 * 2.0 / np.pi, rtol=1e-4)
    assert np.all(bright | dim)
    assert np.mean(dim) == pytest.approx(0.25, abs=0.01)


def glossy_halves(textured):
    """A glossy floor whose left half has roughness 0.2 and right half 0.8: from a roughness texture of two
    texels (textured), or from two materials; a sun and a camera that sees its glossy highlight."""
    b = SceneBuilder()
    glossy = dict(diffuse=(0.1,) * 3, specular=(0.7,) * 3)
    if textured:
        image = np.array([[[0.2] * 3, [0.8] * 3]], np.float32)
        rough = b.texture("roughness", image, "CLOSEST", "EXTEND")
        m = b.material("floor", roughness=0.5, roughness_texture=rough, **glossy)
        materials = (m, m)
    else:
        materials = (b.material("left", roughness=0.2, **glossy), b.material("right", roughness=0.8, **glossy))
    return two_halves(b, materials)


def test_a_roughness_texture_gives_each_texel_the_roughness_a_material_of_its_own_would():
    settings = Settings(global_photons=20_000, caustic_photons=20_000, final_gather_rays=1, samples=8)
    textured = render(glossy_halves(True), settings).passes
    split = render(glossy_halves(False), settings).passes
    for name in ("Combined", "Specular", "Direct"):
        assert np.allclose(textured[name], split[name], rtol=1e-4, atol=1e-6), name
    # and the two halves differ: the texture does something
    glossy = textured["Combined"][..., 0]
    assert abs(glossy[:, :16].max() - glossy[:, 16:].max()) > 0.1 * glossy.max()
