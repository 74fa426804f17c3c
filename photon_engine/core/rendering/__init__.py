"""Stage 2 and the render's course: the driver, the camera pass, final gathering, progressive passes, the film, the viewport.

Importing the package loads none of its modules (nor numba or Embree)."""
