"""The global map on small curved objects: a diffuse ball on a floor under a point light.

The irradiance cache's bins on a ball are curved on the scale of a cell, so a
bin's estimate point, its plane and the wall tests made from it must all hold
on a surface that turns away from its tangent plane. There is no wall near the
top of the ball: what the cache gives there must be the light that falls
there, the closed form E = I cos(theta) / d^2 of the direct light (the floor,
dark and below the horizon of the ball's top, adds little), with no point left
black, and the same with the scene's geometry as without it.
"""

import numpy as np
import pytest

from photon_engine.core import Camera, PointLight, SceneBuilder, Settings, render
from photon_engine.core.rays.camera import look_at, orthographic
from photon_engine.core.rays.geometry import Geometry
from photon_engine.core.lights.build import build_lights
from photon_engine.core.maps.irradiance import IrradianceCache
from photon_engine.core.photons.tracing import GLOBAL, trace_map
from scenes import icosphere, quad
from test_irradiance_lookup import own_bins

POWER = 100.0          # W, the point light's
ABOVE = 0.5            # the light's height over the top of the ball
BALL_ALBEDO = 0.8


def ball_scene(radius, floor=1.0, camera=None, subdivisions=4):
    """A smooth diffuse ball resting on a dark square floor (`floor` from its centre to its sides), a point
    light ABOVE over its top. The floor holds most photons and so sets the cache's cells: the wider, the
    coarser. Returns the scene, the ball's vertices (n, 3), their outward normals (n, 3) and the light (3,)."""
    b = SceneBuilder()
    b.add_mesh("Floor", *quad(floor), material=b.material("Floor", diffuse=(0.2,) * 3))
    centre = np.array([0.0, 0.0, radius])
    v, f = icosphere(radius, centre, subdivisions=subdivisions)
    b.add_mesh("Ball", v, f, corner_normals=(v[f] - centre) / radius,
               material=b.material("Ball", diffuse=(BALL_ALBEDO,) * 3))
    light = np.array([0.0, 0.0, 2.0 * radius + ABOVE])
    scene = b.build(camera=camera, lights=[PointLight("Lamp", light, np.full(3, POWER))], rebase=False)
    return scene, v, (v - centre) / radius, light


def direct_irradiance(points, normals, light):
    """Closed form of a point light's irradiance at points (3, n) with normals (3, n), unshadowed."""
    to = light[:, None] - points
    d2 = (to * to).sum(axis=0)
    cos = (to * normals).sum(axis=0) / np.sqrt(d2)
    return POWER / (4.0 * np.pi) * np.maximum(cos, 0.0) / d2


# Cells of about a third of the large ball's radius (a wide floor) and half of the small one's. On the small
# ball, lookups, flat over each cell, fall short of the light's peak at the top (by 5-10%, as the grid falls).
@pytest.mark.parametrize("radius, floor, tolerance", [(0.3, 3.0, 0.06), (0.1, 1.0, 0.10)])
def test_the_irradiance_cache_gives_a_balls_lit_side_its_light(radius, floor, tolerance):
    scene, v, n, light = ball_scene(radius, floor)
    geometry = Geometry(scene.positions, scene.triangles, scene.corner_normals)
    photons, _ = trace_map(GLOBAL, scene, geometry, build_lights(scene, geometry), Settings(), 200_000)
    low, high = scene.bounds()
    max_radius = 0.1 * float(np.linalg.norm(high - low))
    walled = IrradianceCache.build(photons, 100, max_radius, geometry=geometry)
    plain = IrradianceCache.build(photons, 100, max_radius)

    # the ball's vertices on its upper half, where the light falls on it (its top lies in no shadow)
    up = n[:, 2] > 0.3
    points, normals = v[up].T.astype(np.float32), n[up].T.astype(np.float32)
    e = direct_irradiance(points, normals, light)
    lit = e > 0.0
    looked = walled.lookup(points, normals, max_radius)[0]
    looked_plain = plain.lookup(points, normals, max_radius)[0]

    # the light over the lit side (the floor's light bounced onto the ball adds a little)
    for got in (looked, looked_plain):
        assert got[lit].mean() == pytest.approx(e[lit].mean(), rel=tolerance)
    # near the top (within about 45 degrees), no point black or far darker than its light: a cell away
    # from the top, where the light falls off by half, the bins there still read more than a fifth
    cap = n[up][:, 2] > 0.7
    for got in (looked, looked_plain):
        assert np.all(got[cap] > 0.2 * e[cap]), f"{np.sum(got[cap] <= 0.2 * e[cap])} of {cap.sum()} points dark"
    # no wall stands near the ball's top: no bin there is taken to have one, and the wall tests change nothing
    slot, _ = own_bins(walled, points[:, cap], normals[:, cap])
    found = slot >= 0
    wall = walled.walled[slot[found]]
    assert not np.any(wall), f"{np.sum(wall)} of the bins of {found.sum()} points walled"
    assert looked[cap].mean() == pytest.approx(looked_plain[cap].mean(), rel=0.03)
    assert np.all(np.isfinite(looked))


# (on the small ball the cells' shortfall at the top, as above, weighs most: seen from above, the top fills
# the view)
@pytest.mark.parametrize("radius, floor, tolerance", [(0.3, 3.0, 0.08), (0.1, 1.0, 0.15)])
def test_a_balls_photon_map_pass_matches_its_direct_light(radius, floor, tolerance):
    """Rendered from above without final gathering: the Photon Map pass (the cache's irradiance x albedo
    / pi) on the ball against the Direct pass, which shadow rays make without the map; no pixel black."""
    width = 40
    camera = Camera(look_at((0.0, 0.0, 5.0), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)),
                    orthographic(2.4 * radius, width, width, near=0.01, far=100.0), width, width, orthographic=True)
    scene, *_ = ball_scene(radius, floor, camera)
    out = render(scene, Settings(samples=4, global_photons=200_000, caustic_photons=0, final_gather_rays=0))
    y, x = np.mgrid[0:width, 0:width] + 0.5
    # pixels well inside the ball's outline (it spans 1 / 1.2 of the view's half-width)
    ball = np.hypot(x - width / 2, y - width / 2) < 0.75 * width / 2 / 1.2
    photon_map, direct = out.passes["Photon Map"][..., :3][ball], out.passes["Direct"][..., :3][ball]
    assert np.all(np.isfinite(photon_map))
    assert np.all(photon_map.sum(axis=-1) > 0.0), f"{np.sum(photon_map.sum(axis=-1) <= 0.0)} black pixels"
    assert photon_map.mean() == pytest.approx(direct.mean(), rel=tolerance)
