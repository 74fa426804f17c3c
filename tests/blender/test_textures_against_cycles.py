"""Image textures as Blender gives them: read from the node tree, and the textured box Cycles renders."""

import numpy as np
import pytest

import blend
import make_samples
from test_against_cycles import combined_blocks, compare, relative_rmse, two_renders

pytestmark = [pytest.mark.blender]


def test_a_texture_is_read_from_its_node_with_its_image_mapping_and_uv_map(bpy):
    from photon_engine.blender.export import scene_from_depsgraph
    from photon_engine.core import validate
    make_samples.textured_box(resolution=16, floor_shader=("ShaderNodeBsdfPrincipled", "Base Color"))
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    scene, more = validate(built)
    assert not [w for w in warnings + more if "Checker" in w or "Striped" in w], warnings + more
    names = list(scene.materials.names)
    floor, wall = names.index("Checker Floor"), names.index("Striped Wall")
    assert len(scene.textures) == 2
    checker = scene.textures.info[scene.materials.texture[floor]]
    stripes = scene.textures.info[scene.materials.texture[wall]]
    # (width, height, interpolation, extension, encoding): the checker held as its sRGB bytes, the
    # stripes as linear floats
    assert tuple(checker[1:]) == (8, 8, 1, 0, 1) and tuple(stripes[1:]) == (6, 2, 0, 0, 0)
    assert scene.textures.bytes.dtype == np.uint8
    assert scene.textures.pixels(scene.materials.texture[floor])[..., 0].max() == pytest.approx(230 / 255)
    from photon_engine.core.texels import lookup
    # looked up at a texel's centre, 0.9 stored as byte 230 is 0.791 linear
    bright = lookup(scene.textures, scene.materials.texture[floor], [0.5 / 8], [0.5 / 8])[0, 0]
    assert bright == pytest.approx(((230 / 255 + 0.055) / 1.055) ** 2.4, rel=1e-5)
    assert np.allclose(scene.materials.uv_map[wall], (2.0, 0.0, 0.0, 0.0, 1.0, 0.0))
    # Principled's base colour: the white constant, coloured by the texture
    assert scene.materials.diffuse[floor] == pytest.approx((1.0, 1.0, 1.0), abs=1e-6)


def test_a_missing_image_shows_magenta_with_a_warning_naming_it(bpy, tmp_path):
    scene = make_samples.cornell_box(resolution=24)
    floor = bpy.data.objects["Floor"]
    make_samples.unit_square_uvs(floor)
    lost = bpy.data.images.new("Lost", 4, 4)
    lost.source = "FILE"
    lost.filepath = str(tmp_path / "not_there.png")
    floor.data.materials[0] = make_samples.textured_material("Lost Floor", lost)
    from photon_engine.blender.export import scene_from_depsgraph
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert any("Lost Floor" in w and "'Lost'" in w and "magenta" in w for w in warnings), warnings
    index = list(built.materials.names).index("Lost Floor")
    info = built.textures.info[built.materials.texture[index]]
    assert np.allclose(built.textures.texels[info[0]], (1.0, 0.0, 1.0))
    blend.small_render(scene, 24, 24, samples=4)
    scene.photon_map.global_photons = 5000
    passes = blend.render_passes(bpy, scene, tmp_path / "lost.exr")
    assert all(np.all(np.isfinite(image)) for image in passes.values())


@pytest.mark.slow
def test_the_textured_box_has_the_direct_light_and_brightness_cycles_gives_it(bpy, tmp_path):
    """Per 8 x 8 block of direct light the engines differ by their noise alone, checker and stripes
    included; the whole image's brightness (the photons off the textures included) agrees within 2%."""
    scene = make_samples.textured_box(resolution=128)
    ours = two_renders(bpy, scene, tmp_path, "PHOTON_MAP", samples=64)
    theirs = two_renders(bpy, scene, tmp_path, "CYCLES", samples=128)
    m1, m2, z = compare(ours, theirs)
    lit = (m1.mean(-1) > 1e-3) | (m2.mean(-1) > 1e-3)
    assert np.mean(ours) == pytest.approx(np.mean(theirs), rel=0.02)
    assert np.abs(z[lit]).max() < 4.5
    assert np.mean(z[lit] ** 2) < 2.0
    scene.photon_map.global_photons, scene.photon_map.final_gather_rays = 200_000, 4
    combined = combined_blocks(bpy, scene, tmp_path)
    cycles = 0.5 * (combined["CYCLES", 1] + combined["CYCLES", 2])
    ours = combined["PHOTON_MAP", 1]
    assert ours.mean() == pytest.approx(cycles.mean(), rel=0.02)
    # per 4 x 4 block, within both engines' noise and the photon map's 3% blur, as for the plain box
    # (measured: 0.024 against noise of 0.021 and 0.009)
    noise_ours = relative_rmse(combined["PHOTON_MAP", 1], combined["PHOTON_MAP", 2]) / np.sqrt(2)
    noise_cycles = relative_rmse(combined["CYCLES", 1], combined["CYCLES", 2]) / np.sqrt(2)
    expected = np.sqrt(noise_ours ** 2 + noise_cycles ** 2 / 2)
    assert relative_rmse(ours, cycles) < np.sqrt(expected ** 2 + 0.03 ** 2)
