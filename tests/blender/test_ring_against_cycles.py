"""The metal ring against Cycles, in the same process: a mirror whose smooth normals lean far from its faces.

The ring is a cylinder thickened by a Solidify modifier with smooth shading,
so the corner normals of its walls are averaged with those of the rims: they
lean 45 degrees up at the top edge and 45 degrees down at the bottom edge, and
the interpolated normal sweeps between the two over the wall's height. Such a
mirror sends many reflections about the shading normal into the face itself.
Cycles turns the normal of a glossy closure towards the face just enough that
the reflection stays above it (use_bump_map_correction, on by default), and we
do the same for the camera's paths. Photons cross the same mirror the other
way: they reflect about the shading normal itself and their power takes the
ratio of the face's cosines, so that it follows the camera's radiance.

Cycles raises the normal for every ray that meets the ring, the floor's
diffuse rays included, and so finds light on the floor along directions just
above the face that no photon from the sun takes: with the correction its
floor's Diffuse Indirect is 4.5% brighter than without it (217.2 at 2048
samples against 207.8 at 4096; ours 205.5), and the ring, which reflects that
floor, is 1% brighter. Each of our terms is therefore judged against a Cycles
render that follows the same convention:
- the mirror itself (the Specular pass) against Cycles with the correction,
  in a scene where the floor is lit by the sun alone (the ring is transparent
  to Cycles' diffuse rays; we trace no photons), so that the ring shows the
  sun's disc and the sunlit floor, which both engines compute without photons;
- the floor's light from the ring, and the whole image, against Cycles whose
  camera rays see the ring with the correction and whose other rays see a twin
  without it (1 mm inside the first, so that no ray leaving one meets the
  other at once).

Both engines render the benchmark's ring (the sun widened to 15 degrees, so
that Cycles finds the caustic's light through the mirror often enough) with
two or more seeds; the renders' spread from seed to seed gives each engine's
own noise, and the mirror's tolerances are in those standard errors. The
floor's light and the whole image keep bounds of a few percent: the light
that reaches the floor through the mirror is a rare path for Cycles, whose
error at 1024 samples is larger than its two seeds' spread shows (see the
test).
"""

import math

import numpy as np
import pytest

import blend
import make_samples
import noise
from test_against_cycles import compare

pytestmark = [pytest.mark.blender, pytest.mark.slow]

SIZE = 64
BLOCK = 4
SUN_ANGLE = 15.0     # degrees, as bench/benchmark.py widens it
MEAN_Z = noise.MEAN_Z


def ring(bpy):
    scene = make_samples.metal_ring(resolution=SIZE)
    bpy.data.lights["Sun"].angle = math.radians(SUN_ANGLE)
    layer = scene.view_layers[0]
    for name in ("glossy_direct", "glossy_indirect", "glossy_color"):
        setattr(layer, f"use_pass_{name}", True)
    return scene


def cycles_renders(bpy, scene, tmp_path, tag, samples):
    """Per seed: Cycles' (glossy radiance, diffuse indirect radiance, combined, glossy colour)."""
    out = []
    for seed in (1, 2):
        blend.use_cycles(scene, samples, seed=seed, bounces=16)
        c = blend.render_passes(bpy, scene, tmp_path / f"cycles_{tag}_{seed}.exr", "CYCLES")
        glossy = (c["Glossy Direct"] + c["Glossy Indirect"]) * c["Glossy Color"]
        out.append((glossy[..., :3], (c["Diffuse Indirect"] * c["Diffuse Color"])[..., :3],
                    c["Combined"][..., :3], c["Glossy Color"][..., :3]))
    return out


def our_renders(bpy, scene, tmp_path, seeds, photons=True):
    """Per seed: our (Specular, Caustics + Indirect, Combined)."""
    pm = scene.photon_map
    pm.global_photons, pm.caustic_photons, pm.final_gather_rays = (100_000, 200_000, 1) if photons else (0, 0, 0)
    pm.samples, pm.max_depth = 64, 16
    out = []
    for seed in seeds:
        pm.seed = seed
        o = blend.render_passes(bpy, scene, tmp_path / f"ours_{photons}_{seed}.exr")
        out.append((o["Specular"][..., :3], (o["Caustics"] + o["Indirect"])[..., :3], o["Combined"][..., :3]))
    return out


def transparent_to_diffuse_rays(bpy, material):
    """The material's surface for every ray but Cycles' diffuse rays, which pass through; returns an undo."""
    tree = material.node_tree
    output = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    surface = output.inputs["Surface"].links[0].from_socket
    path, through, mix = (tree.nodes.new(kind) for kind in
                          ("ShaderNodeLightPath", "ShaderNodeBsdfTransparent", "ShaderNodeMixShader"))
    tree.links.new(path.outputs["Is Diffuse Ray"], mix.inputs[0])
    tree.links.new(surface, mix.inputs[1])
    tree.links.new(through.outputs[0], mix.inputs[2])
    tree.links.new(mix.outputs[0], output.inputs["Surface"])

    def undo():
        tree.links.new(surface, output.inputs["Surface"])
        for node in (path, through, mix):
            tree.nodes.remove(node)
    return undo


def plain_twin_for_other_rays(bpy, scene, ring_object, inset=0.001):
    """A copy of the ring without the bump map correction, `inset` m inside it, that every ray but the camera's
    sees, while the camera's rays see the ring alone (Cycles' ray visibility); returns an undo."""
    twin = ring_object.copy()
    twin.data = ring_object.data.copy()
    plain = ring_object.data.materials[0].copy()
    plain.cycles.use_bump_map_correction = False
    twin.data.materials[0] = plain
    wall = twin.modifiers["Wall"]
    wall.thickness -= 2.0 * inset
    # the wall runs from radius 1 outwards over z 0..0.5 about the object's origin at z = 0.25
    twin.scale = (1.0 + inset, 1.0 + inset, (0.5 - 2.0 * inset) / 0.5)
    scene.collection.objects.link(twin)
    twin.visible_camera = False
    rays = ("visible_diffuse", "visible_glossy", "visible_transmission", "visible_shadow")
    for name in rays:
        setattr(ring_object, name, False)

    def undo():
        for name in rays:
            setattr(ring_object, name, True)
        bpy.data.objects.remove(twin)
        bpy.data.materials.remove(plain)
    return undo


@pytest.fixture(scope="module")
def renders(bpy, tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("ring")
    scene = ring(bpy)
    ring_object = bpy.data.objects["Ring"]
    metal = ring_object.data.materials[0]
    undo = transparent_to_diffuse_rays(bpy, metal)
    # the ring's standard error in Cycles at 512 samples is an eighth of ours
    sunlit = cycles_renders(bpy, scene, tmp_path, "sunlit", 512)
    undo()
    undo = plain_twin_for_other_rays(bpy, scene, ring_object)
    split = cycles_renders(bpy, scene, tmp_path, "split", 1024)
    undo()
    # without photons the floor is lit by the sun alone, as in `sunlit`; four seeds, as each takes a second
    mirror = our_renders(bpy, scene, tmp_path, (1, 2, 3, 4), photons=False)
    ours = our_renders(bpy, scene, tmp_path, (1, 2))
    return dict(sunlit=sunlit, split=split, mirror=mirror, ours=ours)


def pair(renders, index):
    return [r[index] for r in renders]


def region_mean(images, region):
    """(mean over the pixels of `region` of the renders' average, its standard error from the pixels' spread
    over the seeds; pixels are independent, each sample lands in one)."""
    x = np.stack([image[region].mean(axis=-1) for image in images])
    n = len(x)
    variance = x.var(axis=0, ddof=1) / n
    return x.mean(), math.sqrt(variance.sum()) / region.sum()


def test_the_ring_in_the_specular_pass_is_the_ring_cycles_shows(renders):
    # The floor lit by the sun alone: the ring shows the sun's disc (two thirds of its light) and the
    # sunlit floor. (Measured: the mean 2.2% below Cycles', 0.8 standard errors: our highlights' noise is
    # the camera path's Russian roulette at the mirror, which a path survives with the chance of the
    # colour's mean, 0.82. Over eight seeds of ours the disc reads 219.8 +- 5.4 against Cycles' 225.8,
    # the floor 77.4 against 77.3 +- 1.0; docs/measurements.md.)
    mirror, sunlit = pair(renders["mirror"], 0), pair(renders["sunlit"], 0)
    metal = renders["sunlit"][0][3].mean(axis=-1) > 0.1
    assert metal.sum() > 200
    (m1, e1), (m2, e2) = region_mean(mirror, metal), region_mean(sunlit, metal)
    z = (m1 - m2) / math.hypot(e1, e2)
    print(f"the ring's mean: {m1:.4f} +- {e1:.4f} against {m2:.4f} +- {e2:.4f} ({m1 / m2 - 1:+.2%}, z {z:+.2f})")
    assert abs(z) < MEAN_Z, f"the ring's mean {m1:.4f} +- {e1:.4f} against Cycles' {m2:.4f} +- {e2:.4f}"
    # Per block of 4 x 4 pixels: a normal leaning 45 degrees sends the lower half of the front wall's
    # reflections into the wall unless it is raised as Cycles raises it (then the wall shows the lit
    # floor at its foot, not streaks of black). (Measured: 24 blocks, worst |z| 3.7 where noise allows
    # 4.1, mean z^2 1.2 where it allows 2.2; against Cycles without the correction, worst |z| 100 and
    # mean z^2 1,400, while the ring's mean moves by 2% only.)
    noise.assert_agree(mirror, sunlit, BLOCK, lit=0.01, what="the ring's blocks", min_blocks=20, mean=False)


def test_the_light_the_ring_throws_on_the_floor_is_the_light_cycles_finds(renders):
    # The floor's light from the ring (our Caustics + Indirect, Cycles' Diffuse Indirect), Cycles' diffuse
    # rays meeting the ring without the raised normals, as our photons do. (Measured: 3.0% below this
    # render, whose seeds read 211.7 and 215.5 where 4096 samples read 207.6 and 205.5, and a single ring
    # without the correction 208.2 and 207.3; ours over eight seeds 205.5 +- 0.7.)
    o, c = pair(renders["ours"], 1), pair(renders["split"], 1)
    mean_ours = np.mean(o)
    mean_cycles = np.mean(c)
    assert mean_cycles > 1e-3
    print(f"the floor's light from the ring: {mean_ours:.5f} against {mean_cycles:.5f}")
    # Cycles' own noise in this mean, from its two renders (the sun through a mirror is a rare path)
    spread = abs(np.mean(c[0]) - np.mean(c[1])) / 2.0
    assert abs(mean_ours - mean_cycles) < 0.05 * mean_cycles + 3.0 * spread, (mean_ours, mean_cycles, spread)
    # Blocks of 8 x 8: a photon-map estimate spreads each photon over its gather radius, so our pixels'
    # noise is not independent below that size.
    m1, m2, z = compare(o, c, size=2 * BLOCK)
    lit = (m1 > 1e-3) | (m2 > 1e-3)
    assert lit.sum() > 20
    print(f"the floor's light from the ring: {lit.sum()} blocks, mean z^2 {np.mean(z[lit] ** 2):.2f}")
    assert np.mean(z[lit] ** 2) < 3.0, f"mean z^2 {np.mean(z[lit] ** 2):.1f}"


def test_the_whole_image_is_as_bright_as_cycles_makes_it(renders):
    # (Measured: 0.9% below; over eight seeds of ours, against Cycles at 4096 samples, 0.2%.)
    o, c = pair(renders["ours"], 2), pair(renders["split"], 2)
    print(f"the whole image: {np.mean(o):.5f} against {np.mean(c):.5f}")
    assert np.mean(o) == pytest.approx(np.mean(c), rel=0.02)
    assert all(np.all(np.isfinite(x)) for x in o)
