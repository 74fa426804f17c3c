"""Photon maps: the kd-tree, radiance estimates, precomputed irradiance, and maps kept between renders.

Importing the package loads none of its modules (nor numba or Embree)."""
