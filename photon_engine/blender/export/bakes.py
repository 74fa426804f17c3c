"""The inputs of the surfaces' materials that Photon Map does not read node by node, baked by Cycles on each
object before anything evaluated is read (material_bake)."""

from ..materials import Reading, material_row
from .meshes import SURFACE_TYPES


def bake_inputs(depsgraph):
    """{(material name, node name, input identifier, object name): (pixels, UV map name) or the BakeError}
    for every input of the materials of the depsgraph's surface objects that Photon Map does not read node
    by node, baked by Cycles on each object (material_bake) at the scene's Bake Resolution; {} when it is
    0. The materials are read from their originals, without their images' pixels."""
    scene = depsgraph.scene.original
    width = int(getattr(scene.photon_map, "bake_resolution", 0))
    if width <= 0:
        return {}
    from .. import material_bake
    # the originals first: nothing evaluated is held while the bakes run
    pairs = []
    for obj in depsgraph.objects:
        if obj.type in SURFACE_TYPES and not obj.original.hide_render:
            for slot in obj.material_slots:
                if slot.material is not None and (obj.original, slot.material.original) not in pairs:
                    pairs.append((obj.original, slot.material.original))
    wanted = {}
    for _, material in pairs:
        if material.name_full not in wanted:
            probe = Reading(probing=True)
            material_row(material, [], probe)
            wanted[material.name_full] = list(probe.unread)
    baked = {}
    refused = material_bake.refusal()
    for obj, material in pairs:
        for shown_name, node_name, identifier in wanted[material.name_full]:
            if refused is not None:
                baked[shown_name, node_name, identifier, obj.name_full] = refused
                continue
            node = material.node_tree.nodes.get(node_name)
            socket = next((s for s in node.inputs if s.identifier == identifier), None) if node else None
            try:
                if socket is None:
                    raise material_bake.BakeError("the input is not in the material's own nodes")
                result = material_bake.bake_input(obj, material, socket, width, scene.frame_current)
            except material_bake.BakeError as error:
                result = error
            baked[shown_name, node_name, identifier, obj.name_full] = result
    if baked and depsgraph.mode != "RENDER":
        # the bakes evaluated this (the view layer's) depsgraph with their nodes: the materials as they are
        # again (a render's depsgraph is one of its own, which the bakes leave alone)
        depsgraph.update()
    return baked
