"""Lights: every light type at render time, direct light's compiled sampling, the world's image.

Importing the package loads none of its modules (nor numba or Embree)."""
