"""Blender's entry point when this repository is installed as an extension: the add-on is photon_engine."""

from .photon_engine import register, unregister  # noqa: F401
