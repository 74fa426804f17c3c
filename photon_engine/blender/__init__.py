"""The Blender side: the only package that imports bpy. It translates; it does no light transport."""

import bpy

from . import compat, engine, properties, ui


def register():
    if engine.PhotonMapEngine.is_registered:
        return
    properties.register()
    bpy.utils.register_class(engine.PhotonMapEngine)
    ui.register()
    if engine.forget_renders not in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.append(engine.forget_renders)
    compat.unregister_before_exit(unregister)


def unregister():
    if not engine.PhotonMapEngine.is_registered:
        return
    if engine.forget_renders in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(engine.forget_renders)
    ui.unregister()
    bpy.utils.unregister_class(engine.PhotonMapEngine)
    properties.unregister()
