"""Compiled kernels: the numba decorator the core's kernels use, where their machine code is cached, and warm-up.

numba compiles a kernel the first time it is called (3-5 s per group of
kernels) and, with caching on, keeps the machine code in a folder for later
processes, which then load it in well under a second. The folder is chosen
once, before any kernel is defined:

1. PHOTON_MAP_CACHE_DIR, when set (Blender's side sets it to the extension's
   own user folder, so nothing is written inside the installed extension);
2. else a per-user cache folder: %LOCALAPPDATA%\\photon_map\\kernels on
   Windows, ~/Library/Caches/photon_map/kernels on macOS,
   $XDG_CACHE_HOME/photon_map/kernels (~/.cache/...) elsewhere.

The first of these that can be written is used; when none can, kernels are
compiled in every process and nothing is cached (the render still works).
Importing this module loads nothing; numba is loaded when the first kernel
is defined.
"""

import os
import sys
import tempfile
import time

CACHE_ENV = "PHOTON_MAP_CACHE_DIR"


def _candidates():
    chosen = os.environ.get(CACHE_ENV)
    if chosen:
        yield chosen
    home = os.path.expanduser("~")
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or os.path.join(home, "AppData", "Local")
    elif sys.platform == "darwin":
        base = os.path.join(home, "Library", "Caches")
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(home, ".cache")
    yield os.path.join(base, "photon_map", "kernels")


def _writable(directory):
    try:
        os.makedirs(directory, exist_ok=True)
        with tempfile.TemporaryFile(dir=directory):
            pass
        return True
    except OSError:
        return False


def _choose_cache_directory():
    for directory in _candidates():
        if directory and _writable(directory):
            return os.path.abspath(directory)
    return None


_chosen = []


def cache_directory():
    """The folder kernels are cached in, or None (chosen at the first call, before numba caches anything)."""
    if not _chosen:
        import numba
        directory = _choose_cache_directory()
        if directory is not None:
            numba.config.CACHE_DIR = directory
        _chosen.append(directory)
    return _chosen[0]


def kernel(parallel=False, **options):
    """numba.njit with the core's settings: cached where a folder allows, no fast-math, and the GIL released
    (a serial kernel runs on the batch threads side by side; a parallel one uses numba's own threads)."""
    import numba
    options.setdefault("cache", cache_directory() is not None)
    options.setdefault("fastmath", False)
    if parallel:
        options["parallel"] = True
    else:
        options.setdefault("nogil", True)
    return numba.njit(**options)


def set_threads(count):
    """Threads numba's parallel kernels use (at most the cores numba found)."""
    import numba
    numba.set_num_threads(max(1, min(int(count), numba.config.NUMBA_NUM_THREADS)))


# The modules that define kernels, each with a warm_up() that calls every kernel once on small inputs of the
# types a render passes (numba compiles one machine-code version per set of argument types).
KERNEL_MODULES = ("kdtree", "photon_map", "irradiance")

_warm = []


def _stamp_path():
    """A file whose presence says this set of kernel sources was compiled into the cache with this numba."""
    import hashlib

    import numba
    digest = hashlib.sha256(f"{numba.__version__} {sys.version}".encode())
    here = os.path.dirname(os.path.abspath(__file__))
    for name in KERNEL_MODULES:
        with open(os.path.join(here, f"{name}.py"), "rb") as source:
            digest.update(source.read())
    return os.path.join(cache_directory(), f"compiled-{digest.hexdigest()[:16]}")


def warm_up(report=None):
    """Compile (or load from the cache) every kernel before a render needs it, once per process.

    report(message) is told before the first compile (a few seconds, once
    after installing) and after it. Returns a sentence saying what was done
    and how long it took, or None when this process had done it already.
    """
    if _warm:
        return None
    import importlib
    directory = cache_directory()
    stamp = _stamp_path() if directory else None
    cached = stamp is not None and os.path.exists(stamp)
    if report is not None and not cached:
        report("Compiling the render kernels (once after installing; later renders load them)")
    started = time.perf_counter()
    for name in KERNEL_MODULES:
        importlib.import_module(f"{__package__}.{name}").warm_up()
    seconds = time.perf_counter() - started
    _warm.append(True)
    if cached:
        message = f"render kernels loaded from {directory} in {seconds:.2f} s"
    elif stamp is not None:
        message = f"render kernels compiled in {seconds:.1f} s and cached in {directory}"
        try:
            with open(stamp, "w"):
                pass
        except OSError:
            pass
    else:
        message = f"render kernels compiled in {seconds:.1f} s (no writable folder to cache them in)"
    if report is not None:
        report(message)
    return message
