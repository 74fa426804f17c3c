"""What a scene holds that Photon Map does not render is named in a warning (and the Last Render panel)."""

import types

import pytest

import blend

pytestmark = pytest.mark.blender

def export(bpy):
    from photon_engine.blender import export as module
    return module.scene_from_depsgraph(bpy.context.evaluated_depsgraph_get(), bake=False)


def warned(warnings, *words):
    """The warnings that hold every one of `words`."""
    return [w for w in warnings if all(word in w for word in words)]


def material_of(bpy, name, node_type, **inputs):
    """A material of one shader node of `node_type` on the Material Output's Surface."""
    import make_samples
    return make_samples.node_material(name, node_type, **inputs)


def small_box(bpy, seed=0):
    import make_samples
    scene = make_samples.cornell_box(resolution=24)
    scene.photon_map.samples = 2
    scene.photon_map.global_photons = 5_000
    scene.photon_map.caustic_photons = 1_000
    scene.photon_map.final_gather_rays = 2
    scene.photon_map.seed = seed
    return scene


def test_the_cornell_box_sample_exports_without_a_warning(bpy):
    small_box(bpy)
    _, warnings = export(bpy)
    assert warnings == []


@pytest.mark.parametrize("name", ["cornell_spheres", "metal_ring", "textured_box", "glass_in_hdri",
                                  "window_room", "depth_of_field", "fog_shaft", "volume_caustic"])
def test_the_samples_hold_nothing_that_is_not_rendered(bpy, name):
    from conftest import sample_path
    from photon_engine.blender.export.unsupported import MESSAGES
    bpy.ops.wm.open_mainfile(filepath=sample_path(name))
    _, warnings = export(bpy)
    openings = [message.split("{")[0] for message in MESSAGES.values()]
    assert not [w for w in warnings if any(w.startswith(opening) for opening in openings)]


def test_hair_particles_are_named_and_instanced_particles_are_drawn(bpy):
    scene = small_box(bpy)
    floor = bpy.data.objects["Floor"]
    hair = floor.modifiers.new("Fur", "PARTICLE_SYSTEM").particle_system
    hair.name = "Fur"
    hair.settings.type = "HAIR"
    hair.settings.count = 50
    plain_scene, warnings = export(bpy)
    assert warned(warnings, "no particle hair", "'Floor' (particle system 'Fur')")
    # hair rendered as objects comes through the depsgraph as instances: drawn, not warned about
    hair.settings.render_type = "OBJECT"
    hair.settings.instance_object = bpy.data.objects["Short Box"]
    core_scene, warnings = export(bpy)
    assert not warned(warnings, "hair")
    # the box's mesh held once more, drawn by 50 instances
    assert len(core_scene.triangles) == len(plain_scene.triangles) + 12 and len(core_scene.instances) == 50
    assert len(core_scene.flattened().triangles) == len(plain_scene.triangles) + 50 * 12


def test_motion_blur_is_named(bpy):
    scene = small_box(bpy)
    scene.render.use_motion_blur = True
    _, warnings = export(bpy)
    assert warned(warnings, "Motion Blur is on")


@pytest.mark.parametrize("kind", ["volumes", "hair_curves", "pointclouds"])
def test_volume_curves_and_point_cloud_objects_are_named(bpy, kind):
    scene = small_box(bpy)
    data = getattr(bpy.data, kind, None)
    if data is None:
        pytest.skip(f"this Blender has no bpy.data.{kind}")
    obj = bpy.data.objects.new(f"Odd {kind}", data.new(kind))
    scene.collection.objects.link(obj)
    _, warnings = export(bpy)
    # (a Volume object is read from the file it loads: this one has none)
    words = {"volumes": "its grids are not in a file Photon Map can read",
             "hair_curves": "no Curves objects", "pointclouds": "no Point Cloud objects"}[kind]
    assert warned(warnings, words, f"'Odd {kind}'")


def test_subsurface_scattering_is_named_with_its_material(bpy):
    scene = small_box(bpy)
    principled = material_of(bpy, "Skin", "ShaderNodeBsdfPrincipled", **{"Subsurface Weight": 0.5})
    node = material_of(bpy, "Wax", "ShaderNodeSubsurfaceScattering")
    bpy.data.objects["Tall Box"].data.materials[0] = principled
    bpy.data.objects["Short Box"].data = bpy.data.objects["Short Box"].data.copy()
    bpy.data.objects["Short Box"].data.materials[0] = node
    _, warnings = export(bpy)
    assert warned(warnings, "'Skin'", "Subsurface")
    assert warned(warnings, "'Wax'", "Subsurface")


def test_displacement_holdouts_ray_visibility_and_light_settings_are_named(bpy):
    scene = small_box(bpy)
    material = bpy.data.materials["White"]
    bump = material.node_tree.nodes.new("ShaderNodeDisplacement")
    material.node_tree.links.new(bump.outputs[0], material.node_tree.get_output_node("CYCLES").inputs["Displacement"])
    material.displacement_method = "DISPLACEMENT"       # (Bump Only, the default, is read as a bump)
    bpy.data.objects["Tall Box"].is_holdout = True
    bpy.data.objects["Short Box"].is_shadow_catcher = True
    bpy.data.objects["Left Wall"].visible_shadow = False
    light = bpy.data.objects["Area Light"]
    light.data.use_shadow = False
    linked = bpy.data.collections.new("Lit")
    light.light_linking.receiver_collection = linked
    _, warnings = export(bpy)
    assert warned(warnings, "Displacement", "'White'")
    assert warned(warnings, "holdout", "'Tall Box'")
    assert warned(warnings, "shadow catcher", "'Short Box'")
    assert warned(warnings, "Ray Visibility", "'Left Wall' (shadow)")
    assert warned(warnings, "Cast Shadow", "'Area Light'")
    assert warned(warnings, "Light Linking", "'Area Light' (light linking to 'Lit')")


def test_a_long_list_names_a_few_and_counts_the_rest(bpy):
    scene = small_box(bpy)
    for i in range(7):
        obj = bpy.data.objects.new(f"Fur {i}", bpy.data.hair_curves.new(f"Fur {i}"))
        scene.collection.objects.link(obj)
    _, warnings = export(bpy)
    (message,) = warned(warnings, "no Curves objects")
    assert "'Fur 0', 'Fur 1', 'Fur 2' and 4 more" in message


def test_text_curves_and_metaballs_are_drawn_once(bpy, empty_blend):
    """Blender evaluates them into meshes that the depsgraph gives as instances of them; the objects
    themselves are not drawn a second time."""
    scene = empty_blend
    bpy.ops.object.text_add()
    text = bpy.context.active_object
    text.data.materials.append(blend.diffuse_material(bpy, "Red", (0.8, 0.1, 0.1)))
    blend.add_camera(bpy, scene)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    mesh = text.evaluated_get(depsgraph).to_mesh()
    mesh.calc_loop_triangles()
    expected = len(mesh.loop_triangles)
    text.evaluated_get(depsgraph).to_mesh_clear()
    core_scene, warnings = export(bpy)
    assert expected > 0 and len(core_scene.triangles) == expected
    assert list(core_scene.object_names) == ["Text"]
    assert core_scene.materials.names[int(core_scene.material_index[0])] == "Red"


class Labels:
    """Stands in for a panel's layout: records the labels it draws, in order, and its layout panels."""

    def __init__(self):
        self.labels, self.panels = [], []

    def column(self, **kwargs):
        return self

    def panel(self, idname, default_closed=False):
        self.panels.append(idname)
        return self, self

    def label(self, text="", icon="NONE"):
        self.labels.append((text, icon))


def test_the_last_render_panel_lists_every_warning_over_lines_that_fit_it(bpy, empty_blend):
    import blf
    from photon_engine.blender import ui
    from photon_engine.blender.engine import LAST_RENDER
    scene = empty_blend
    long = ("Photon Map renders no Volume objects; left out: " + ", ".join(f"'Cloud {i}'" for i in range(3))
            + " and 40 more, " * 6).strip()
    warnings = [long, "Motion Blur is on (Render Properties); Photon Map renders every object where it is at the "
                "frame, without blur", "short"]
    LAST_RENDER[(scene.name, scene.view_layers[0].name)] = {"warnings": warnings, "notes": [], "summary": "32 x 32",
                                                            "error": "", "stats": {}}
    try:
        for region_width in (300, 900):
            layout = Labels()
            context = types.SimpleNamespace(scene=scene, view_layer=scene.view_layers[0],
                                            region=types.SimpleNamespace(width=region_width))
            ui.RENDER_PT_photon_map_last_render.draw(types.SimpleNamespace(layout=layout), context)
            pixels, size = ui.label_width(context)
            blf.size(0, size)
            assert max(blf.dimensions(0, text)[0] for text, _ in layout.labels) <= pixels
            assert layout.labels[0] == ("32 x 32", "INFO")
            assert layout.labels[1] == ("Warnings (3)", "ERROR") and layout.panels
            # each warning opens with the icon, its lines joined give it back whole
            drawn, lines = [], layout.labels[2:]
            for text, icon in lines:
                if icon == "ERROR":
                    drawn.append(text)
                else:
                    assert icon == "BLANK1"
                    drawn[-1] += " " + text
            assert drawn == warnings
            assert len(lines) > len(warnings)   # the long one took several lines
    finally:
        LAST_RENDER.clear()
