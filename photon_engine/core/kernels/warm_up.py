"""Warm-up: every kernel compiled (or loaded from the cache) once per process, before a render needs it.

The kernels are those jit.KERNELS lists: each kernel module registers its kernels, with their examples
(the argument records of each signature a render passes), as it is imported, and the render imports
every one of them before it warms up.
"""

import os
import threading
import time

from . import jit
from .threads import exclusive_kernels

_warm = []
_warming = threading.Lock()      # two renders starting at once warm up once


def _compiled(kernels):
    """Whether any of these kernels was compiled in this process rather than loaded from the cache."""
    for kernel in kernels:
        if kernel.dispatcher.signatures:
            try:
                if sum(kernel.dispatcher.stats.cache_misses.values()):
                    return True
            except AttributeError:      # no cache: compiled
                return True
    return False


def run_examples(kernels):
    """Call each kernel with each of its examples' argument tuples (jit.compiled's examples)."""
    for kernel in kernels:
        if kernel.examples is not None:
            for arguments in kernel.examples():
                kernel.dispatcher(*arguments)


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
    kernels = list(jit.KERNELS)
    with exclusive_kernels():        # the examples launch parallel kernels too
        run_examples(kernels)
    seconds = time.perf_counter() - started
    _warm.append(True)
    if stamp is None:
        message = f"render kernels compiled in {seconds:.1f} s (no writable folder to cache them in)"
    elif not _compiled(kernels):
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
