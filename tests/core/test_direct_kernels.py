"""Compiled light sampling (core/lights/direct.py) against each light's numpy statement of its rules
(light_reference.py), fed the same points and random numbers; and the shadow rays against Geometry.shadowed."""

import numpy as np
import pytest

from photon_engine.core import AreaLight, PointLight, SpotLight, SunLight
from photon_engine.core.lights import direct
from photon_engine.core.rays.geometry import FAR, Geometry
from photon_engine.core.lights import build  # noqa: F401  (registers the light types)
from photon_engine.core.lights.base import Light, runtime
from photon_engine.core.lights.emissive import EmissiveTriangles
from photon_engine.core.lights.world import World
from light_reference import sample_li, visible
from scenes import icosphere, quad


class Fixed:
    """A stand-in random generator that hands out the first rows of given numbers, as many as asked for."""

    def __init__(self, numbers):
        self.numbers = numbers

    def random(self, shape, dtype):
        return self.numbers[:shape[0]].astype(dtype)


def _geometry():
    """A floor with a small ball over it (the emissive triangles are the ball's)."""
    floor, floor_tris = quad(4.0)
    ball, ball_tris = icosphere(0.3, center=(0.5, 0.2, 1.5), subdivisions=1)
    positions = np.concatenate([floor, ball])
    triangles = np.concatenate([floor_tris, ball_tris + len(floor)])
    return Geometry(positions, triangles), np.arange(len(floor_tris), len(triangles))


RECORDS = {
    "point": PointLight("p", np.array([0.3, -0.2, 2.0]), np.array([100.0, 80.0, 60.0])),
    "point disk": PointLight("p", np.array([0.3, -0.2, 2.0]), np.array([100.0, 80.0, 60.0]), radius=0.4),
    "point sphere": PointLight("p", np.array([0.3, -0.2, 0.3]), np.full(3, 50.0), radius=0.5, soft_falloff=False),
    "spot": SpotLight("s", np.array([0.0, 0.5, 2.5]), np.full(3, 300.0), np.array([0.2, -0.1, -1.0]) / 1.025, 1.2,
                      0.4, radius=0.1, local_from_world=np.array([[1.3, 0.2, 0.0], [0.0, 0.8, 0.1], [0.1, 0.0, 1.0]])),
    "sun": SunLight("s", np.array([0.3, 0.2, -1.0]) / 1.063, np.array([3.0, 2.5, 2.0]), angle=0.2),
    "sharp sun": SunLight("s", np.array([0.3, 0.2, -1.0]) / 1.063, np.array([3.0, 2.5, 2.0])),
    "area": AreaLight("a", np.array([0.0, 0.0, 2.0]), np.array([0.5, 0.1, 0.0]), np.array([0.0, 0.3, 0.05]),
                      np.array([0.0, 0.1, -1.0]) / 1.005, np.full(3, 40.0), spread=1.0),
    "disk": AreaLight("a", np.array([0.0, 0.0, 2.0]), np.array([0.5, 0.0, 0.0]), np.array([0.0, 0.5, 0.0]),
                      np.array([0.0, 0.0, -1.0]), np.full(3, 40.0), shape="ELLIPSE"),
}


def _light(name, geometry, ball):
    if name == "emissive":
        rng = np.random.default_rng(1)
        light = EmissiveTriangles(geometry, ball, rng.uniform(0.5, 4.0, (len(ball), 3)))
    elif name == "world":
        light = World(np.array([0.4, 0.5, 0.7]))
    else:
        light = runtime(RECORDS[name])
    light.preprocess((np.zeros(3), 5.0))
    return light


@pytest.mark.parametrize("name", list(RECORDS) + ["emissive", "world"])
def test_a_compiled_light_sample_is_the_numpy_one_for_the_same_numbers(name):
    geometry, ball = _geometry()
    light = _light(name, geometry, ball)
    rng = np.random.default_rng(5)
    k = 4000
    # points on the floor (prim 0 or 1), both normals up
    points = np.stack([rng.uniform(-3, 3, k), rng.uniform(-3, 3, k), np.zeros(k)]).astype(np.float32)
    prim = np.where(points[0] > points[1], 0, 1).astype(np.int32)     # the quad's diagonal
    up = np.tile(np.array([[0.0], [0.0], [1.0]], np.float32), k)
    # shading normals leaning up to 35 degrees from the face's
    ns = up + np.concatenate([rng.uniform(-0.7, 0.7, (2, k)), np.zeros((1, k))]).astype(np.float32)
    ns /= np.linalg.norm(ns, axis=0)
    u = rng.random((3, 1, k), dtype=np.float32)
    want = sample_li(light, points, ns, Fixed(u[:, 0]))
    li_want = np.broadcast_to(want.li, (3, k))
    arrives = (want.wi[2] > 0.0) & ((ns * want.wi).sum(axis=0) > 0.0) & (li_want.max(axis=0) > 0.0)
    assert 0.05 < arrives.mean()

    table = direct.LightTable.build([light])
    wi, li, point = np.empty((3, k), np.float32), np.empty((3, k), np.float32), np.empty(k, np.int64)
    origins, directions, tmax = np.empty((k, 3), np.float32), np.empty((k, 3), np.float32), np.empty(k, np.float32)
    count = direct.samples(table.tables, geometry.tables, direct.ShadingPoints(prim, points, up, ns), u,
                           direct.LightSamples(wi, li, point, origins, directions, tmax))
    same = np.isin(point[:count], np.flatnonzero(arrives))
    assert same.mean() > 0.999 and abs(count - arrives.sum()) <= max(2, 0.001 * k)   # a threshold's rounding
    at = point[:count][same]
    np.testing.assert_allclose(wi[:, :count][:, same], want.wi[:, at], atol=5e-5)     # numpy in float32
    np.testing.assert_allclose(li[:, :count][:, same], li_want[:, at], rtol=2e-4, atol=1e-6)

    # the shadow rays: Geometry.shadowed's, from just off the surface to the light point
    blocked = geometry.shadowed(points[:, at], prim[at], want.wi[:, at], want.tmax[at])
    got = geometry.occluded_rows(origins[:count][same], directions[:count][same], tmax[:count][same].copy())
    assert np.mean(got == blocked) > 0.999
    if name != "point sphere":     # (that light lies under the ball)
        assert 0.001 < blocked.mean() < 0.999       # the ball shadows part of the floor, or itself
    finite = want.tmax[at] < 0.5 * FAR
    assert np.all((tmax[:count][same] < 0.5 * FAR) == finite)


def test_several_lights_are_sampled_one_after_another_each_with_its_own_numbers():
    geometry, ball = _geometry()
    lights = [_light(name, geometry, ball) for name in ("area", "world", "spot")]
    rng = np.random.default_rng(2)
    k = 500
    points = np.stack([rng.uniform(-3, 3, k), rng.uniform(-3, 3, k), np.zeros(k)]).astype(np.float32)
    prim = np.where(points[0] > points[1], 0, 1).astype(np.int32)
    up = np.tile(np.array([[0.0], [0.0], [1.0]], np.float32), k)
    u = rng.random((3, len(lights), k), dtype=np.float32)

    def run(table, numbers):
        n = k * len(table)
        out = [np.empty((3, n), np.float32), np.empty((3, n), np.float32), np.empty(n, np.int64),
               np.empty((n, 3), np.float32), np.empty((n, 3), np.float32), np.empty(n, np.float32)]
        count = direct.samples(table.tables, geometry.tables, direct.ShadingPoints(prim, points, up, up),
                               np.ascontiguousarray(numbers), direct.LightSamples(*out))
        return [a[..., :count] if a.ndim == 2 and a.shape[0] == 3 else a[:count] for a in out]

    together = run(direct.LightTable.build(lights), u)
    alone = [run(direct.LightTable.build([light]), u[:, j:j + 1]) for j, light in enumerate(lights)]
    assert all(len(a[2]) > 0 for a in alone)
    for field in range(6):
        np.testing.assert_array_equal(together[field], np.concatenate([a[field] for a in alone],
                                                                      axis=-1 if field < 2 else 0))


def test_every_light_type_of_a_scene_has_a_compiled_form():
    geometry, ball = _geometry()
    lights = [_light(name, geometry, ball) for name in list(RECORDS) + ["emissive", "world"]]
    table = direct.LightTable.build(lights)
    assert list(table.kinds) == [direct.POINT] * 3 + [direct.SPOT, direct.SUN, direct.SUN, direct.AREA, direct.AREA,
                                                     direct.EMISSIVE, direct.WORLD]
    with pytest.raises(TypeError, match="no compiled sampling"):
        direct.LightTable.build([Light()])


@pytest.mark.parametrize("name", ["point disk", "point sphere", "spot", "sun", "area", "disk"])
def test_the_light_a_ray_sees_is_what_the_numpy_rule_sees(name):
    geometry, ball = _geometry()
    light = _light(name, geometry, ball)
    assert light.has_shape
    rng = np.random.default_rng(9)
    n = 20000
    # rays from around the light towards it (half of them), and anywhere
    origins = rng.uniform(-3.0, 3.0, (3, n)) + np.array([[0.0], [0.0], [1.0]])
    aim = (light.center if hasattr(light, "center") else light.position if hasattr(light, "position")
           else np.zeros((3, 1)))
    towards = aim + rng.normal(0.0, 0.3, (3, n)) - origins
    directions = np.where(rng.uniform(0, 1, n) < 0.5, towards, rng.normal(size=(3, n)))
    if name == "sun":
        directions = np.where(rng.uniform(0, 1, n) < 0.5, light.toward + rng.normal(0.0, 0.1, (3, n)), directions)
    directions /= np.linalg.norm(directions, axis=0)
    origins, directions = origins.astype(np.float32), directions.astype(np.float32)
    tmax = np.where(rng.uniform(0, 1, n) < 0.8, np.float32(FAR), rng.uniform(0.5, 4.0, n)).astype(np.float32)
    mask, radiance = visible(light, origins, directions, tmax)
    want = np.where(mask, np.broadcast_to(radiance, (3, n)), 0.0)
    assert 0.02 < mask.mean() < 0.98
    table = direct.LightTable.build([light])
    beta = rng.uniform(0.2, 1.0, (3, n)).astype(np.float32)
    sees = rng.uniform(0, 1, n) < 0.9
    got = np.zeros((3, n), np.float32)
    direct.add_seen(table.kinds, table.rows, np.ones(1, bool), origins, directions, tmax, sees, beta,
                    np.arange(n, dtype=np.int64), got)
    np.testing.assert_allclose(got, want * beta * sees, rtol=1e-4, atol=1e-6)
