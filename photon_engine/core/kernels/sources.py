"""The digest of the core's sources, which keys both the kernel cache and saved photon maps."""

import hashlib
import os
from functools import lru_cache

CORE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def source_files(root=CORE):
    """Every .py file under `root`, in every subfolder, as sorted paths relative to it (with / between)."""
    found = []
    for folder, subfolders, files in os.walk(root):
        subfolders[:] = sorted(d for d in subfolders if d != "__pycache__")
        found += [os.path.relpath(os.path.join(folder, name), root).replace(os.sep, "/")
                  for name in files if name.endswith(".py")]
    return sorted(found)


@lru_cache(maxsize=None)
def digest(root=CORE):
    """A digest of every module of the core, its path within the core included: a kernel compiles in
    functions and constants of other modules (geometry's offsets, the materials' lobes), and a photon map
    depends on how every stage made it, so an edit anywhere, a module added, moved or removed, changes it.
    Computed once per process (the sources do not change under a running engine)."""
    h = hashlib.blake2b(digest_size=16)
    for name in source_files(root):
        h.update(name.encode() + b"\0")
        with open(os.path.join(root, name), "rb") as source:
            h.update(source.read())
        h.update(b"\0")
    return h.hexdigest()
