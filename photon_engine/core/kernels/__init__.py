"""Compiled kernels' machinery: the numba decorator and its cache, the sources' digest, threads, warm-up, timing.

Importing the package loads none of its modules (nor numba or Embree)."""
