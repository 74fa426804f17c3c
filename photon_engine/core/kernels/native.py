"""The native libraries the core runs on, loaded where first needed: numba, Embree (embreex), OpenEXR.

Blender imports the add-on at start-up, and its registration reads the core's light modules (the scene
records, the film's table of passes). Loading numba and its LLVM, Embree or OpenEXR there would slow every
start of Blender, and fail it where a library is broken, for users who never pick the engine. So the core
loads them through these functions, at the first kernel defined, the first Embree scene, the first EXR
written: this is the one place where the core imports inside a function (the kernel modules themselves,
loaded only to render, import numba at their top).
"""

import ctypes
import importlib


def numba():
    """The numba module."""
    return importlib.import_module("numba")


def embree():
    """(embreex.rtcore_scene, embreex.mesh_construction.TriangleMesh)."""
    return (importlib.import_module("embreex.rtcore_scene"),
            importlib.import_module("embreex.mesh_construction").TriangleMesh)


def openexr():
    """The OpenEXR module."""
    return importlib.import_module("OpenEXR")


def malloc_trim():
    """glibc's malloc_trim, or None where the C library has none (macOS, Windows)."""
    try:
        return ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError):
        return None
