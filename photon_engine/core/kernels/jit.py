"""Compiled kernels: the numba decorator the core's kernels use, and where their machine code is cached.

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

import hashlib
import os
import sys
import tempfile
from collections import namedtuple

from . import native, sources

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
        numba = native.numba()
        directory = _choose_cache_directory()
        if directory is not None:
            directory = os.path.join(directory, _cache_key())
            numba.config.CACHE_DIR = directory
        _chosen.append(directory)
    return _chosen[0]


# A kernel the core defines: its module-qualified name, numba's dispatcher, and its examples (below).
Kernel = namedtuple("Kernel", "name dispatcher examples")

# Every kernel defined so far, in the order defined: a kernel module registers its kernels as it is
# imported (warm-up and the tests read this list).
KERNELS = []


def compiled(parallel=False, allocates=False, examples=None, **options):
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
    allocates=True and parallel kernels do) takes its first caller's setting. Named records (namedtuples
    of arrays and numbers) pass as tuples do, without the runtime.

    inline="always", for a small helper: LLVM puts its code into every caller (numba's forceinline), not
    numba, which inlines a function's IR and types it again at every call site (240 such inlines were 90
    of direct.samples' 120 seconds of first compile; LLVM's inlining gives the same machine code in a
    fraction of it). A helper that makes arrays keeps numba's inlining.

    examples, for a kernel that Python calls: the kernel's signature, written once, as a function of no
    arguments returning the argument tuples a render passes it (small records of the same types), one
    tuple per signature; warm-up compiles the kernel for each (numba compiles one machine-code version per
    set of argument types)."""
    numba = native.numba()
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
    if options.get("inline") == "always" and not allocates:
        del options["inline"]
        options["forceinline"] = True
    # set either way: numba would otherwise give a function its first caller's setting
    options.setdefault("forceinline", False)
    decorate = numba.njit(**options)

    def register(function):
        dispatcher = decorate(function)
        if not options.get("inline"):
            _typed_by_kind(dispatcher)
        KERNELS.append(Kernel(f"{function.__module__}.{function.__qualname__}", dispatcher, examples))
        return dispatcher
    return register


def _typed_by_kind(dispatcher):
    """Compile a function called from compiled code once per set of argument types, not once per constant
    it is given: numba types a call's constant arguments (f(x, 3), f(x, True)) as literals and compiles a
    version for each literal value, which made the shader machine's helpers compile 188 times for 120
    functions. A literal becomes its plain type here; the call converts it (a helper that needs a literal
    to pick its types would fail to compile, not misbehave)."""
    types = native.numba().core.types
    template = dispatcher.get_call_template

    def get_call_template(args, kws):
        return template(tuple(types.unliteral(a) for a in args), {k: types.unliteral(v) for k, v in kws.items()})
    dispatcher.get_call_template = get_call_template


def use_threads(count):
    """Threads numba's parallel kernels launched from this thread use (at most the cores numba found)."""
    numba = native.numba()
    numba.set_num_threads(max(1, min(int(count), numba.config.NUMBA_NUM_THREADS)))


def _cache_key():
    """The cache's folder name: the core's sources (numba keys its entries by a kernel's own file alone,
    while kernels compile in functions and constants of other modules), numba's version, Python's, and
    where the sources are (another copy of the engine compiles anew)."""
    numba = native.numba()
    here = os.path.dirname(os.path.abspath(__file__))
    key = f"{numba.__version__} {sys.version} {here} {sources.digest()}"
    return hashlib.sha256(key.encode()).hexdigest()[:16]
