"""Photon Map against Cycles rendering the same scene in the same process.

Cycles' direct diffuse radiance is its Diffuse Direct pass times its Diffuse
Color pass; ours is the Direct pass. Each engine renders twice with different
seeds: the difference of the two gives each engine's own noise, so a block of
pixels is judged against the noise of both rather than a hand-picked tolerance.
"""

import math

import pytest

import blend
import make_samples
import noise

pytestmark = [pytest.mark.blender, pytest.mark.slow]

BLOCK = 8


def two_renders(bpy, scene, tmp_path, engine, samples, seeds=(1, 2)):
    """Direct diffuse radiance of renders with each of `seeds`."""
    images = []
    for seed in seeds:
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


def compare(ours, theirs, size=BLOCK):
    """Grey block means of both engines' renders (lists of seeds) and the z-score of their difference."""
    j = noise.judge(ours, theirs, size)
    return j.ours.mean, j.theirs.mean, j.z


def assert_direct_matches(bpy, scene, tmp_path, our_samples=64, cycles_samples=128):
    """Our Direct pass against Cycles' Diffuse Direct x Color, per 8 x 8 block and in the mean, within both
    engines' noise (noise.assert_agree). Returns (ours, theirs, the blocks judged)."""
    ours = two_renders(bpy, scene, tmp_path, "PHOTON_MAP", samples=our_samples)
    theirs = two_renders(bpy, scene, tmp_path, "CYCLES", samples=cycles_samples)
    j = noise.assert_agree(ours, theirs, BLOCK, what="Direct", min_blocks=32)
    return ours, theirs, j.region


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
    noise.assert_agree(ours, theirs, 6, what=case, min_blocks=8)


# --- the full image ------------------------------------------------------------------

def combined_renders(bpy, scene, tmp_path, cycles_samples=512, our_samples=16, seeds=(1, 2)):
    """Combined (RGB) of renders with each engine and each of `seeds`: {engine: [image per seed]}."""
    combined = {}
    for engine, samples in (("CYCLES", cycles_samples), ("PHOTON_MAP", our_samples)):
        for seed in seeds:
            if engine == "CYCLES":
                blend.use_cycles(scene, samples, seed=seed, bounces=64)
            else:
                scene.photon_map.samples = samples
                scene.photon_map.seed = seed
            passes = blend.render_passes(bpy, scene, tmp_path / f"{engine}_{seed}.exr", engine)
            combined.setdefault(engine, []).append(passes["Combined"][..., :3])
    return combined


def assert_combined_matches(combined, size=BLOCK):
    """combined_renders' images agree with Cycles' per block and in the mean, within both engines' noise.
    A photon map spreads each photon's light over its gather radius, which correlates neighbouring pixels:
    noise.blocks measures by how much from the seeds, and blocks of 8 pixels are wider than the radius."""
    return noise.assert_agree(combined["PHOTON_MAP"], combined["CYCLES"], size, what="Combined", min_blocks=32)


def test_cornell_box_combined_matches_cycles(bpy, tmp_path):
    scene = make_samples.cornell_box(resolution=128)
    assert_combined_matches(combined_renders(bpy, scene, tmp_path))


def sphere_passes(bpy, scene, tmp_path, seeds=(1, 2)):
    """Per engine, per seed, the terms both engines write: {engine: {term: [image per seed]}}."""
    layer = scene.view_layers[0]
    for name in ("glossy_direct", "glossy_indirect", "glossy_color", "transmission_direct",
                 "transmission_indirect", "transmission_color"):
        setattr(layer, f"use_pass_{name}", True)
    # The Specular pass holds the light's reflections in the spheres: a few
    # pixels of radiance 40, whose share of a pixel takes many samples to settle.
    scene.photon_map.samples = 64
    scene.photon_map.final_gather_rays = 1
    terms = {"CYCLES": {}, "PHOTON_MAP": {}}
    for seed in seeds:
        blend.use_cycles(scene, 512, seed=seed, bounces=64)
        c = blend.render_passes(bpy, scene, tmp_path / f"cycles_{seed}.exr", "CYCLES")
        scene.photon_map.seed = seed
        o = blend.render_passes(bpy, scene, tmp_path / f"ours_{seed}.exr")
        glossy = (c["Glossy Direct"] + c["Glossy Indirect"]) * c["Glossy Color"]
        transmission = (c["Transmission Direct"] + c["Transmission Indirect"]) * c["Transmission Color"]
        for engine, values in (
                ("CYCLES", (c["Diffuse Direct"] * c["Diffuse Color"], c["Diffuse Indirect"] * c["Diffuse Color"],
                            glossy + transmission, c["Combined"])),
                ("PHOTON_MAP", (o["Direct"], o["Indirect"] + o["Caustics"], o["Specular"], o["Combined"]))):
            for term, image in zip(("Direct", "Indirect + Caustics", "Specular", "Combined"), values):
                terms[engine].setdefault(term, []).append(image[..., :3])
        terms["PHOTON_MAP"].setdefault("Caustics", []).append(o["Caustics"][..., :3])
    return terms


def test_glass_and_mirror_spheres_terms_match_cycles_passes(bpy, tmp_path):
    """Each term of the glass and mirror box per 8 x 8 block and in the mean within both engines' noise:
    Direct, Specular (the box and the light in the mirror, through the glass), the light reflected
    between diffuse surfaces with the caustics (Cycles' Diffuse Indirect holds both), and Combined; and
    the blocks where the caustic under the glass ball is most of that light, on their own."""
    scene = make_samples.cornell_spheres(resolution=96)
    terms = sphere_passes(bpy, scene, tmp_path)
    ours, theirs = terms["PHOTON_MAP"], terms["CYCLES"]
    for term in ("Direct", "Indirect + Caustics", "Specular", "Combined"):
        noise.assert_agree(ours[term], theirs[term], BLOCK, what=term, min_blocks=8)
    # The caustic under the glass ball, per 4 x 4 block where it is a fifth or more of that light: few
    # blocks, and a path tracer's noise there is large, so this holds the caustic's place and brightness to
    # a few percent (tests/core/test_full_image.py holds the caustics' brightness to closed forms).
    caustic = noise.blocks(ours["Caustics"], 4).mean
    focused = caustic > 0.2 * noise.blocks(ours["Indirect + Caustics"], 4).mean
    noise.assert_agree(ours["Indirect + Caustics"], theirs["Indirect + Caustics"], 4, region=focused,
                       what="the caustics' blocks", min_blocks=8)


@pytest.fixture(scope="module")
def window_room(bpy, tmp_path_factory):
    """The window room at 96 x 96 (16 passes of ours, Cycles at 512 samples), two seeds of each: per engine,
    {term: [image per seed]}, and the Last Render record of ours."""
    from photon_engine.blender import engine
    tmp_path = tmp_path_factory.mktemp("window_room")
    scene = make_samples.window_room(resolution=96)
    # One pass at the default settings spreads by 3% in mean brightness from seed to seed (the sun's and the
    # sky's photons through the window are few); sixteen passes by 0.3%, which the judgement below measures.
    scene.photon_map.passes = 16
    terms = {"CYCLES": {}, "PHOTON_MAP": {}}
    for seed in (1, 2):
        blend.use_cycles(scene, 512, seed=seed, bounces=64)
        c = blend.render_passes(bpy, scene, tmp_path / f"cycles_{seed}.exr", "CYCLES")
        scene.photon_map.samples, scene.photon_map.seed = 16, seed
        o = blend.render_passes(bpy, scene, tmp_path / f"ours_{seed}.exr")
        for engine_name, values in (
                ("CYCLES", (c["Diffuse Direct"] * c["Diffuse Color"], c["Diffuse Indirect"] * c["Diffuse Color"],
                            c["Combined"])),
                ("PHOTON_MAP", (o["Direct"], o["Indirect"], o["Combined"]))):
            for term, image in zip(("Direct", "Indirect", "Combined"), values):
                terms[engine_name].setdefault(term, []).append(image[..., :3])
    return terms, engine.LAST_RENDER[(scene.name, scene.view_layers[0].name)]


def test_window_room_direct_light_matches_cycles_and_photons_are_kept_where_seen(window_room):
    """A room lit through a window by a low sun and the sky, on a ground 30 m wide: the direct light per
    8 x 8 block and in the mean within both engines' noise; the photons are aimed through the window and
    kept where the camera and its final gather look."""
    terms, last = window_room
    noise.assert_agree(terms["PHOTON_MAP"]["Direct"], terms["CYCLES"]["Direct"], BLOCK, what="Direct",
                       min_blocks=32)
    assert any(line.startswith("importance:") for line in last["notes"])
    stats = last["stats"]
    # (87% measured: of the photons landing where nothing is marked one in four is kept, at 4x power)
    assert stats["global_stored_seen"] >= 0.8 * stats["global_stored"]


# Measured (two seeds of each, 96 x 96): the room's light reflected from its surfaces (our Indirect against
# Cycles' Diffuse Indirect x Color) is 1.4% brighter than Cycles', 6 standard errors, evenly over the room:
# with the sun alone 2.3% (12.5 standard errors), with the sky alone 1.6% (1.5); at 64 passes 1.2%. The direct
# light agrees to 0.02%. It comes from the estimates' mending at walls and edges (irradiance.disk_share, each
# estimate divided by the share of its disk on its own surface): without it, the sun alone at 4 passes reads
# 1.5% below Cycles' where it reads 2.2% above with it, and with the photons spread over the whole ground
# (Photons Where Seen off, estimates up to 2 m wide) 2.1% below against 6.3% above: the division mends more
# than the walls take where the light on a surface is far from even up to its edge (the sun's patch). The test
# holds the bias within 5 of its standard errors (0.2%) of 1.4%: a change that moves it, either way, shows.
INDIRECT_BIAS = (0.004, 0.024)


def test_window_room_light_between_its_surfaces_is_as_bright_as_measured(window_room):
    """Our Indirect against Cycles' Diffuse Indirect x Color: brighter by the bias measured (INDIRECT_BIAS),
    and otherwise alike per block within the noise (Cycles' blocks scaled by the means' ratio)."""
    terms, _ = window_room
    ours, theirs = terms["PHOTON_MAP"]["Indirect"], terms["CYCLES"]["Indirect"]
    j = noise.judge(ours, theirs, BLOCK)
    m1, m2, z = j.means()
    bias, error = m1 / m2 - 1.0, abs(m1 / m2 - 1.0) / max(abs(z), 1e-12)
    print(f"Indirect: {bias:+.2%} +- {error:.2%}; {j}")
    low, high = INDIRECT_BIAS
    assert low < bias < high and error < 0.005, (bias, error)
    scaled = noise.judge(ours, [t * (1.0 + bias) for t in theirs], BLOCK)
    assert not scaled.failures(mean=False), f"Indirect, Cycles' scaled by the mean's ratio: {scaled}"


@pytest.mark.xfail(strict=True, reason="the room's indirect light is 1.4% above Cycles' (INDIRECT_BIAS)")
def test_window_room_combined_matches_cycles(window_room):
    terms, _ = window_room
    noise.assert_agree(terms["PHOTON_MAP"]["Combined"], terms["CYCLES"]["Combined"], BLOCK, what="Combined",
                       min_blocks=32)
