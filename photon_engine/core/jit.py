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
import threading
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
    """The folder kernels are cached in, or None (chosen at the first call, before numba caches anything).

    Within the folder chosen, a folder of its own for each version of the
    kernels' sources (and of numba and Python): numba tells a stale cache
    entry by its own source file alone, and a kernel here compiles in
    functions and constants of the other kernel modules.
    """
    if not _chosen:
        import numba
        directory = _choose_cache_directory()
        if directory is not None:
            directory = os.path.join(directory, _sources_digest())
            numba.config.CACHE_DIR = directory
        _chosen.append(directory)
    return _chosen[0]


def kernel(parallel=False, allocates=False, **options):
    """numba.njit with the core's settings: cached where a folder allows, no fast-math, numpy's rules for
    division by zero, and the GIL released
    (a serial kernel runs on the batch threads side by side; a parallel one uses numba's own threads while
    the caller waits, which leaves the interpreter to Blender's other threads).

    A serial kernel that makes no array of its own (allocates=False) is compiled without numba's runtime:
    every array it reads is its caller's, held for the whole call, so nothing needs counting. With the
    runtime, numba counts references with an atomic add and subtract for each array of a tuple handed to
    an inlined helper (the geometry's and materials' tables), at every hit: the camera pass's shading of the
    Cornell box took four times as long, and both threads shared the counts' cache lines. A kernel that
    makes arrays (np.empty) says allocates=True, and so does any kernel that inlines it or calls it: an
    inlined helper is compiled as part of its caller, and a kernel that leaves the runtime to numba (as
    allocates=True and parallel kernels do) takes its first caller's setting."""
    import numba
    options.setdefault("cache", cache_directory() is not None)
    options.setdefault("fastmath", False)
    # a division by zero gives inf or NaN as in numpy (which the passes' checks catch), not an exception
    # raised from code that runs without the interpreter
    options.setdefault("error_model", "numpy")
    options.setdefault("nogil", True)
    if parallel:
        options["parallel"] = True
    elif not allocates:
        options["_nrt"] = False
    return numba.njit(**options)


def set_threads(count):
    """Threads numba's parallel kernels launched from this thread use (at most the cores numba found)."""
    import numba
    numba.set_num_threads(max(1, min(int(count), numba.config.NUMBA_NUM_THREADS)))


# The modules that define kernels, each with a warm_up() that calls every kernel once on small inputs of the
# types a render passes (numba compiles one machine-code version per set of argument types).
KERNEL_MODULES = ("kdtree", "photon_map", "irradiance", "importance", "texels", "environment", "shading", "direct",
                  "qmc")

_warm = []
_warming = threading.Lock()      # two renders starting at once warm up once


def _sources_digest():
    """A digest of the core's sources, numba's version, Python's and where the sources are (numba keys its
    cache entries by the kernel's own source file alone, while kernels compile in functions and constants
    of other modules, such as geometry's offsets and materials' lobes; and another copy of the engine
    compiles anew)."""
    import hashlib

    import numba
    here = os.path.dirname(os.path.abspath(__file__))
    digest = hashlib.sha256(f"{numba.__version__} {sys.version} {here}".encode())
    for name in sorted(os.listdir(here)):
        if name.endswith(".py"):
            with open(os.path.join(here, name), "rb") as source:
                digest.update(name.encode() + source.read())
    return digest.hexdigest()[:16]


def _compiled(modules):
    """Whether any kernel of these modules was compiled in this process rather than loaded from the cache."""
    import numba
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
    import importlib

    from .parallel import exclusive_kernels
    directory = cache_directory()
    stamp = os.path.join(directory, "compiled") if directory else None
    cached = stamp is not None and os.path.exists(stamp)
    if report is not None and not cached:
        report("Compiling the render kernels (once after installing; later renders load them)")
    started = time.perf_counter()
    modules = [importlib.import_module(f"{__package__}.{name}") for name in KERNEL_MODULES]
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
