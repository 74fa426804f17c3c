"""Shader node graphs -> shader programs (core.surfaces.programs): compiler.py walks a graph and places
registers; inputs.py, converters.py, noise.py and patterns.py give each node type its instructions.

Importing the package loads Blender's side only (no kernels)."""
