"""The scene as the core reads it: immutable, validated records (records.py) and the image textures' table.

The records' names are the package's own: `from photon_engine.core.scene import Scene, Settings`.
"""

from .records import *  # noqa: F401,F403  (records.__all__ is the public list)
from .records import __all__  # noqa: F401
