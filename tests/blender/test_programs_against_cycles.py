"""Shader programs against Cycles: the input nodes a program reads at a hit (Texture Coordinate, Geometry,
Object Info, attributes, Fresnel, Layer Weight, Light Path), each through an Emission shader, pixel by pixel;
a bump whose height a node graph gives; and the same image whether Cycles could bake or not (the window
and the viewport never bake)."""

import math

import numpy as np
import pytest

import blend
import node_grid

pytestmark = [pytest.mark.blender]


def _show(nodes, links, socket):
    return socket


def _grid_with(bpy, make, size=12, **kwargs):
    """A grid scene whose Emission shows make(nodes, links, vector)."""
    return node_grid.grid(bpy, make, size=size, **kwargs)


def _agree(bpy, scene, tmp_path, name, tolerance=1e-4, mask=None):
    theirs = node_grid.cycles(bpy, scene, tmp_path, f"{name}_cycles")
    ours = node_grid.ours(bpy, scene, tmp_path, f"{name}_ours")
    error = node_grid.relative_error(ours, theirs)
    if mask is not None:
        error = error[mask]
    assert error.max() < tolerance, (name, float(error.max()), theirs[..., 0], ours[..., 0])
    return theirs, ours


def test_texture_coordinates_and_geometry_give_cycles_values(bpy, tmp_path):
    """Generated, Object, UV, Normal, Camera and Reflection coordinates, and Geometry's Position, Normal,
    True Normal, Incoming and Backfacing, on a plane moved, turned and scaled away from the world's axes (so that object and world
    spaces differ), each pixel within 1e-4 of Cycles."""
    outputs = [("ShaderNodeTexCoord", "Generated"), ("ShaderNodeTexCoord", "Object"), ("ShaderNodeTexCoord", "UV"),
               ("ShaderNodeTexCoord", "Normal"), ("ShaderNodeTexCoord", "Camera"),
               ("ShaderNodeTexCoord", "Reflection"), ("ShaderNodeNewGeometry", "Position"),
               ("ShaderNodeNewGeometry", "Normal"), ("ShaderNodeNewGeometry", "True Normal"),
               ("ShaderNodeNewGeometry", "Incoming"), ("ShaderNodeNewGeometry", "Backfacing")]
    scene = _grid_with(bpy, lambda nodes, links, vector: vector, size=10, low=(0.2, -0.4), span=1.0)
    plane = bpy.data.objects["Grid"]
    plane.data.uv_layers.new(name="UVMap")
    plane.location = (0.3, -0.2, 0.1)
    plane.rotation_euler = (0.0, 0.0, math.radians(20.0))
    plane.scale = (1.3, 1.3, 1.0)
    tree = bpy.data.materials["Grid"].node_tree
    emission = next(n for n in tree.nodes if n.type == "EMISSION")
    for kind, output in outputs:
        node = tree.nodes.new(kind)
        tree.links.new(node.outputs[output], emission.inputs["Color"])
        # pixels whose 3 x 3 neighbourhood is all plane (the plane's edge is not on the pixel grid)
        theirs = node_grid.cycles(bpy, scene, tmp_path, f"{output}_c")
        ours = node_grid.ours(bpy, scene, tmp_path, f"{output}_o")
        inside = _inside(bpy, scene, tmp_path)
        assert inside.sum() > 20
        assert_at_sample_points(ours, theirs, inside, (kind, output))
        tree.nodes.remove(node)


def assert_at_sample_points(ours, theirs, where, what):
    """Each pixel where `where` holds within what the two engines' sample points can make of a value that
    varies across the image: both put a pixel's one sample within 0.005 px of its centre (a pixel filter
    of 0.01 px), so their values differ by at most a hundredth of the change to the next pixel (twice
    that is allowed), on top of 1e-4 of the value."""
    step = np.zeros(theirs.shape[:2])
    for axis in (0, 1):
        change = np.abs(np.diff(theirs, axis=axis)).max(axis=-1)
        pad = [(0, 0), (0, 0)]
        pad[axis] = (1, 0)
        step = np.maximum(step, np.pad(change, pad))
        pad[axis] = (0, 1)
        step = np.maximum(step, np.pad(change, pad))
    allowed = 0.02 * step + 1e-4 * np.abs(theirs).max(axis=-1) + 1e-6
    excess = np.abs(ours - theirs).max(axis=-1) - allowed
    assert excess[where].max() <= 0.0, (what, float(excess[where].max()))


_INSIDE = {}


def _inside(bpy, scene, tmp_path):
    """Pixels whose 3 x 3 neighbourhood Cycles sees all on the plane (the first grid's; kept for the rest)."""
    if "mask" not in _INSIDE:
        _INSIDE["mask"] = _white_inside(bpy, scene, tmp_path, "plane")
    return _INSIDE["mask"]


def test_fresnel_and_layer_weight_give_cycles_values_on_a_grid_of_their_inputs(bpy, tmp_path):
    """Fresnel (IOR) and Layer Weight (Blend; Fresnel and Facing) on a plane turned 50 degrees from the view,
    their inputs from the cell's coordinate: every pixel within 1e-4 of Cycles."""
    def fresnel(nodes, links, vector):
        separate = nodes.new("ShaderNodeSeparateXYZ")
        links.new(vector, separate.inputs[0])
        ior = nodes.new("ShaderNodeMath")
        ior.operation = "MULTIPLY_ADD"
        links.new(separate.outputs[0], ior.inputs[0])
        ior.inputs[1].default_value = 2.0
        ior.inputs[2].default_value = 1.0
        node = nodes.new("ShaderNodeFresnel")
        links.new(ior.outputs[0], node.inputs["IOR"])
        weight = nodes.new("ShaderNodeLayerWeight")
        links.new(separate.outputs[1], weight.inputs["Blend"])
        combine = nodes.new("ShaderNodeCombineXYZ")
        links.new(node.outputs[0], combine.inputs[0])
        links.new(weight.outputs["Fresnel"], combine.inputs[1])
        links.new(weight.outputs["Facing"], combine.inputs[2])
        return combine.outputs[0]
    _INSIDE.clear()
    scene = _grid_with(bpy, fresnel, size=10, low=(0.0, 0.0), span=1.0)
    camera = scene.camera
    camera.rotation_euler = (math.radians(50.0), 0.0, 0.0)
    camera.location = (0.5, 0.5 - 5.0 * math.sin(math.radians(50.0)), 5.0 * math.cos(math.radians(50.0)))
    camera.data.ortho_scale = 0.6
    theirs = node_grid.cycles(bpy, scene, tmp_path, "fresnel_c")
    ours = node_grid.ours(bpy, scene, tmp_path, "fresnel_o")
    inside = _inside(bpy, scene, tmp_path)
    assert inside.sum() > 20
    assert node_grid.relative_error(ours, theirs)[inside].max() < 1e-4
    # the back of the plane: Fresnel from inside (1 / IOR), Layer Weight's too
    camera.rotation_euler = (math.radians(180.0 - 50.0), 0.0, 0.0)
    camera.location = (0.5, 0.5 - 5.0 * math.sin(math.radians(50.0)), -5.0 * math.cos(math.radians(50.0)))
    _INSIDE.clear()
    theirs = node_grid.cycles(bpy, scene, tmp_path, "fresnel_back_c")
    ours = node_grid.ours(bpy, scene, tmp_path, "fresnel_back_o")
    inside = _inside(bpy, scene, tmp_path)
    assert inside.sum() > 20
    assert node_grid.relative_error(ours, theirs)[inside].max() < 1e-4


def _objects_scene(bpy, make_output):
    """Nine small planes sharing one mesh and one Emission material showing make_output's socket, each
    with its own location, colour, pass index and name (so its own Random), seen from above."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    material = bpy.data.materials.new("Info")
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    material.pass_index = 7
    tree = material.node_tree
    for node in list(tree.nodes):
        tree.nodes.remove(node)
    emission = tree.nodes.new("ShaderNodeEmission")
    tree.links.new(make_output(tree.nodes, tree.links), emission.inputs["Color"])
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(emission.outputs[0], out.inputs["Surface"])
    mesh = bpy.data.meshes.new("Tile")
    mesh.from_pydata([(-0.4, -0.4, 0.0), (0.4, -0.4, 0.0), (0.4, 0.4, 0.0), (-0.4, 0.4, 0.0)], [], [(0, 1, 2, 3)])
    mesh.materials.append(material)
    rng = np.random.default_rng(3)
    for i in range(9):
        tile = bpy.data.objects.new(f"Tile.{i:03d}", mesh)
        tile.location = (i % 3 - 1.0, i // 3 - 1.0, 0.1 * i)
        tile.color = (*rng.random(3), float(rng.random()))
        tile.pass_index = 10 + i
        scene.collection.objects.link(tile)
    camera = blend.add_camera(bpy, scene, location=(0.0, 0.0, 5.0), ortho_scale=3.0)
    camera.data.type = "ORTHO"
    camera.data.ortho_scale = 3.0
    world = bpy.data.worlds.new("Black")
    world.color = (0.0, 0.0, 0.0)
    scene.world = world
    scene.render.resolution_x = scene.render.resolution_y = 30
    scene.render.filter_size = 0.01
    scene.cycles.filter_width = 0.01
    scene.view_settings.view_transform = "Standard"
    return scene


def test_object_info_gives_each_object_what_cycles_gives_it(bpy, tmp_path):
    """Object Info's Location, Color, Alpha, Object Index, Material Index and Random on nine objects that
    share a mesh and a material: every pixel well inside a tile within 1e-4 of Cycles."""
    for output in ("Location", "Color", "Alpha", "Object Index", "Material Index", "Random"):
        def make(nodes, links, output=output):
            node = nodes.new("ShaderNodeObjectInfo")
            if output in ("Object Index", "Material Index"):
                scale = nodes.new("ShaderNodeMath")
                scale.operation = "MULTIPLY"
                links.new(node.outputs[output], scale.inputs[0])
                scale.inputs[1].default_value = 0.01
                return scale.outputs[0]
            return node.outputs[output]
        scene = _objects_scene(bpy, make)
        theirs = node_grid.cycles(bpy, scene, tmp_path, f"info_{output}_c")
        ours = node_grid.ours(bpy, scene, tmp_path, f"info_{output}_o")
        flat = _flat_interior(theirs)
        assert flat.sum() > 50
        error = node_grid.relative_error(ours, theirs)[flat]
        assert error.max() < 1e-4, (output, float(error.max()))


def _flat_interior(image):
    """Pixels whose 3 x 3 neighbourhood has the same non-black value."""
    h, w = image.shape[:2]
    near = np.stack([image[1 + dy:h - 1 + dy, 1 + dx:w - 1 + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
    flat = np.zeros((h, w), bool)
    flat[1:-1, 1:-1] = (np.abs(near - image[None, 1:-1, 1:-1]).max(axis=(0, -1)) < 1e-6) & \
        (np.abs(image[1:-1, 1:-1]).max(axis=-1) > 1e-4)
    return flat


def test_colour_attributes_and_uv_maps_are_read_as_cycles_reads_them(bpy, tmp_path):
    """A Color Attribute (per corner, bytes), an Attribute node on a float point attribute (Fac and Color),
    a named UV Map and an attribute no mesh has (0, as Cycles gives it): pixels within 1e-4 of Cycles where
    they are not on a triangle's edge."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = node_grid.grid(bpy, lambda nodes, links, vector: vector, size=12)
    plane = bpy.data.objects["Grid"]
    mesh = plane.data
    colours = mesh.color_attributes.new("Paint", "BYTE_COLOR", "CORNER")
    values = np.array([(0.9, 0.1, 0.2, 1.0), (0.1, 0.8, 0.3, 0.5), (0.2, 0.3, 0.9, 1.0), (1.0, 1.0, 0.1, 0.2)])
    colours.data.foreach_set("color", values.ravel())
    height = mesh.attributes.new("height", "FLOAT", "POINT")
    height.data.foreach_set("value", [0.1, 0.5, 0.9, 0.3])
    layer = mesh.uv_layers.new(name="Second")
    layer.data.foreach_set("uv", [0.2, 0.1, 0.9, 0.3, 0.7, 0.8, 0.1, 0.6])
    tree = bpy.data.materials["Grid"].node_tree
    emission = next(n for n in tree.nodes if n.type == "EMISSION")
    cases = []
    node = tree.nodes.new("ShaderNodeVertexColor")
    node.layer_name = "Paint"
    cases += [(node, "Color"), (node, "Alpha")]
    node = tree.nodes.new("ShaderNodeAttribute")
    node.attribute_name = "height"
    cases += [(node, "Fac"), (node, "Color")]
    node = tree.nodes.new("ShaderNodeUVMap")
    node.uv_map = "Second"
    cases += [(node, "UV")]
    node = tree.nodes.new("ShaderNodeAttribute")
    node.attribute_name = "nothing_has_this"
    cases += [(node, "Color")]
    for node, output in cases:
        tree.links.new(node.outputs[output], emission.inputs["Color"])
        theirs = node_grid.cycles(bpy, scene, tmp_path, f"{node.name}_{output}_c")
        ours = node_grid.ours(bpy, scene, tmp_path, f"{node.name}_{output}_o")
        # the diagonal between the plane's two triangles: a pixel's samples may fall on either
        i, j = np.meshgrid(np.arange(12), np.arange(12), indexing="ij")
        away = np.abs(i - j) > 1
        assert_at_sample_points(ours, theirs, away, (node.bl_idname, output))


def test_light_path_tells_the_camera_from_a_mirror(bpy, tmp_path):
    """An Emission of Light Path's Is Camera Ray and Is Glossy Ray, seen directly on a floor (1, 0) and in a
    mirror on a wall (0, 1), as Cycles renders them."""
    def make(nodes, links):
        path = nodes.new("ShaderNodeLightPath")
        combine = nodes.new("ShaderNodeCombineXYZ")
        links.new(path.outputs["Is Camera Ray"], combine.inputs[0])
        links.new(path.outputs["Is Glossy Ray"], combine.inputs[1])
        return combine.outputs[0]
    scene = _objects_scene(bpy, make)
    for name in [o.name for o in scene.objects if o.name.startswith("Tile")]:
        bpy.data.objects.remove(bpy.data.objects[name])
    glowing = bpy.data.materials["Info"]
    blend.add_plane(bpy, scene, name="Floor", size=1.4, material=glowing, location=(-0.8, 0.0, 0.0))
    wall = blend.add_plane(bpy, scene, name="Wall", size=4.0, material=glowing, location=(1.6, 0.0, 0.5))
    wall.rotation_euler = (0.0, math.radians(-90.0), 0.0)
    mirror = bpy.data.materials.new("Mirror")
    if bpy.app.version < (5, 0, 0):
        mirror.use_nodes = True
    glossy = mirror.node_tree.nodes.new("ShaderNodeBsdfGlossy")
    glossy.inputs["Roughness"].default_value = 0.0
    glossy.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    output = next(n for n in mirror.node_tree.nodes if n.type == "OUTPUT_MATERIAL")
    mirror.node_tree.links.new(glossy.outputs[0], output.inputs["Surface"])
    # turned so that rays from above leave along +x, towards the wall
    reflector = blend.add_plane(bpy, scene, name="Mirror", size=1.2, material=mirror, location=(0.7, 0.0, 0.0))
    reflector.rotation_euler = (0.0, math.radians(45.0), 0.0)
    scene.view_layers[0].use_pass_emit = True
    blend.use_cycles(scene, 1, bounces=2)
    theirs = blend.render_passes(bpy, scene, tmp_path / "path_c.exr", "CYCLES")["Combined"][..., :3]
    ours = node_grid.ours(bpy, scene, tmp_path, "path_o")
    flat = _flat_interior(theirs)
    assert flat.sum() > 10
    assert np.abs(ours - theirs).max(axis=-1)[flat].max() < 1e-4
    seen = theirs[flat]
    assert (seen[:, 0] > 0.5).any() and (seen[:, 1] > 0.5).any(), "both the floor and the wall's reflection are seen"


def test_a_procedural_material_exports_the_same_with_or_without_bakes(bpy):
    """The window and the viewport never bake: a graph of nodes the programs compute exports the same
    program either way, with no warning."""
    from photon_engine.blender.export import scene_from_depsgraph

    def graph(nodes, links, vector):
        separate = nodes.new("ShaderNodeSeparateXYZ")
        links.new(vector, separate.inputs[0])
        fresnel = nodes.new("ShaderNodeFresnel")
        product = nodes.new("ShaderNodeMath")
        product.operation = "MULTIPLY"
        links.new(separate.outputs[0], product.inputs[0])
        links.new(fresnel.outputs[0], product.inputs[1])
        return product.outputs[0]
    node_grid.grid(bpy, graph, size=8)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    baked, warnings = scene_from_depsgraph(depsgraph, bake=True)
    plain, plain_warnings = scene_from_depsgraph(depsgraph, bake=False)
    assert not warnings and not plain_warnings, (warnings, plain_warnings)
    assert baked.textures.programs() and plain.textures.programs()
    np.testing.assert_array_equal(baked.textures.code, plain.textures.code)
    np.testing.assert_array_equal(baked.textures.data, plain.textures.data)


@pytest.mark.parametrize("source, scale", [("Object", 1.0), ("UV", 0.5)])
def test_a_bump_whose_height_a_graph_gives_tilts_the_normal_as_cycles_does(bpy, tmp_path, source, scale):
    """A diffuse plane bumped by a height linear in x and y (a graph: Separate XYZ, Math) of its Object
    coordinates, or of its UV map (which runs 0..1 over the plane's 2 units: half the gradient): the shading
    normal in every pixel within 1e-5 of Cycles' and of the closed form, N - Distance x grad h blended by
    Strength."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    material = bpy.data.materials.new("Bumped")
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    tree = material.node_tree
    nodes, links = tree.nodes, tree.links
    principled = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
    nodes.remove(principled)
    diffuse = nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    output = next(n for n in nodes if n.type == "OUTPUT_MATERIAL")
    links.new(diffuse.outputs[0], output.inputs["Surface"])
    coordinates = nodes.new("ShaderNodeTexCoord")
    separate = nodes.new("ShaderNodeSeparateXYZ")
    links.new(coordinates.outputs[source], separate.inputs[0])
    height = nodes.new("ShaderNodeMath")
    height.operation = "MULTIPLY_ADD"
    links.new(separate.outputs[0], height.inputs[0])
    height.inputs[1].default_value = 0.6
    links.new(separate.outputs[1], height.inputs[2])
    bump = nodes.new("ShaderNodeBump")
    bump.inputs["Distance"].default_value = 0.8
    bump.inputs["Strength"].default_value = 0.7
    links.new(height.outputs[0], bump.inputs["Height"])
    links.new(bump.outputs[0], diffuse.inputs["Normal"])
    plane = blend.add_plane(bpy, scene, size=2.0, material=material)
    uv = plane.data.uv_layers.new(name="UVMap")
    for loop in plane.data.loops:          # 0..1 over the plane's 2 units
        x, y, _ = plane.data.vertices[loop.vertex_index].co
        uv.data[loop.index].uv = (x / 2.0 + 0.5, y / 2.0 + 0.5)
    blend.add_light(bpy, scene, "SUN", energy=3.0, angle=0.0)
    camera = blend.add_camera(bpy, scene, location=(0.0, 0.0, 5.0), ortho_scale=1.5)
    camera.data.type = "ORTHO"
    camera.data.ortho_scale = 1.5
    world = bpy.data.worlds.new("Black")
    world.color = (0.0, 0.0, 0.0)
    scene.world = world
    scene.render.filter_size = 0.01
    scene.cycles.filter_width = 0.01
    blend.use_cycles(scene, 1)
    blend.small_render(scene, 12, 12, samples=1)
    scene.view_layers[0].use_pass_normal = True
    # the Normal passes: both engines' shading normal at the first hit (their direct light differs by Cycles'
    # shadowing term for bumps, which Photon Map leaves out)
    theirs = blend.render_passes(bpy, scene, tmp_path / "bump_c.exr", "CYCLES")["Normal"][..., :3]
    ours = blend.render_passes(bpy, scene, tmp_path / "bump_o.exr")["Normal"][..., :3]
    gradient = scale * np.array([0.6, 1.0, 0.0])
    tilted = np.array([0.0, 0.0, 1.0]) - 0.8 * gradient
    tilted /= np.linalg.norm(tilted)
    expected = 0.3 * np.array([0.0, 0.0, 1.0]) + 0.7 * tilted
    expected /= np.linalg.norm(expected)
    assert np.abs(theirs - expected).max() < 1e-5, "Cycles' normal is the closed form's"
    assert np.abs(ours - theirs).max() < 1e-5


def test_an_emission_strength_that_nodes_give_multiplies_its_colour_as_in_cycles(bpy, tmp_path):
    """Emission Color from one graph and Strength from another (the cell's y and x): their product in every
    pixel within 1e-4 of Cycles."""
    made = {}

    def build(nodes, links, vector):
        separate = made["separate"] = nodes.new("ShaderNodeSeparateXYZ")
        links.new(vector, separate.inputs[0])
        combine = nodes.new("ShaderNodeCombineXYZ")
        links.new(separate.outputs[1], combine.inputs[0])
        combine.inputs[1].default_value = 0.5
        combine.inputs[2].default_value = 2.0
        return combine.outputs[0]
    scene = node_grid.grid(bpy, build, size=8, low=(0.1, 0.3), span=1.0)
    tree = bpy.data.materials["Grid"].node_tree
    emission = next(n for n in tree.nodes if n.type == "EMISSION")
    tree.links.new(made["separate"].outputs[0], emission.inputs["Strength"])
    _agree(bpy, scene, tmp_path, "strength")


def test_an_image_at_coordinates_a_graph_makes_is_looked_up_as_cycles_looks_it_up(bpy, tmp_path):
    """An Image Texture (a float image of 4 x 2 texels, Linear, Repeat) whose Vector comes from a Mapping
    turned about X (which the image slots cannot read: a program looks it up): every pixel within 1e-4 of
    Cycles."""
    colours = np.array([[(1.0, 0.2, 0.1), (0.1, 1.0, 0.2), (0.2, 0.1, 1.0), (1.0, 1.0, 1.0)],
                        [(0.0, 0.0, 0.0), (1.0, 0.8, 0.1), (0.1, 0.8, 1.0), (0.5, 0.5, 0.5)]], np.float32)
    pixels = np.concatenate([colours, np.ones((2, 4, 1), np.float32)], axis=-1)

    def build(nodes, links, vector):
        mapping = nodes.new("ShaderNodeMapping")
        mapping.inputs["Rotation"].default_value = (0.4, 0.0, 0.3)
        mapping.inputs["Scale"].default_value = (1.7, 1.3, 1.0)
        links.new(vector, mapping.inputs["Vector"])
        node = nodes.new("ShaderNodeTexImage")
        node.interpolation = "Linear"
        links.new(mapping.outputs[0], node.inputs["Vector"])
        return node.outputs["Color"]
    scene = node_grid.grid(bpy, build, size=12, low=(-0.3, -0.2), span=1.5)
    image = bpy.data.images.new("Texels", 4, 2, float_buffer=True)
    image.pixels.foreach_set(pixels.ravel())
    image.pack()
    bpy.data.materials["Grid"].node_tree.nodes["Image Texture"].image = image
    theirs, _ = _agree(bpy, scene, tmp_path, "image")
    assert theirs.std(axis=(0, 1)).min() > 0.05, "the texels differ across the grid: the comparison can fail"


def _noise_shared_by_three_slots(bpy):
    """A plane whose Principled BSDF takes its Base Color (through a Color Ramp), Roughness (through a Map
    Range) and bump height from one Noise texture."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    material = bpy.data.materials.new("Shared")
    if material.node_tree is None:
        material.use_nodes = True
    nodes, links = material.node_tree.nodes, material.node_tree.links
    bsdf = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
    noise = nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = 7.0
    ramp = nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (0.1, 0.5, 0.2, 1.0)
    links.new(noise.outputs["Fac"], ramp.inputs["Fac"])
    links.new(ramp.outputs["Color"], bsdf.inputs["Base Color"])
    rough = nodes.new("ShaderNodeMapRange")
    links.new(noise.outputs["Fac"], rough.inputs[0])
    rough.inputs[3].default_value, rough.inputs[4].default_value = 0.1, 0.8
    links.new(rough.outputs[0], bsdf.inputs["Roughness"])
    bump = nodes.new("ShaderNodeBump")
    bump.inputs["Distance"].default_value = 0.02
    links.new(noise.outputs["Fac"], bump.inputs["Height"])
    links.new(bump.outputs[0], bsdf.inputs["Normal"])
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    bpy.context.object.data.materials.append(material)
    bpy.ops.object.camera_add(location=(0.0, 0.0, 4.0))
    bpy.context.scene.camera = bpy.context.object


def _opcodes(code, start):
    from photon_engine.core.surfaces import programs
    found, pc = [], start + programs.HEADER
    while pc < start + code[start]:
        found.append(int(code[pc]))
        pc += 2 + int(code[pc + 1])
    return found


def test_slots_that_share_nodes_compute_them_once_and_shade_as_their_own_programs_do(bpy):
    """A Noise that drives the colour, the roughness and the bump of one material runs once in the
    material's program (each slot's own program holds its own copy); the hit's colour, roughness and bumped
    normal are those of the three programs run one by one, to the last bit."""
    from dataclasses import replace
    from photon_engine.blender import export
    from photon_engine.core import validate
    from photon_engine.core.rays.geometry import Geometry
    from photon_engine.core.scene.textures import PROGRAM
    from photon_engine.core.surfaces import nodes_noise, shading
    from photon_engine.core.surfaces.tables import Surfaces, scene_material_table
    _noise_shared_by_three_slots(bpy)
    scene, _ = export.scene_from_depsgraph(bpy.context.evaluated_depsgraph_get(), bake=False)
    scene, _ = validate(scene)
    m = scene.materials
    shared = int(m.program[0])
    slots = [int(m.texture[0]), int(m.roughness_texture[0]), int(m.normal_texture[0])]
    assert shared >= 0 and all(s >= 0 for s in slots)
    assert all(scene.textures.info[k, 5] == PROGRAM for k in [shared] + slots)
    starts = [int(scene.textures.info[k, 0]) for k in [shared] + slots]
    noise_ops = [_opcodes(scene.textures.code, s).count(nodes_noise.OP_NOISE) for s in starts]
    assert noise_ops == [1, 1, 1, 1], noise_ops

    geometry = Geometry(scene.positions, scene.triangles, scene.corner_normals)
    rng = np.random.default_rng(5)
    n = 2000
    origins = np.stack([rng.uniform(-0.9, 0.9, n), rng.uniform(-0.9, 0.9, n), np.ones(n)]).astype(np.float32)
    directions = np.tile(np.array([[0.0], [0.0], [-1.0]], np.float32), (1, n))
    hits = geometry.intersect(origins, directions, np.full(n, 10.0, np.float32))
    idx = np.flatnonzero(hits.hit).astype(np.int64)
    assert len(idx) == n

    def shade(materials):
        k = len(idx)
        out = Surfaces(*(np.empty((3, k), np.float32) for _ in range(3)), np.empty(k, bool), np.empty(k, np.int32),
                       *(np.empty((3, k), np.float32) for _ in range(3)), np.empty(k, np.float32))
        shading.surfaces(geometry.tables, scene_material_table(replace(scene, materials=materials)),
                         scene.material_index, hits, directions, idx, np.zeros(n, np.int64), out)
        return out

    together = shade(m)
    apart = shade(replace(m, program=np.full_like(m.program, -1)))
    for field in together._fields:
        assert np.array_equal(getattr(together, field), getattr(apart, field)), field
    # the graph does vary over the plane: colour, roughness and normal all differ between hits
    assert np.ptp(together.diffuse[1]) > 0.05 and np.ptp(together.roughness) > 0.05
    assert np.ptp(together.ns[0]) > 1e-3


def _white_inside(bpy, scene, tmp_path, name):
    """Pixels whose 3 x 3 neighbourhood Cycles sees all on the grid's object (a white Emission there, shown
    for the while in place of what the Emission shows)."""
    tree = bpy.data.materials["Grid"].node_tree
    emission = next(n for n in tree.nodes if n.type == "EMISSION")
    links = list(emission.inputs["Color"].links)
    source = links[0].from_socket if links else None
    for link in links:
        tree.links.remove(link)
    emission.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    white = node_grid.cycles(bpy, scene, tmp_path, f"{name}_white")[..., 0] > 0.999
    if source is not None:
        tree.links.new(source, emission.inputs["Color"])
    h, w = white.shape
    mask = np.zeros_like(white)
    mask[1:-1, 1:-1] = np.all([white[1 + dy:h - 1 + dy, 1 + dx:w - 1 + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)],
                              axis=0)
    return mask


def _grid_shape(bpy, vertices, faces):
    """The grid scene's object given another mesh (its material kept)."""
    mesh = bpy.data.meshes.new("Shape")
    mesh.from_pydata(vertices, [], faces)
    mesh.materials.append(bpy.data.materials["Grid"])
    bpy.data.objects["Grid"].data = mesh


def test_pointiness_and_random_per_island_give_cycles_values(bpy, tmp_path):
    """Geometry's Pointiness on a bumpy height field cut in two along a seam (its vertices there doubled, as
    Cycles welds them) and Random Per Island on 16 separate quads and a pair of joined ones, as the exporter
    computes them from the mesh: each pixel within 1e-4 of Cycles."""
    def show(name):
        def build(nodes, links, vector):
            return nodes.new("ShaderNodeNewGeometry").outputs[name]
        return build

    scene = _grid_with(bpy, show("Pointiness"), size=24, low=(0.0, 0.0), span=1.0)
    n = 9
    height = lambda x, y: 0.08 * math.sin(7.0 * x + 1.0) * math.cos(5.0 * y) + 0.03 * math.sin(23.0 * x * y)
    vertices, faces, index = [], [], {}
    for half, columns in ((0, range(0, n // 2 + 1)), (1, range(n // 2, n))):
        for i in columns:
            for j in range(n):
                x, y = -0.1 + 1.2 * i / (n - 1), -0.1 + 1.2 * j / (n - 1)
                index[half, i, j] = len(vertices)
                vertices.append((x, y, height(x, y)))
        for i in list(columns)[:-1]:
            for j in range(n - 1):
                faces.append((index[half, i, j], index[half, i + 1, j], index[half, i + 1, j + 1],
                              index[half, i, j + 1]))
    _grid_shape(bpy, vertices, faces)
    inside = _white_inside(bpy, scene, tmp_path, "pointiness")
    theirs = node_grid.cycles(bpy, scene, tmp_path, "pointiness_cycles")
    ours = node_grid.ours(bpy, scene, tmp_path, "pointiness_ours")
    assert inside.sum() > 300
    assert np.ptp(theirs[inside, 0]) > 0.05          # it varies: a constant would not pass
    assert_at_sample_points(ours, theirs, inside, "Pointiness")

    tree = bpy.data.materials["Grid"].node_tree
    geometry = next(node for node in tree.nodes if node.type == "NEW_GEOMETRY")
    emission = next(node for node in tree.nodes if node.type == "EMISSION")
    tree.links.new(geometry.outputs["Random Per Island"], emission.inputs["Color"])
    vertices, faces = [], []
    for i in range(4):
        for j in range(4):
            x, y = 0.25 * i + 0.02, 0.25 * j + 0.02
            if (i, j) == (3, 3):         # joined to its neighbour below by a shared edge: one island of two quads
                faces.append((faces[-1][3], len(vertices), len(vertices) + 1, faces[-1][2]))
                vertices += [(x, y + 0.21, 0.0), (x + 0.21, y + 0.21, 0.0)]
                continue
            base = len(vertices)
            vertices += [(x, y, 0.0), (x + 0.21, y, 0.0), (x + 0.21, y + 0.21, 0.0), (x, y + 0.21, 0.0)]
            faces.append((base, base + 1, base + 2, base + 3))
    _grid_shape(bpy, vertices, faces)
    inside = _white_inside(bpy, scene, tmp_path, "islands")
    theirs = node_grid.cycles(bpy, scene, tmp_path, "islands_cycles")
    ours = node_grid.ours(bpy, scene, tmp_path, "islands_ours")
    assert inside.sum() > 100
    assert len(np.unique(np.round(theirs[inside, 0], 5))) >= 12
    error = node_grid.relative_error(ours, theirs)[inside]
    assert error.max() < 1e-4, (float(error.max()), theirs[..., 0], ours[..., 0])


def test_flat_faces_and_tangents_give_cycles_values(bpy, tmp_path):
    """On a bumpy height field of quads that are not planar, its object turned and scaled unevenly: flat
    faces shade with each triangle's own normal, as in Cycles; and (the faces smooth) Geometry's Tangent and
    the Tangent node's radial tangents about X, Y and Z turn as normals do: each pixel within what the
    engines' sample points can make of it. A UV map's tangent is refused (it goes to the bake)."""
    def build(nodes, links, vector):
        return nodes.new("ShaderNodeNewGeometry").outputs["Tangent"]

    scene = _grid_with(bpy, build, size=20, low=(0.0, 0.0), span=1.0)
    n = 8
    height = lambda x, y: 0.1 * math.sin(5.0 * x + 0.5) * math.cos(4.0 * y + 0.3)
    vertices = [(-0.2 + 1.4 * i / (n - 1), -0.2 + 1.4 * j / (n - 1), 0.0) for i in range(n) for j in range(n)]
    vertices = [(x, y, height(x, y)) for x, y, _ in vertices]
    faces = [(i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1) for i in range(n - 1) for j in range(n - 1)]
    _grid_shape(bpy, vertices, faces)
    shape = bpy.data.objects["Grid"]
    shape.rotation_euler = (0.0, 0.0, math.radians(25.0))
    shape.scale = (1.2, 0.8, 1.5)
    shape.location = (0.1, -0.05, 0.0)
    inside = _white_inside(bpy, scene, tmp_path, "tangent")
    assert inside.sum() > 150
    tree = bpy.data.materials["Grid"].node_tree
    emission = next(node for node in tree.nodes if node.type == "EMISSION")
    geometry = next(node for node in tree.nodes if node.type == "NEW_GEOMETRY")

    # all faces flat: each triangle shades with its own normal, as in Cycles (these quads are not planar,
    # so their face's one normal would differ); compared inside the facets (a pixel on a facet's edge shows
    # either facet, as the two engines' sample points fall)
    tree.links.new(geometry.outputs["Normal"], emission.inputs["Color"])
    theirs = node_grid.cycles(bpy, scene, tmp_path, "flat_cycles")
    ours = node_grid.ours(bpy, scene, tmp_path, "flat_ours")
    padded = np.pad(theirs, ((1, 1), (1, 1), (0, 0)), mode="edge")
    facet = np.all([np.abs(padded[1 + dy:21 + dy, 1 + dx:21 + dx] - theirs).max(axis=-1) < 1e-5
                    for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1))], axis=0) & inside
    assert facet.sum() > 10
    assert node_grid.relative_error(ours, theirs)[facet].max() < 1e-4

    # smooth faces (continuous normals, and so continuous tangents) for the tangents
    for polygon in shape.data.polygons:
        polygon.use_smooth = True
    # where a radial tangent is well defined: its direction (from Cycles' own Generated coordinates, turned
    # as a normal is) not near the normal, whose cross product it is made from (near it, the 0.005 px
    # between the engines' sample points swings it a long way)
    coordinates = tree.nodes.new("ShaderNodeTexCoord")
    tree.links.new(coordinates.outputs["Generated"], emission.inputs["Color"])
    generated = node_grid.cycles(bpy, scene, tmp_path, "generated_cycles") - 0.5
    tree.links.new(geometry.outputs["Normal"], emission.inputs["Color"])
    normal = node_grid.cycles(bpy, scene, tmp_path, "normal_cycles")
    turn = np.linalg.inv(np.array(shape.matrix_world)[:3, :3]).T
    gx, gy, gz = generated[..., 0], generated[..., 1], generated[..., 2]
    zero = np.zeros_like(gx)
    radial = {"X": np.stack([zero, -gz, gy], -1), "Y": np.stack([-gz, zero, gx], -1), "Z": np.stack([-gy, gx, zero], -1)}

    def defined(axis):
        t = radial[axis] @ turn.T
        t /= np.maximum(np.linalg.norm(t, axis=-1, keepdims=True), 1e-12)
        return inside & (np.linalg.norm(np.cross(t, normal), axis=-1) > 0.3)

    tree.links.new(geometry.outputs["Tangent"], emission.inputs["Color"])
    node = tree.nodes.new("ShaderNodeTangent")
    for what in ("geometry", "X", "Y", "Z"):
        if what != "geometry":
            node.direction_type = "RADIAL"
            node.axis = what
            tree.links.new(node.outputs["Tangent"], emission.inputs["Color"])
        where = defined("Z" if what == "geometry" else what)
        assert where.sum() > 100, what
        theirs = node_grid.cycles(bpy, scene, tmp_path, f"tangent_{what}_cycles")
        ours = node_grid.ours(bpy, scene, tmp_path, f"tangent_{what}_ours")
        assert np.abs(theirs[where]).max() > 0.3, what        # a tangent, not zeros
        assert_at_sample_points(ours, theirs, where, what)
    node.direction_type = "UV_MAP"
    tree.links.new(node.outputs["Tangent"], emission.inputs["Color"])
    from photon_engine.blender.graph.compiler import Unsupported, compile_socket
    with pytest.raises(Unsupported, match="UV map"):
        compile_socket(emission.inputs["Color"], "Grid", [])


def test_a_node_whose_cycles_changed_is_named_in_an_older_blender(bpy, monkeypatch):
    """Programs compute nodes as Blender 5.2's Cycles does; in a Blender whose Cycles computed one otherwise
    (here a Noise texture in Blender 4.5), a warning names the material, the node and the Blender its values
    come from; in Blender 5.2, none."""
    from photon_engine.blender.export import scene_from_depsgraph
    from photon_engine.blender.graph import compiler

    def graph(nodes, links, vector):
        noise = nodes.new("ShaderNodeTexNoise")
        noise.name = "Clouds"
        links.new(vector, noise.inputs["Vector"])
        return noise.outputs["Fac"]
    node_grid.grid(bpy, graph, size=4)
    depsgraph = bpy.context.evaluated_depsgraph_get()

    def named():
        _, warnings = scene_from_depsgraph(depsgraph, bake=False)
        return [w for w in warnings if "'Clouds'" in w and "Blender 5.1" in w and "Material 'Grid'" in w], warnings
    # this Blender: named where its Cycles is older than 5.1 (./dev test-blender 4.5), else not
    found, warnings = named()
    assert bool(found) == (bpy.app.version < (5, 1, 0)), warnings
    monkeypatch.setattr(compiler, "blender_version", lambda: (4, 5, 3))
    found, warnings = named()
    assert found, warnings
    monkeypatch.setattr(compiler, "blender_version", lambda: (5, 2, 0))
    found, warnings = named()
    assert not found and not [w for w in warnings if "Cycles differs" in w], warnings


def test_voronoi_cells_are_hashed_as_the_running_blender_hashes_them(bpy, monkeypatch):
    """A Voronoi texture's program hashes its cells' integer coordinates from Blender 5.0 on and their float32
    bits before (./dev test-blender 4.5 compares those with that Blender's Cycles), and names nothing."""
    from photon_engine.blender.export import scene_from_depsgraph
    from photon_engine.blender.graph import compiler
    from photon_engine.core.surfaces import nodes_voronoi as nv

    def graph(nodes, links, vector):
        voronoi = nodes.new("ShaderNodeTexVoronoi")
        links.new(vector, voronoi.inputs["Vector"])
        return voronoi.outputs["Distance"]
    node_grid.grid(bpy, graph, size=4)
    depsgraph = bpy.context.evaluated_depsgraph_get()

    def hashing():
        scene, warnings = scene_from_depsgraph(depsgraph, bake=False)
        assert not warnings, warnings
        code = scene.textures.code
        start = int(scene.textures.info[0, 0])
        pc = start + 6
        while code[pc] != nv.OP_VORONOI:
            pc += 2 + int(code[pc + 1])
        return int(code[pc + 2 + int(code[pc + 1]) - 1])
    assert hashing() == (nv.INTEGER_CELLS if bpy.app.version >= (5, 0, 0) else nv.FLOAT_CELLS)
    monkeypatch.setattr(compiler, "blender_version", lambda: (4, 5, 3))
    assert hashing() == nv.FLOAT_CELLS
    monkeypatch.setattr(compiler, "blender_version", lambda: (5, 2, 0))
    assert hashing() == nv.INTEGER_CELLS
