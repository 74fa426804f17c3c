"""The Principled BSDF's dielectric layer over its diffuse base, against Cycles: a rough coat reflects far
less than the smooth Fresnel of the view direction at grazing angles, and what it reflects depends on each
microfacet's angle to the light."""

import math

import numpy as np
import pytest

import blend
import make_samples
import noise

pytestmark = [pytest.mark.blender]

BLOCK = 4


def grazing_floor(bpy, roughness, sun_tilt):
    """A large white Principled floor seen from 1 m up, 10 degrees below the horizon at the view's centre,
    under a sharp sun tilted sun_tilt degrees about X (45: behind the camera, -60: ahead of it)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    material = make_samples.node_material("Coated White", "ShaderNodeBsdfPrincipled")
    bsdf = next(n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Base Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    blend.add_plane(bpy, scene, size=60.0, material=material)
    blend.add_camera(bpy, scene, location=(0.0, -3.0, 1.0), rotation=(math.radians(80.0), 0.0, 0.0), lens=24.0)
    blend.add_light(bpy, scene, "SUN", location=(0.0, 0.0, 5.0), rotation=(math.radians(sun_tilt), 0.0, 0.0),
                    energy=3.0, angle=0.0)
    make_samples.black_world(scene)
    blend.small_render(scene, 48, 48)
    layer = scene.view_layers[0]
    layer.use_pass_glossy_direct = layer.use_pass_glossy_color = True
    return scene


SEEDS = (1, 2)


def both_renders(bpy, scene, tmp_path):
    """Per seed, (Cycles' passes at 64 samples with no bounces, ours at 16 with cheap photon terms)."""
    theirs, ours = [], []
    scene.photon_map.samples = 16
    scene.photon_map.global_photons, scene.photon_map.final_gather_rays = 20_000, 1
    for seed in SEEDS:
        blend.use_cycles(scene, 64, seed=seed, bounces=0)
        theirs.append(blend.render_passes(bpy, scene, tmp_path / f"cycles_{seed}.exr", "CYCLES"))
        scene.photon_map.seed = seed
        ours.append(blend.render_passes(bpy, scene, tmp_path / f"ours_{seed}.exr"))
    return theirs, ours


def bands(rows, count=4):
    """Masks of BLOCK x BLOCK blocks: `count` bands of the block rows wholly in `rows` (a mask of pixel rows)."""
    block_rows = np.flatnonzero(rows[:len(rows) - len(rows) % BLOCK].reshape(-1, BLOCK).all(axis=1))
    masks = []
    for band in np.array_split(block_rows, count):
        mask = np.zeros((len(rows) // BLOCK, len(rows) // BLOCK), bool)
        mask[band] = True
        masks.append(mask)
    return masks


def band_differences(ours, theirs, rows, count=4):
    """Per band of rows: (our mean / theirs - 1, its standard error, the judgement) over lists of seeds' images."""
    out = []
    for band in bands(rows, count):
        j = noise.judge(ours, theirs, BLOCK, region=band)
        m1, m2, z = j.means()
        out.append((m1 / m2 - 1.0, abs(m1 / m2 - 1.0) / max(abs(z), 1e-12), j))
    return out


def assert_bands_agree(ours, theirs, rows, what, model=(0.0, 0.0)):
    """Per band of rows, our mean / theirs - 1 within `model` (low, high: the two renderers' models' measured
    difference, 0 where they compute the same), widened by MEAN_Z standard errors. Under a sun without an
    angle the direct light has almost no noise (a standard error of 0.02% a band or less), so what is left is
    the models' difference, whose sign the models give."""
    low, high = model
    for i, (difference, error, j) in enumerate(band_differences(ours, theirs, rows)):
        print(f"{what}, band {i}: {difference:+.2%} +- {error:.2%}")
        slack = noise.MEAN_Z * error + noise.EXACT
        assert low - slack < difference < high + slack, f"{what}, band {i}: {difference:+.2%}: {j}"


# The coat's light below Cycles' by the multiple scattering Cycles' rough dielectric returns and ours does not,
# by roughness: the most measured over the bands, rounded up (-0.5%, -1.5%, -2.0%, -3.8%).
COAT_BELOW = {0.3: 0.006, 0.5: 0.016, 0.6: 0.021, 0.8: 0.04}


@pytest.mark.parametrize("roughness, sun_tilt", [(0.5, 45.0), (0.8, 45.0), (0.3, -70.0), (0.6, -60.0)])
def test_a_rough_coat_over_a_diffuse_base_reflects_as_in_cycles_at_every_angle(bpy, tmp_path, roughness,
                                                                                 sun_tilt):
    """Per band of rows from the horizon down (views about 1 to 47 degrees above the floor): the coat's direct
    light below Cycles' by at most COAT_BELOW (Cycles' rough dielectric also returns some of what its single
    scattering loses, and ours does not: 0.5% at roughness 0.3, 3.8% at 0.8), the diffuse base's above it by at
    most 1.2% (it receives what the coat does not reflect), their sum within -0.4% and +1.2%; each to within
    standard errors of about 0.02%."""
    scene = grazing_floor(bpy, roughness, sun_tilt)
    theirs, ours = both_renders(bpy, scene, tmp_path)
    diffuse = [(t["Diffuse Direct"] * t["Diffuse Color"])[..., :3] for t in theirs]
    glossy = [(t["Glossy Direct"] * t["Glossy Color"])[..., :3] for t in theirs]
    floor = theirs[0]["Diffuse Color"][..., 0].mean(axis=1) > 0.5        # rows that see the floor only
    assert floor.sum() >= 20
    our_direct = [o["Direct"][..., :3] for o in ours]
    our_glossy = [o["Specular"][..., :3] for o in ours]
    # what the coat does not reflect reaches the base: ours is up to 1.2% brighter there
    assert_bands_agree(our_direct, diffuse, floor, "the diffuse base", model=(0.0, 0.012))
    assert_bands_agree(our_glossy, glossy, floor, "the coat", model=(-COAT_BELOW[roughness], 0.0))
    assert_bands_agree([a + b for a, b in zip(our_direct, our_glossy)], [a + b for a, b in zip(diffuse, glossy)],
                       floor, "the sum", model=(-0.004, 0.012))


def checker_plane(bpy, build):
    """A 2 m plane (UVs across it) of the material `build` makes from a 4 x 4 checker of 0 and 1 (float,
    Closest), seen from 45 degrees under a sharp sun from behind the camera."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    image = bpy.data.images.new("Mask", 4, 4, float_buffer=True)
    i, j = np.meshgrid(np.arange(4), np.arange(4))
    mask = ((i + j) % 2).astype(np.float32)
    image.pixels.foreach_set(np.stack([mask, mask, mask, np.ones_like(mask)], axis=-1).ravel())
    image.pack()
    plane = blend.add_plane(bpy, scene, size=2.0, material=build(image))
    make_samples.unit_square_uvs(plane)
    blend.add_camera(bpy, scene, location=(0.0, -2.4, 2.4), rotation=(math.radians(45.0), 0.0, 0.0), lens=60.0)
    blend.add_light(bpy, scene, "SUN", location=(0.0, 0.0, 5.0), rotation=(math.radians(30.0), 0.0, 0.0),
                    energy=3.0, angle=0.0)
    make_samples.black_world(scene)
    blend.small_render(scene, 64, 64)
    layer = scene.view_layers[0]
    layer.use_pass_glossy_direct = layer.use_pass_glossy_color = True
    return scene


def metallic_checker(image):
    material = make_samples.textured_material("Metal Checker", image, "ShaderNodeBsdfPrincipled", "Metallic",
                                              interpolation="Closest")
    bsdf = next(n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Base Color"].default_value = (0.9, 0.7, 0.3, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.4
    return material


def mixed_checker(image):
    material = make_samples.textured_material("Mixed Checker", image, "ShaderNodeMixShader", None,
                                              interpolation="Closest")
    tree = material.node_tree
    mix = next(n for n in tree.nodes if n.type == "MIX_SHADER")
    tex = next(n for n in tree.nodes if n.type == "TEX_IMAGE")
    tree.links.new(tex.outputs["Color"], mix.inputs[0])
    red = tree.nodes.new("ShaderNodeBsdfDiffuse")
    red.inputs["Color"].default_value = (0.7, 0.1, 0.1, 1.0)
    shiny = tree.nodes.new("ShaderNodeBsdfGlossy")
    shiny.inputs["Roughness"].default_value = 0.3
    tree.links.new(red.outputs[0], mix.inputs[1])
    tree.links.new(shiny.outputs[0], mix.inputs[2])
    return material


@pytest.mark.parametrize("build", [metallic_checker, mixed_checker], ids=["metallic", "mix shader"])
def test_a_texture_that_blends_two_kinds_of_surface_gives_each_texel_its_own_as_cycles_does(bpy, tmp_path, build):
    """Principled's Metallic from a checker, and a Mix Shader of a red diffuse and a rough mirror whose factor
    the checker gives: per 8 x 8 block the diffuse and the glossy direct light within 3% and 6% of the image's
    mean of Cycles' (the texels' edges, which each engine filters its own way), beyond their noise."""
    from photon_engine.blender.export import scene_from_depsgraph
    scene = checker_plane(bpy, build)
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert not warnings, warnings
    assert np.sum(built.materials.mix_with >= 0) == 1
    theirs, ours = both_renders(bpy, scene, tmp_path)
    diffuse = [(t["Diffuse Direct"] * t["Diffuse Color"])[..., :3] for t in theirs]
    glossy = [(t["Glossy Direct"] * t["Glossy Color"])[..., :3] for t in theirs]
    d, g = noise.blocks(diffuse, 8).mean, noise.blocks(glossy, 8).mean
    total = d + g
    seen = total > 0.05 * total.max()
    assert seen.sum() >= 16
    # the checker shows: some blocks are mostly diffuse, some mostly glossy
    assert (d[seen] / total[seen]).min() < 0.5 < (d[seen] / total[seen]).max()
    scale = total[seen].mean()
    for what, mine, theirs_, share in (("diffuse", [o["Direct"] for o in ours], diffuse, 0.03),
                                       ("glossy", [o["Specular"] for o in ours], glossy, 0.06)):
        a, b = noise.blocks(mine, 8), noise.blocks(theirs_, 8)
        off = np.abs(a.mean - b.mean)[seen]
        allowed = share * scale + noise.MEAN_Z * np.sqrt(a.variance + b.variance)[seen]
        print(f"{what}: blocks off by up to {off.max() / scale:.2%} of the mean")
        assert np.all(off < allowed), f"{what}: a block off by {off.max() / scale:.2%} of the image's mean"


@pytest.mark.parametrize("shader, distribution, roughness, sun_tilt", [
    ("ShaderNodeBsdfGlossy", "MULTI_GGX", 0.8, 45.0), ("ShaderNodeBsdfGlossy", "MULTI_GGX", 0.6, -60.0),
    ("ShaderNodeBsdfGlossy", "GGX", 0.8, 45.0), ("ShaderNodeBsdfPrincipled", "MULTI_GGX", 0.8, -60.0)])
def test_a_rough_metal_returns_the_light_single_scattering_loses_as_cycles_multiscatter_ggx_does(
        bpy, tmp_path, shader, distribution, roughness, sun_tilt):
    """A white-gold metal floor (Glossy BSDF, or Principled at Metallic 1), seen as the coat above is: per
    band of rows, its glossy direct light as Cycles' for Multiscatter GGX (about 5 to 10% more than a
    single-scattering lobe reflects at these roughnesses) within 0.8% (Glossy) and 2.1% (Principled, whose
    Fresnel tints differently), and for plain GGX within its standard errors alone."""
    scene = grazing_floor(bpy, roughness, sun_tilt)
    material = make_samples.node_material("Metal", shader)
    node = next(n for n in material.node_tree.nodes if n.type != "OUTPUT_MATERIAL")
    colour = (0.95, 0.85, 0.6, 1.0)
    if shader == "ShaderNodeBsdfPrincipled":
        node.inputs["Base Color"].default_value = colour
        node.inputs["Metallic"].default_value = 1.0
    else:
        node.inputs["Color"].default_value = colour
    node.inputs["Roughness"].default_value = roughness
    node.distribution = distribution
    bpy.data.objects["Floor"].data.materials[0] = material
    theirs, ours = both_renders(bpy, scene, tmp_path)
    glossy = [(t["Glossy Direct"] * t["Glossy Color"])[..., :3] for t in theirs]
    floor = theirs[0]["Glossy Color"][..., 0].mean(axis=1) > 0.5
    assert floor.sum() >= 20
    # measured: Glossy within +-0.8%, Principled (whose Fresnel tints differently) 0.8 to 1.8% below, GGX 0.01%
    model = {"GGX": (0.0, 0.0), "MULTI_GGX": (-0.008, 0.008) if shader == "ShaderNodeBsdfGlossy" else (-0.021, 0.0)
             }[distribution]
    assert_bands_agree([o["Specular"][..., :3] for o in ours], glossy, floor, f"{shader} {distribution}", model)
