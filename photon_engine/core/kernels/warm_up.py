"""Warm-up: every kernel compiled (or loaded from the cache) once per process, before a render needs it."""

import importlib
import os
import threading
import time

from . import jit, native
from .threads import exclusive_kernels

# The modules that define kernels, each with a warm_up() that calls every kernel once on small inputs of the
# types a render passes (numba compiles one machine-code version per set of argument types).
KERNEL_MODULES = ("maps.kdtree", "maps.photon_map", "maps.irradiance", "photons.importance", "surfaces.texels",
                  "lights.environment", "surfaces.shading", "lights.direct", "rays.qmc")
CORE_PACKAGE = __package__.rpartition(".")[0]

_warm = []
_warming = threading.Lock()      # two renders starting at once warm up once


def _compiled(modules):
    """Whether any kernel of these modules was compiled in this process rather than loaded from the cache."""
    numba = native.numba()
    for module in modules:
        for value in vars(module).values():
            if isinstance(value, numba.core.registry.CPUDispatcher) and value.signatures:
                try:
                    if sum(value.stats.cache_misses.values()):
                        return True
                except AttributeError:      # no cache: compiled
                    return True
    return False


def warm_up(report=None):
    """Compile (or load from the cache) every kernel before a render needs it, once per process.

    report(message) is told before the first compile (a few seconds, once
    after installing) and after it. Returns a sentence saying what was done
    and how long it took, or None when this process had done it already.
    """
    with _warming:
        if _warm:
            return None
        return _warm_up(report)


def _warm_up(report):
    directory = jit.cache_directory()
    stamp = os.path.join(directory, "compiled") if directory else None
    cached = stamp is not None and os.path.exists(stamp)
    if report is not None and not cached:
        report("Compiling the render kernels (once after installing; later renders load them)")
    started = time.perf_counter()
    modules = [importlib.import_module(f"{CORE_PACKAGE}.{name}") for name in KERNEL_MODULES]
    with exclusive_kernels():        # the warm-ups launch parallel kernels too
        for module in modules:
            module.warm_up()
    seconds = time.perf_counter() - started
    _warm.append(True)
    if stamp is None:
        message = f"render kernels compiled in {seconds:.1f} s (no writable folder to cache them in)"
    elif not _compiled(modules):
        message = f"render kernels loaded from {directory} in {seconds:.2f} s"
    else:
        message = f"render kernels compiled in {seconds:.1f} s and cached in {directory}"
    if stamp is not None and not cached:
        try:
            with open(stamp, "w"):
                pass
        except OSError:
            pass
    if report is not None:
        report(message)
    return message
