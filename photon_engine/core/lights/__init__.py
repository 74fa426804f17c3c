"""Lights: one Light interface (base.py) with a module per light type, built from the scene's records
(build.py); direct light's compiled sampling (direct.py); the world's image (environment.py).

Importing the package loads none of its modules (nor numba or Embree)."""
