"""Rays: the Embree scene and its queries, camera rays, random streams and warps, stratified numbers.

Importing the package loads none of its modules (nor numba or Embree)."""
