"""Image textures as Blender gives them: read from the node tree, and the textured box Cycles renders."""

import math

import numpy as np
import pytest

import blend
import make_samples
from scenes import block_means
from test_against_cycles import assert_combined_matches, assert_direct_matches, combined_renders, two_renders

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
    from photon_engine.core.surfaces.texels import lookup
    # looked up at a texel's centre, 0.9 stored as byte 230 is 0.791 linear
    bright = lookup(scene.textures, scene.materials.texture[floor], [0.5 / 8], [0.5 / 8])[0, 0]
    assert bright == pytest.approx(((230 / 255 + 0.055) / 1.055) ** 2.4, rel=1e-5)
    assert np.allclose(scene.materials.uv_map[wall], (2.0, 0.0, 0.0, 0.0, 1.0, 0.0))
    # Principled's base colour: the white constant, coloured by the texture
    assert scene.materials.diffuse[floor] == pytest.approx((1.0, 1.0, 1.0), abs=1e-6)


def coordinates_from(material, output):
    """Feed the material's image texture (through its Mapping node, if any) from Texture Coordinate's
    `output` instead of its UV map."""
    tree = material.node_tree
    coordinates = tree.nodes.new("ShaderNodeTexCoord")
    target = next((n for n in tree.nodes if n.type == "MAPPING"), None) or \
        next(n for n in tree.nodes if n.type == "TEX_IMAGE")
    for link in list(target.inputs["Vector"].links):
        tree.links.remove(link)
    tree.links.new(coordinates.outputs[output], target.inputs["Vector"])


@pytest.mark.slow
def test_generated_and_object_coordinates_place_the_textures_as_cycles_places_them(bpy, tmp_path):
    """The textured box with its floor's checker at Object coordinates (x, y from -1 to 1: the checker
    twice over) and the wall's stripes at Generated ones (across the wall's bounding box)."""
    scene = make_samples.textured_box(resolution=96)
    coordinates_from(bpy.data.materials["Checker Floor"], "Object")
    coordinates_from(bpy.data.materials["Striped Wall"], "Generated")
    assert_direct_matches(bpy, scene, tmp_path)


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


def damaged_images(bpy, folder):
    """{name: image}: Blender images of a PNG cut in half, an EXR cut in half and a .png of bytes that are no
    image (files that exist, unlike a missing one's), and a float image whose pixels hold NaN and infinities."""
    rng = np.random.default_rng(3)
    images = {}
    for name, float_buffer, extension in (("Cut PNG", False, "png"), ("Cut EXR", True, "exr")):
        source = bpy.data.images.new(f"{name} source", 8, 8, float_buffer=float_buffer)
        source.pixels.foreach_set(rng.random(8 * 8 * 4).astype(np.float32))
        path = folder / f"{name.replace(' ', '_')}.{extension}"
        source.filepath_raw, source.file_format = str(path), "PNG" if extension == "png" else "OPEN_EXR"
        source.save()
        whole = path.read_bytes()
        path.write_bytes(whole[:len(whole) // 2])
        images[name] = bpy.data.images.load(str(path))
    garbage = folder / "garbage.png"
    garbage.write_bytes(bytes(range(256)) * 8)
    images["Garbage"] = bpy.data.images.load(str(garbage))
    for name, image in images.items():
        image.name = name
    stained = bpy.data.images.new("Stained", 4, 4, float_buffer=True)
    pixels = np.full((4, 4, 4), 0.5, np.float32)
    pixels[0, 0, :3], pixels[1, 2, 0], pixels[3, 3, 1] = np.nan, np.inf, -np.inf
    stained.pixels.foreach_set(pixels.ravel())
    images["Stained"] = stained
    return images


def test_damaged_image_files_and_nan_texels_are_named_with_their_material_and_reach_no_pass(bpy, tmp_path):
    from photon_engine.blender import engine
    scene = make_samples.cornell_box(resolution=24)
    images = damaged_images(bpy, tmp_path)
    for wall, (name, image) in zip(("Floor", "Back Wall", "Left Wall", "Ceiling"), images.items()):
        make_samples.unit_square_uvs(bpy.data.objects[wall])
        bpy.data.objects[wall].data.materials[0] = make_samples.textured_material(f"{name} Paint", image)
    blend.small_render(scene, 24, 24, samples=2)
    scene.photon_map.global_photons = 5000
    passes = blend.render_passes(bpy, scene, tmp_path / "damaged.exr")
    record = engine.LAST_RENDER[(scene.name, scene.view_layers[0].name)]
    warnings = record["warnings"]
    assert not record["error"], record["error"]
    for name in ("Cut PNG", "Cut EXR", "Garbage"):
        assert any(f"'{name} Paint'" in w and f"'{name}'" in w and "magenta" in w for w in warnings), warnings
    assert any("Image 'Stained'" in w and "material 'Stained Paint'" in w and "3 texels are not finite" in w
               for w in warnings), warnings
    assert all(np.all(np.isfinite(image)) for image in passes.values())
    # the render went on: the box is lit, the unreadable walls' magenta among it
    combined = passes["Combined"][..., :3]
    assert combined.mean() > 0.01


@pytest.mark.slow
def test_the_textured_box_has_the_direct_light_and_brightness_cycles_gives_it(bpy, tmp_path):
    """Per 8 x 8 block of direct light the engines differ by their noise alone, checker and stripes
    included; the whole image's brightness (the photons off the textures included) agrees within 2%."""
    scene = make_samples.textured_box(resolution=128)
    assert_direct_matches(bpy, scene, tmp_path)
    scene.photon_map.global_photons, scene.photon_map.final_gather_rays = 200_000, 4
    # per 4 x 4 block, within both engines' noise and the photon map's blur, as for the plain box
    # (measured: 0.024 against noise of 0.021 and 0.009)
    assert_combined_matches(combined_renders(bpy, scene, tmp_path))


def normal_mapped_plane(bpy, size=48):
    """A white plane, seen from above, whose Normal Map (tangent space, an 8-bit Non-Color image of four
    stripes tilted 39 degrees towards +u, -u, +v and -v, at strength 0.8) faces it four ways to a sun 20
    degrees off the zenith."""
    import math
    scene = make_samples.reset()
    tilts = np.array([(0.8, 0.0, 1.0), (-0.8, 0.0, 1.0), (0.0, 0.8, 1.0), (0.0, -0.8, 1.0)])
    colours = (tilts / np.linalg.norm(tilts, axis=1, keepdims=True) + 1.0) / 2.0
    image = bpy.data.images.new("Normals", 4, 1)
    image.colorspace_settings.name = "Non-Color"
    image.pixels.foreach_set(np.concatenate([colours, np.ones((4, 1))], axis=1).astype(np.float32).ravel())
    image.update()
    material = make_samples.textured_material("Bumpy", image, interpolation="Closest", socket=None)
    tree = material.node_tree
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_DIFFUSE")
    bsdf.inputs["Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    normal_map = tree.nodes.new("ShaderNodeNormalMap")
    normal_map.inputs["Strength"].default_value = 0.8
    tex = next(n for n in tree.nodes if n.type == "TEX_IMAGE")
    tree.links.new(tex.outputs["Color"], normal_map.inputs["Color"])
    tree.links.new(normal_map.outputs["Normal"], bsdf.inputs["Normal"])
    plane = make_samples.mesh_object("Plane", [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [(0, 1, 2, 3)],
                                     material, scene)
    make_samples.unit_square_uvs(plane)
    sun = blend.add_light(bpy, scene, "SUN", energy=3.0, rotation=(math.radians(20.0), 0.0, math.radians(30.0)))
    sun.data.angle = 0.0
    make_samples.add_camera(scene, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0), ortho_scale=2.0)
    return make_samples.finish(scene, size)


@pytest.mark.slow
def test_a_normal_map_shades_the_plane_as_cycles_shades_it(bpy, tmp_path):
    """A sun without an angle on a plane: the direct light has no noise, so the engines are compared
    block by block. Cycles also dims diffuse light on a normal-mapped surface by a shadowing term for
    bumps (Conty Estevez et al. 2019), which Photon Map leaves out: under this high sun it is 0.3%."""
    scene = normal_mapped_plane(bpy)
    ours = two_renders(bpy, scene, tmp_path, "PHOTON_MAP", samples=16)
    theirs = two_renders(bpy, scene, tmp_path, "CYCLES", samples=32)
    a, b = block_means(ours[0], 4).mean(-1), block_means(theirs[0], 4).mean(-1)
    assert a.mean() == pytest.approx(b.mean(), rel=0.005)
    assert np.max(np.abs(a / b - 1.0)) < 0.01, np.max(np.abs(a / b - 1.0))
    # the four stripes differ: the map does something the comparison sees
    stripes = [b[:, i * 3:(i + 1) * 3].mean() for i in range(4)]
    assert max(stripes) > 1.3 * min(stripes), stripes


def test_a_roughness_texture_is_read_as_the_image_behind_the_roughness_input(bpy):
    from photon_engine.blender.export import scene_from_depsgraph
    scene = make_samples.textured_box(resolution=16)
    floor = bpy.data.objects["Floor"]
    material = make_samples.textured_material("Rough Floor", make_samples.stripes_image("Rough"),
                                              "ShaderNodeBsdfPrincipled", socket="Roughness")
    floor.data.materials[0] = material
    built, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert not [w for w in warnings if "Rough Floor" in w], warnings
    m = list(built.materials.names).index("Rough Floor")
    image = built.materials.roughness_texture[m]
    assert image >= 0 and built.materials.texture[m] == -1
    assert built.textures.names[image] == "Rough"


def bumped_plane(bpy, distance, invert=False, strength=1.0):
    """A white plane whose Bump node reads a sine of four waves across u (a float image, Linear) through a
    Color Ramp that flattens its troughs, under a sharp sun 55 degrees up from -x, seen from above."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    image = bpy.data.images.new("Waves", 256, 4, float_buffer=True)
    s = (np.arange(256) + 0.5) / 256
    wave = np.repeat((0.5 + 0.5 * np.sin(2.0 * np.pi * 4.0 * s))[None, :], 4, axis=0)
    rgba = np.stack([wave, wave, wave, np.ones_like(wave)], axis=-1).astype(np.float32)
    image.pixels.foreach_set(rgba.ravel())
    image.pack()
    material = make_samples.textured_material("Bumped", image, socket=None)
    tree = material.node_tree
    tex = next(n for n in tree.nodes if n.type == "TEX_IMAGE")
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_DIFFUSE")
    bsdf.inputs["Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    ramp = tree.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].position = 0.2
    tree.links.new(tex.outputs["Color"], ramp.inputs["Fac"])
    bump = tree.nodes.new("ShaderNodeBump")
    bump.inputs["Distance"].default_value = distance
    bump.inputs["Strength"].default_value = strength
    bump.invert = invert
    tree.links.new(ramp.outputs["Color"], bump.inputs["Height"])
    tree.links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    plane = blend.add_plane(bpy, scene, size=2.0, material=material)
    make_samples.unit_square_uvs(plane)
    blend.add_camera(bpy, scene, location=(0.0, 0.0, 5.0), ortho_scale=2.0)
    blend.add_light(bpy, scene, "SUN", energy=2.0, rotation=(0.0, -math.radians(35.0), 0.0))
    make_samples.black_world(scene)
    blend.small_render(scene, 64, 64)
    return scene


@pytest.mark.parametrize("distance, invert, strength", [(0.03, False, 1.0), (0.05, True, 0.6)])
def test_a_bump_node_bends_the_light_as_cycles_does(bpy, tmp_path, distance, invert, strength):
    """Per 4 x 4 block of the direct light, within 0.6% of Cycles' on average and 1.5% for 95% of the
    blocks (Cycles differentiates the height over a fraction of a pixel's footprint, its Filter Width,
    Photon Map over half a texel, which parts at the ramp's kinks and the image's edges; Cycles also dims the diffuse light on bent normals a
    little by its bump-shadowing term, which Photon Map leaves out), where the flat plane is over 10% off."""
    from photon_engine.blender.export import scene_from_depsgraph
    scene = bumped_plane(bpy, distance, invert, strength)
    _, warnings = scene_from_depsgraph(bpy.context.evaluated_depsgraph_get())
    assert not warnings, warnings
    ours, theirs = (two_renders(bpy, scene, tmp_path, engine, samples=8)[0] for engine in ("PHOTON_MAP", "CYCLES"))
    a, b = block_means(ours, 4).mean(-1), block_means(theirs, 4).mean(-1)
    off = np.abs(a / b - 1.0)
    bump = next(n for n in bpy.data.materials["Bumped"].node_tree.nodes if n.type == "BUMP")
    if bump.inputs.get("Filter Width") is not None:
        assert off.mean() < 0.006 and np.percentile(off, 95) < 0.015 and off.max() < 0.04, (off.mean(), off.max())
    else:
        # Blenders before the Filter Width input difference the height a pixel's footprint ahead (3 cm here,
        # against a half-texel's 4 mm): 1.4 to 1.5% apart on average in 4.2
        assert off.mean() < 0.025 and np.percentile(off, 95) < 0.045 and off.max() < 0.08, (off.mean(), off.max())
    flat = np.cos(np.radians(35.0)) * 0.8 * 2.0 / np.pi
    assert np.abs(b / flat - 1.0).max() > 0.1
