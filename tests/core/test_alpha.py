"""Alpha: holes in a surface that camera rays, shadow rays and photons go through, against closed forms."""

import numpy as np
import pytest

from photon_engine.core import Camera, SceneBuilder, Settings, SunLight, render
from photon_engine.core.rays.camera import look_at, orthographic
from scenes import quad

E = 2.0          # the sun's irradiance


def leaf_over_floor(alpha=1.0, checker=True, shift_cells=1.0, pixels=40):
    """A 4 m leaf (albedo 0.2) 1 m above an 8 m floor (albedo 0.8), its alpha a checker of 8 x 8 cells
    (0 and 1, Closest) or the constant `alpha`; a sun leaning along x so that a shadow falls shift_cells
    cells (of 0.5 m) from what casts it; an orthographic camera straight down on the middle 2 m, 40 x 40
    pixels (ten to a cell) unless told."""
    b = SceneBuilder()
    floor = b.material("floor", diffuse=(0.8,) * 3)
    if checker:
        i, j = np.meshgrid(np.arange(8), np.arange(8))
        mask = np.repeat(((i + j) % 2).astype(np.float32)[..., None], 3, axis=2)
        holes = b.texture("holes", mask, "CLOSEST", "EXTEND")
        leaf = b.material("leaf", diffuse=(0.2,) * 3, alpha_texture=holes, alpha=alpha)
    else:
        leaf = b.material("leaf", diffuse=(0.2,) * 3, alpha=alpha)
    v, f = quad(4.0)
    b.add_mesh("Floor", v, f, material=floor)
    v, f = quad(2.0, z=1.0)
    b.add_mesh("Leaf", v, f, material=leaf, uv=(v[f][..., :2] + 2.0) / 4.0)
    camera = Camera(look_at((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)), orthographic(2.0, pixels, pixels),
                    pixels, pixels, orthographic=True)
    to_sun = np.array([0.5 * shift_cells, 0.0, 1.0])
    to_sun /= np.linalg.norm(to_sun)
    sun = SunLight("Sun", -to_sun, np.full(3, E), 0.0)
    return b.build(camera=camera, lights=[sun], rebase=False), to_sun[2]


def direct(scene, samples=1):
    settings = Settings(global_photons=2000, caustic_photons=0, final_gather_rays=0, samples=samples,
                        filter_width=0.0)
    return render(scene, settings).passes["Direct"][..., 0]


def cells(direct):
    """The 4 x 4 cells the camera sees, each its pixels' values (16, 100)."""
    return direct.reshape(4, 10, 4, 10).transpose(0, 2, 1, 3).reshape(16, 100)


def test_the_camera_sees_the_floor_through_the_holes_and_the_floor_is_lit_through_them():
    """Sun straight above: each cell is the leaf's 0.2 E / pi or the floor's 0.8 E / pi (lit through the
    hole it is seen through), half of each, in a checker."""
    scene, cos = leaf_over_floor(shift_cells=0.0)
    seen = cells(direct(scene))
    leaf, floor = 0.2 * E * cos / np.pi, 0.8 * E * cos / np.pi
    assert np.all(np.isclose(seen, leaf, rtol=1e-4).all(axis=1) | np.isclose(seen, floor, rtol=1e-4).all(axis=1))
    lit = np.isclose(seen[:, 0], floor, rtol=1e-4).reshape(4, 4)
    assert lit.sum() == 8 and np.all(lit[:, 1:] != lit[:, :-1]) and np.all(lit[1:] != lit[:-1])


def test_a_shadow_ray_stops_at_the_opaque_cell_next_to_the_hole():
    """The sun leans one cell along x: through every hole the camera sees floor in the shadow of the next
    cell (0), and the opaque cells show the leaf lit (0.2 E cos / pi)."""
    scene, cos = leaf_over_floor(shift_cells=1.0)
    seen = cells(direct(scene))
    leaf = 0.2 * E * cos / np.pi
    on_leaf = np.isclose(seen, leaf, rtol=1e-4).all(axis=1)
    assert on_leaf.sum() == 8
    assert np.all(seen[~on_leaf] == 0.0)
    # two cells along: the shadow falls on a hole's own image again, lit
    scene, cos = leaf_over_floor(shift_cells=2.0)
    seen = cells(direct(scene))
    assert np.isclose(seen, 0.8 * E * cos / np.pi, rtol=1e-4).all(axis=1).sum() == 8


@pytest.mark.parametrize("alpha", [0.5, 0.25])
def test_a_constant_alpha_is_in_expectation_that_share_of_the_surface(alpha):
    """Alpha a everywhere: a camera ray stops at the leaf with chance a, and the floor behind is lit through
    it with chance 1 - a (another point of the leaf, chosen apart): the mean is
    a 0.2 k + (1 - a)^2 0.8 k, k = E cos / pi, within 2% over 40 000 hits (four standard deviations)."""
    scene, cos = leaf_over_floor(alpha=alpha, checker=False, shift_cells=1.0, pixels=100)
    seen = direct(scene, samples=4)
    k = E * cos / np.pi
    assert seen.mean() == pytest.approx(alpha * 0.2 * k + (1.0 - alpha) ** 2 * 0.8 * k, rel=0.02)


def test_photons_go_through_the_holes():
    """The Photon Map pass of the floor seen through the holes under a sun straight above: photons land on
    the floor where the leaf lets them, none where its cells are opaque (the next cell's image is then lit
    floor, with light from above only)."""
    scene, cos = leaf_over_floor(shift_cells=0.0)
    settings = Settings(global_photons=200_000, caustic_photons=0, final_gather_rays=0, samples=1,
                        filter_width=0.0)
    passes = render(scene, settings).passes
    seen, photon = cells(passes["Direct"][..., 0]), cells(passes["Photon Map"][..., 0])
    floor = np.isclose(seen[:, 0], 0.8 * E * cos / np.pi, rtol=1e-4)
    # the floor under a hole reads about its direct light 0.8 E / pi, with a few per cent more off the
    # leaf's underside (the blur reaches into the shadows beside it, so each cell's middle is read); the
    # leaf's cells about their own 0.2 E / pi. Photons stopped by the holes would leave the floor black.
    middle = photon.reshape(16, 10, 10)[:, 3:7, 3:7].reshape(16, -1).mean(axis=1)
    assert middle[floor].mean() == pytest.approx(0.8 * E * cos / np.pi, rel=0.1)
    assert middle[~floor].mean() == pytest.approx(0.2 * E * cos / np.pi, rel=0.1)
    assert middle[floor].min() > 0.8 * 0.8 * E * cos / np.pi
