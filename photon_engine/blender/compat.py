"""What differs between the Blender versions the engine supports (4.2 LTS to 5.3): one function per difference.

Each function tests for the API it needs rather than for a version number,
so that a point release that back-ports an API keeps working.
"""

import bpy

VERSION = bpy.app.version


def compositor_tree(scene, create=True):
    """The scene's compositing node tree; with `create`, one is made (and switched on) when the scene has none.

    Blender 5.3 composites with a stack of effects, each with a node group
    (scene.compositor_effects; scene.compositing_node_group, the active
    effect's group, is deprecated there and goes in 6.0); 5.0 to 5.2 with one
    node group that the scene points at (scene.compositing_node_group, empty
    when new); before 5.0 the scene owns its tree (scene.node_tree, made with
    Render Layers and Composite nodes when scene.use_nodes is first switched
    on).
    """
    if hasattr(scene, "compositor_effects"):
        effect = scene.compositor_effects.active
        if effect is None:
            if not create:
                return None
            effect = scene.compositor_effects.new(name="Compositing")
        if effect.node_group is None and create:
            effect.node_group = bpy.data.node_groups.new(f"{scene.name} Compositing", "CompositorNodeTree")
        return effect.node_group
    if hasattr(scene, "compositing_node_group"):
        tree = scene.compositing_node_group
        if tree is None and create:
            tree = bpy.data.node_groups.new(f"{scene.name} Compositing", "CompositorNodeTree")
            scene.compositing_node_group = tree
        return tree
    if create and not scene.use_nodes:
        scene.use_nodes = True
    return scene.node_tree


def set_file_format(image_settings, file_format):
    """image_settings.file_format = file_format ('OPEN_EXR_MULTILAYER', 'OPEN_EXR', 'PNG', ...).

    Blender 5.0 first needs the media type, which is where a multilayer EXR is
    told apart from a single-layer image; before 5.0 there is no media type.
    """
    if hasattr(image_settings, "media_type"):
        image_settings.media_type = "MULTI_LAYER_IMAGE" if file_format == "OPEN_EXR_MULTILAYER" else "IMAGE"
    image_settings.file_format = file_format


def corner_normals(mesh, out):
    """Fill `out`, a float32 array of len(mesh.loops) * 3, with the mesh's corner (split) normals.

    Blender 4.1 and later compute them on demand as mesh.corner_normals
    (smooth, flat and custom alike); before, calc_normals_split() stored them
    in the loops.
    """
    if hasattr(mesh, "corner_normals"):
        mesh.corner_normals.foreach_get("vector", out)
    else:
        mesh.calc_normals_split()
        mesh.loops.foreach_get("normal", out)
    return out


_exit_hooked = []


def unregister_before_exit(unregister):
    """Have the bpy module run `unregister` when Python exits.

    Blender as a Python module (no binary: bpy.app.binary_path is empty)
    crashes at exit in 4.2 and hangs at exit in 4.5 while a RenderEngine
    subclass is still registered; nothing disables add-ons there before
    Blender's own exit handler runs. That handler was registered when bpy was
    imported, before this one, so this one runs first. A Blender binary
    disables its add-ons itself and needs nothing.
    """
    if bpy.app.binary_path or _exit_hooked:
        return
    import atexit
    atexit.register(unregister)
    _exit_hooked.append(unregister)


def exit_before_finalizing(code):
    """End the process now with exit `code` where Blender cannot be finalized; return elsewhere.

    Blender 4.2 as a Python module crashes (SIGSEGV) while Python shuts
    down once any property has a Python update callback (the engine's pass
    switches have), whether or not it was unregistered; 4.5 and 5.0 do not.
    There the process ends without Python's finalization, after flushing
    what it printed: everything the engine writes is closed by then.
    """
    if bpy.app.binary_path or VERSION >= (4, 5, 0):
        return
    import os
    import sys
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    os._exit(code)


# Blender before 4.5 writes Cycles' light passes into a multilayer EXR under short names.
_SHORT_PASS_NAMES = {
    "DiffDir": "Diffuse Direct", "DiffInd": "Diffuse Indirect", "DiffCol": "Diffuse Color",
    "GlossDir": "Glossy Direct", "GlossInd": "Glossy Indirect", "GlossCol": "Glossy Color",
    "TransDir": "Transmission Direct", "TransInd": "Transmission Indirect", "TransCol": "Transmission Color",
    "VolumeDir": "Volume Direct", "VolumeInd": "Volume Indirect", "Emit": "Emission", "Env": "Environment",
}


def standard_pass_names(passes):
    """{pass name: image} read from an EXR, with the short names of older Blenders replaced by the long ones."""
    return {_SHORT_PASS_NAMES.get(name, name): image for name, image in passes.items()}


def has_property(struct, name):
    """Whether a Blender type (bpy.types.PointLight, ...) has the property `name` in this version."""
    return name in struct.bl_rna.properties


def uses_nodes(datablock):
    """Whether a material, world or light renders with its node tree.

    Blender 5.0 always does (use_nodes is deprecated there, and warns when
    read); before, use_nodes switches the tree on.
    """
    return VERSION >= (5, 0) or bool(getattr(datablock, "use_nodes", False))
