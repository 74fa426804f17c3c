"""Surfaces: the materials' scattering (d / s / t, Fresnel, GGX), the shading at a hit, texture lookups.

Importing the package loads none of its modules (nor numba or Embree)."""
