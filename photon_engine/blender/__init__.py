"""The Blender side: the only package that imports bpy. It translates; it does no light transport."""

import os

import bpy


def _kernel_cache_in_the_extensions_folder():
    """Have the core cache its compiled kernels in the extension's own user folder (never inside the
    installed extension, which may be read-only and is replaced on update). Outside an extension (the
    repository on sys.path) the core's per-user default applies."""
    from ..core.kernels.jit import CACHE_ENV   # the core's jit module itself is not loaded here (it imports numba)
    package = __package__.rpartition(".photon_engine")[0]
    if not package.startswith("bl_ext.") or CACHE_ENV in os.environ:
        return
    try:
        os.environ[CACHE_ENV] = bpy.utils.extension_path_user(package, path="kernels", create=True)
    except (AttributeError, ValueError, OSError):
        pass


_kernel_cache_in_the_extensions_folder()

from . import compat, engine, properties, ui  # noqa: E402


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
