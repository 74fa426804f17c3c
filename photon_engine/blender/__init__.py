"""The Blender side: the only package that imports bpy. It translates; it does no light transport."""

import bpy

from . import compat, engine, properties, ui


def register():
    if engine.PhotonMapEngine.is_registered:
        return
    properties.register()
    bpy.utils.register_class(engine.PhotonMapEngine)
    ui.register()
    compat.unregister_before_exit(unregister)


def unregister():
    if not engine.PhotonMapEngine.is_registered:
        return
    ui.unregister()
    bpy.utils.unregister_class(engine.PhotonMapEngine)
    properties.unregister()
