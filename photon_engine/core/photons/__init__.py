"""Stage 1, photon tracing: photons from the lights into the maps, where they are seen, and aiming.

Importing the package loads none of its modules (nor numba or Embree)."""
