"""The metal ring against Cycles, in the same process: a mirror whose smooth normals lean far from its faces.

The ring is a cylinder thickened by a Solidify modifier with smooth shading,
so the corner normals of its walls are averaged with those of the rims: they
lean 45 degrees up at the top edge and 45 degrees down at the bottom edge, and
the interpolated normal sweeps between the two over the wall's height. Such a
mirror sends many reflections about the shading normal into the face itself.
Cycles turns the normal of a glossy closure towards the face just enough that
the camera's reflection stays above it (use_bump_map_correction, on by
default), and traces only from the camera. Photons cross the same mirror the
other way: the power they carry must follow the camera's radiance, which
takes the ratio of the face's cosines.

Both engines render the benchmark's ring (the sun widened to 15 degrees, so
that Cycles finds the caustic's light through the mirror often enough), twice
with different seeds; the difference of the two renders of each engine gives
its own noise, against which blocks of pixels are judged.
"""

import math

import numpy as np
import pytest

import blend
import make_samples
from test_against_cycles import compare

pytestmark = [pytest.mark.blender, pytest.mark.slow]

SIZE = 64
BLOCK = 4
SUN_ANGLE = 15.0     # degrees, as bench/benchmark.py widens it


def ring(bpy, bump_map_correction=True):
    scene = make_samples.metal_ring(resolution=SIZE)
    bpy.data.lights["Sun"].angle = math.radians(SUN_ANGLE)
    bpy.data.materials["Polished Metal"].cycles.use_bump_map_correction = bump_map_correction
    layer = scene.view_layers[0]
    for name in ("glossy_direct", "glossy_indirect", "glossy_color"):
        setattr(layer, f"use_pass_{name}", True)
    return scene


def cycles_renders(bpy, scene, tmp_path, samples, tag):
    """Per seed: (glossy radiance, diffuse indirect radiance, combined) of Cycles."""
    out = []
    for seed in (1, 2):
        blend.use_cycles(scene, samples, seed=seed, bounces=16)
        c = blend.render_passes(bpy, scene, tmp_path / f"cycles_{tag}_{seed}.exr", "CYCLES")
        glossy = (c["Glossy Direct"] + c["Glossy Indirect"]) * c["Glossy Color"]
        out.append((glossy[..., :3], (c["Diffuse Indirect"] * c["Diffuse Color"])[..., :3],
                    c["Combined"][..., :3], c["Glossy Color"][..., :3]))
    return out


def our_renders(bpy, scene, tmp_path):
    """Per seed (four of them): (Specular, Caustics + Indirect, Combined) of Photon Map."""
    pm = scene.photon_map
    pm.global_photons, pm.caustic_photons, pm.final_gather_rays, pm.samples, pm.max_depth = (
        100_000, 200_000, 1, 64, 16)
    out = []
    for seed in (1, 2, 3, 4):
        pm.seed = seed
        o = blend.render_passes(bpy, scene, tmp_path / f"ours_{seed}.exr")
        out.append((o["Specular"][..., :3], (o["Caustics"] + o["Indirect"])[..., :3], o["Combined"][..., :3]))
    return out


@pytest.fixture(scope="module")
def renders(bpy, tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("ring")
    scene = ring(bpy)
    theirs = cycles_renders(bpy, scene, tmp_path, 1024, "corrected")
    ours = our_renders(bpy, scene, tmp_path)
    bpy.data.materials["Polished Metal"].cycles.use_bump_map_correction = False
    plain = cycles_renders(bpy, scene, tmp_path, 1024, "plain")
    return ours, theirs, plain


def pair(renders, index):
    return [r[index] for r in renders]


def test_the_ring_in_the_specular_pass_is_the_ring_cycles_shows(renders):
    ours, theirs, _ = renders
    metal = theirs[0][3].mean(axis=-1) > 0.1
    assert metal.sum() > 200
    o, c = pair(ours, 0)[:2], pair(theirs, 0)
    # The mean over four seeds: the sun's highlights in the mirror, found by a few camera samples each,
    # move a pair of seeds' mean by +-4%. (Measured over eight seeds: ours 5% below Cycles' 1024 samples,
    # in the highlights and elsewhere on the ring alike, with the camera's samples stratified or not.)
    mean_ours = np.mean([x[metal].mean() for x in pair(ours, 0)])
    mean_cycles = np.mean([x[metal].mean() for x in c])
    assert mean_ours == pytest.approx(mean_cycles, rel=0.08)
    # Per block of 4 x 4 pixels, the reflections match within the engines' noise: a normal leaning 45
    # degrees sends the lower half of the front wall's reflections into the wall unless it is raised
    # as Cycles raises it (then the wall shows the lit floor at its foot, not streaks of black).
    # (Measured: mean z^2 about 4.5 and |z| up to 6.2, in the few blocks whose reflections show the
    # caustic on the floor, which the caustic map blurs: with a pixel's samples stratified our noise is
    # small beside that bias, and Cycles' at 1024 samples smaller still. With the reflections into the
    # wall, mean z^2 near 100.)
    m1, m2, z = compare(o, c, size=BLOCK)
    seen = (m1.mean(-1) > 0.01) | (m2.mean(-1) > 0.01)
    assert seen.sum() > 20
    assert np.mean(z[seen] ** 2) < 9.0, f"mean z^2 {np.mean(z[seen] ** 2):.1f}"
    assert np.abs(z[seen]).max() < 9.0, f"block z-scores up to {np.abs(z[seen]).max():.1f}"


def test_the_light_the_ring_throws_on_the_floor_is_the_light_cycles_finds(renders):
    # The floor's light from the ring (our Caustics + Indirect, Cycles' Diffuse Indirect) against
    # Cycles without the raised normals: raising them bends only the camera's rays, and sends light
    # from directions just above the face that no photon arriving from the sun can take (Cycles with
    # them finds about 5% more on the floor here).
    ours, _, plain = renders
    o, c = pair(ours, 1)[:2], pair(plain, 1)
    mean_ours = np.mean(o)
    mean_cycles = np.mean(c)
    assert mean_cycles > 1e-3
    # Cycles' own noise in this mean, from its two renders (the sun through a mirror is a rare path)
    noise = abs(np.mean(c[0]) - np.mean(c[1])) / 2.0
    assert abs(mean_ours - mean_cycles) < 0.05 * mean_cycles + 3.0 * noise, (mean_ours, mean_cycles, noise)
    # Blocks of 8 x 8: a photon-map estimate spreads each photon over its gather radius, so our pixels'
    # noise is not independent below that size. (Measured: mean z^2 about 1; with photons keeping their
    # power whatever the normal's lean, above 40.)
    m1, m2, z = compare(o, c, size=2 * BLOCK)
    lit = (m1.mean(-1) > 1e-3) | (m2.mean(-1) > 1e-3)
    assert lit.sum() > 20
    assert np.mean(z[lit] ** 2) < 3.0, f"mean z^2 {np.mean(z[lit] ** 2):.1f}"


def test_the_whole_image_is_as_bright_as_cycles_makes_it(renders):
    ours, theirs, _ = renders
    o, c = pair(ours, 2), pair(theirs, 2)
    assert np.mean(o) == pytest.approx(np.mean(c), rel=0.02)
    assert all(np.all(np.isfinite(x)) for x in o)
