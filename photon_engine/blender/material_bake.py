"""Inputs of a material that Photon Map does not read node by node (a procedural texture, a node it does not
evaluate), baked by Cycles at export into an image on the object's active UV map: the image is then read
like any image texture on that input.

Cycles' Emit bake does the work: the input's node chain is routed for the bake into an Emission shader at
the material's output, an Image Texture node holding a new float image is made the active node, and the
object is baked. A number comes out as a grey of its value (Blender's conversion of a
number to a colour), which reads back as that number. The bake runs in a scene of its own that holds the
object alone (so that the user's selection, render settings and the render under way are left alone);
everything added is removed and everything changed restored whether the bake works or not.

A bake is kept while the material's nodes, the object's mesh and the size stay the same, so that the
frames of an animation bake once.
"""

import bpy
import numpy as np

from .nodes.sockets import output_node
from .world_bake import signature

_BAKED = {}
_KEEP = 16
_KEEP_BYTES = 256 * 2 ** 20     # and no more than this many bytes of them
# Texels the bake extends each UV island by, so that lookups between texels at an island's edge do not
# reach the image's empty background.
MARGIN = 4
SAMPLES = 4


class BakeError(RuntimeError):
    """Why an input could not be baked (a sentence)."""


def refusal():
    """A BakeError saying why no input can be baked in this process, or None when bakes can run. In Blender's
    window a render runs in a thread of its own while the interface goes on drawing the scene: a bake there
    (which adds a scene, images and nodes for a moment) is not safe."""
    if bpy.app.background:
        return None
    return BakeError("Cycles bakes these only in a background render, from the command line")


def bake_input(obj, material, socket, width, frame=None):
    """(pixels (width, width, 3) float32 linear, rows from the bottom; the UV map's name) of input `socket`
    (of the original `material`'s tree) baked on original object `obj` at `frame` (None: the bake scene's
    first). Raises BakeError."""
    if obj.type != "MESH" or obj.data is None:
        raise BakeError(f"'{obj.name}' is not a mesh object, which Cycles bakes")
    layers = obj.data.uv_layers
    if len(layers) == 0 or layers.active is None:
        raise BakeError(f"object '{obj.name}' has no UV map to bake into")
    width = int(width)
    key = (signature(material), obj.name_full, _mesh_digest(obj.data, layers.active), socket.node.name,
           socket.identifier, width, frame)
    if key not in _BAKED:
        pixels = _bake(obj, material, socket, width, frame)
        while _BAKED and (len(_BAKED) >= _KEEP or sum(p.nbytes for p in _BAKED.values()) + pixels.nbytes
                          > _KEEP_BYTES):
            _BAKED.pop(next(iter(_BAKED)))
        _BAKED[key] = pixels
    return _BAKED[key], layers.active.name


def _mesh_digest(mesh, layer):
    """A digest of what a bake on `mesh` depends on besides the material: its vertices (Generated and
    Object coordinates) and the UV map it bakes into."""
    import hashlib
    h = hashlib.sha1(mesh.name_full.encode())
    for data, attribute, count in ((mesh.vertices, "co", 3 * len(mesh.vertices)),
                                   (layer.data, "uv", 2 * len(layer.data))):
        values = np.empty(count, np.float32)
        data.foreach_get(attribute, values)
        h.update(values.tobytes())
    return h.hexdigest()


def _bake(obj, material, socket, width, frame):
    tree = material.node_tree
    output = output_node(tree, "OUTPUT_MATERIAL")
    if output is None or not socket.is_linked:
        raise BakeError("nothing to bake")
    source = socket.links[0].from_socket
    undo = []
    image = bpy.data.images.new(".Photon Map bake", width, width, alpha=False, float_buffer=True)
    spare = None
    try:
        # the input's chain into an Emission shader at the output
        emission = tree.nodes.new("ShaderNodeEmission")
        undo.append(lambda: tree.nodes.remove(emission))
        surface = output.inputs["Surface"]
        before = surface.links[0].from_socket if surface.is_linked else None
        tree.links.new(source, emission.inputs["Color"])
        tree.links.new(emission.outputs["Emission"], surface)
        undo.append(lambda: tree.links.new(before, surface) if before is not None else
                    [tree.links.remove(link) for link in surface.links])
        # the image as the active node of this material; the object's other materials bake into a spare
        # image of one texel
        spare = bpy.data.images.new(".Photon Map bake (other materials)", 1, 1, alpha=False, float_buffer=True)
        for slot_material in {s.material for s in obj.material_slots if s.material is not None} | {material}:
            _activate_image(slot_material.node_tree, image if slot_material == material else spare, undo)
        # Cycles, in a scene of its own that holds the object alone, selected and active (a bake in the
        # scene being rendered would run into that render)
        bake_scene = bpy.data.scenes.new(".Photon Map bake")
        undo.append(lambda: bpy.data.scenes.remove(bake_scene))
        bake_scene.render.engine = "CYCLES"
        bake_scene.cycles.device = "CPU"
        bake_scene.cycles.samples = SAMPLES
        if frame is not None:
            bake_scene.frame_set(int(frame))
        bake_scene.collection.objects.link(obj)
        undo.append(lambda: bake_scene.collection.objects.unlink(obj))
        layer = bake_scene.view_layers[0]
        unselectable = obj.hide_select
        undo.append(lambda: setattr(obj, "hide_select", unselectable))
        obj.hide_select = False
        obj.select_set(True, view_layer=layer)
        layer.objects.active = obj
        with bpy.context.temp_override(scene=bake_scene, view_layer=layer, active_object=obj, object=obj,
                                       selected_objects=[obj], selected_editable_objects=[obj]):
            result = bpy.ops.object.bake(type="EMIT", margin=MARGIN, use_clear=True, target="IMAGE_TEXTURES")
        if "FINISHED" not in result:
            raise BakeError("Cycles did not bake it")
        pixels = np.empty(width * width * 4, np.float32)
        image.pixels.foreach_get(pixels)
        rgb = pixels.reshape(width, width, 4)[..., :3]
        return np.ascontiguousarray(np.nan_to_num(rgb, nan=0.0, posinf=0.0, neginf=0.0), np.float32)
    except BakeError:
        raise
    except Exception as error:         # (Cycles disabled, a context the operator refuses: the render goes on)
        raise BakeError(str(error).strip().splitlines()[-1] if str(error).strip() else "the bake failed") from error
    finally:
        for step in reversed(undo):
            step()
        bpy.data.images.remove(image)
        if spare is not None:
            bpy.data.images.remove(spare)


def _activate_image(tree, image, undo):
    """An Image Texture node of `image` made the active node of `tree` (Cycles bakes into the active node's
    image), undone by `undo`."""
    if tree is None:
        return
    node = tree.nodes.new("ShaderNodeTexImage")
    node.image = image
    active = tree.nodes.active
    tree.nodes.active = node

    def remove():
        tree.nodes.remove(node)
        if active is not None:
            tree.nodes.active = active
    undo.append(remove)
