"""Photon Map: a Blender render engine using the photon-map method.

Blender calls register() and unregister(); nothing heavy happens at import,
so enabling the add-on costs nothing until the first render.
"""


def register():
    from .blender import register as register_blender
    register_blender()


def unregister():
    from .blender import unregister as unregister_blender
    unregister_blender()
