"""The compiled work at hits (core/surfaces/shading.py) against the numpy statements of the same rules
(Geometry.surface, surface_reference.coefficients and .scatter), fed the same hits and random numbers."""

import numpy as np
import pytest

from photon_engine.core.surfaces import materials
from photon_engine.core.surfaces import shading
from photon_engine.core.surfaces.tables import PhotonRays, StoredPhotons, Surfaces, material_table
from photon_engine.core.rays.geometry import Geometry
from photon_engine.core.kernels.jit import compiled
from photon_engine.core.scene.records import MaterialRow, Materials
from scenes import icosphere
import surface_reference


class Fixed:
    """A stand-in random generator that hands out given numbers (surface_reference.scatter draws four per hit)."""

    def __init__(self, numbers):
        self.numbers = numbers

    def random(self, shape, dtype):
        assert shape == self.numbers.shape
        return self.numbers.astype(dtype)


@compiled()
def _scatter(mt, m, d, s, t, wo, ns, ng, front, power, u, photons, lobe, direction, weight):
    """shading.scatter_at over columns, for the comparison."""
    for i in range(m.shape[0]):
        col = lambda a: (a[0, i], a[1, i], a[2, i])
        rough = mt.material[m[i]].roughness
        lobe[i], w, g = shading.scatter_at(mt, m[i], rough, (col(d), col(s), col(t)), col(wo), col(ns), col(ng),
                                           front[i], col(power), (u[0, i], u[1, i], u[2, i], u[3, i]), photons)
        for c in range(3):
            direction[c, i] = w[c]
            weight[c, i] = g[c]


@pytest.fixture(scope="module")
def hits():
    """A sphere with leaning shading normals, random materials on its faces, and random rays' hits on it
    (from outside and from inside, so both sides and both directions of the interface are met)."""
    rng = np.random.default_rng(7)
    positions, triangles = icosphere(1.0, subdivisions=2)
    corner_normals = positions[triangles] + rng.normal(0.0, 0.3, (len(triangles), 3, 3))
    corner_normals /= np.linalg.norm(corner_normals, axis=2, keepdims=True)
    geometry = Geometry(positions, triangles, corner_normals)
    rows = []
    for i in range(12):
        d, s, t = rng.dirichlet([1.0, 1.0, 1.0, 0.3], size=3).T[:3] * rng.uniform(0.5, 1.0)
        rows.append(MaterialRow(name=f"m{i}", diffuse=d, specular=s, transmission=t, ior=rng.uniform(1.1, 2.0),
                         roughness=[0.0, 0.0005, 0.05, 0.3, 0.8][i % 5], coat=[0.0, 0.7][i % 2] * (i % 3 > 0),
                         coat_ior=1.5))
    table = Materials.build(rows)
    material_index = rng.integers(0, len(rows), len(triangles)).astype(np.int32)
    n = 6000
    outside = rng.uniform(0, 1, n) < 0.5
    start = rng.normal(size=(3, n))
    start *= np.where(outside, 3.0, 0.5) / np.linalg.norm(start, axis=0)
    aim = rng.normal(size=(3, n)) * 0.4
    d = aim - start
    d /= np.linalg.norm(d, axis=0)
    h = geometry.intersect(start.astype(np.float32), d.astype(np.float32))
    assert h.hit.mean() > 0.9
    return geometry, table, material_index, h, d.astype(np.float32)


def test_the_surface_and_the_material_at_hits_are_those_of_the_numpy_rules(hits):
    geometry, table, material_index, h, d = hits
    idx = np.flatnonzero(h.hit)
    k = len(idx)
    out = [np.empty((3, k), np.float32) for _ in range(6)]
    front, m = np.empty(k, bool), np.empty(k, np.int32)
    rough = np.empty(k, np.float32)
    shading.surfaces(geometry.tables, material_table(table), material_index, h, d, idx,
                     np.zeros(d.shape[1], np.int64), Surfaces(*out[:3], front, m, *out[3:], rough))
    np.testing.assert_array_equal(rough, table.roughness[material_index[h.prim[idx]]])
    surface = geometry.surface(h.prim[idx], h.u[idx], h.v[idx], d[:, idx])
    expected_m = material_index[h.prim[idx]]
    c = surface_reference.coefficients(table, expected_m, np.maximum((-d[:, idx] * surface.ns).sum(axis=0), 0.0))
    np.testing.assert_array_equal(m, expected_m)
    np.testing.assert_array_equal(front, surface.front)
    assert 0.2 < front.mean() < 0.8                        # both sides were met
    for got, want in zip(out, (surface.points, surface.ng, surface.ns, c.diffuse, c.specular, c.transmission)):
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=2e-6)
    origins = geometry.offset_origins(surface.points, h.prim[idx], -surface.ng)
    got = np.array([shading.offset_origin(geometry.tables, h.prim[i], *surface.points[:, j], *-surface.ng[:, j])
                    for j, i in enumerate(idx[:200])]).T
    np.testing.assert_allclose(got, origins[:, :200], rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("photons", [False, True])
def test_roulette_and_the_lobes_draw_what_the_numpy_rules_draw_from_the_same_numbers(hits, photons):
    geometry, table, material_index, h, d = hits
    idx = np.flatnonzero(h.hit)
    k = len(idx)
    surface = geometry.surface(h.prim[idx], h.u[idx], h.v[idx], d[:, idx])
    m = material_index[h.prim[idx]]
    wo = np.ascontiguousarray(-d[:, idx])
    c = surface_reference.coefficients(table, m, np.maximum((wo * surface.ns).sum(axis=0), 0.0))
    rng = np.random.default_rng(3)
    power = rng.uniform(0.1, 1.0, (3, k)).astype(np.float32)
    u = rng.random((4, k), dtype=np.float32)
    want = surface_reference.scatter(table, m, c, wo, surface.ns, surface.front, power, Fixed(u), ng=surface.ng,
                             photons=photons)
    lobe, direction, weight = np.empty(k, np.int64), np.empty((3, k), np.float32), np.empty((3, k), np.float32)
    _scatter(material_table(table), m, c.diffuse, c.specular, c.transmission, wo, surface.ns, surface.ng,
             surface.front, power, u, photons, lobe, direction, weight)
    # every lobe is among the cases, and paths ended by roulette and by a direction into the surface
    assert all(np.any(want.lobe == lobe_) for lobe_ in range(4))
    chosen = u[0] < surface_reference.roulette_probabilities(c, power).sum(axis=0)
    assert np.any(~chosen & (lobe == materials.LOBE_NONE)) and np.any(chosen & (lobe == materials.LOBE_NONE))
    same = lobe == want.lobe
    assert same.mean() > 0.999          # a different lobe only where float32 rounding moves a threshold
    go = same & (lobe != materials.LOBE_NONE)
    # numpy works in float32, the kernel in float64: a grazing GGX sample magnifies the difference, in a few
    # columns of 10,000
    for got, reference in ((direction, want.direction), (weight, want.weight)):
        close = np.isclose(got[:, go], reference[:, go], rtol=1e-4, atol=1e-5).all(axis=0)
        assert close.mean() > 0.999
        np.testing.assert_allclose(got[:, go], reference[:, go], rtol=1e-2, atol=1e-3)


def numpy_bounce(geometry, table, material_index, h, d, power, bounced, u, store, caustic):
    """One photon bounce by the numpy rules (the photon tracer's before it was compiled): (stored photons'
    position, power, direction, normal, bounced, index; next rays' origins, directions, powers, bounced,
    index), where index is the photon's column in the batch."""
    keep = np.flatnonzero(h.hit)
    d, power, bounced, prim = d[:, keep], power[:, keep], bounced[keep], h.prim[keep]
    surface = geometry.surface(prim, h.u[keep], h.v[keep], d)
    m = material_index[prim]
    wo = -d
    c = surface_reference.coefficients(table, m, np.maximum((wo * surface.ns).sum(axis=0), 0.0))
    at = np.flatnonzero(c.diffuse.max(axis=0) > 0.0) if store else np.zeros(0, np.int64)
    stored = (surface.points[:, at], power[:, at], d[:, at], surface.ns[:, at], bounced[at])
    bounce = surface_reference.scatter(table, m, c, wo, surface.ns, surface.front, power, Fixed(u[:, keep]),
                               ng=surface.ng, photons=True)
    go = bounce.lobe != materials.LOBE_NONE
    if caustic:
        go &= bounce.lobe != materials.LOBE_DIFFUSE
    alive = np.flatnonzero(go)
    directions = bounce.direction[:, alive]
    origins = geometry.offset_origins(surface.points[:, alive], prim[alive], directions)
    return stored + (keep[at],), (origins, directions, (power * bounce.weight)[:, alive],
                                  (bounced | (bounce.lobe == materials.LOBE_DIFFUSE))[alive], keep[alive])


@pytest.mark.parametrize("caustic", [False, True])
def test_a_compiled_photon_bounce_stores_and_sends_on_what_the_numpy_rules_do(hits, caustic):
    geometry, table, material_index, h, d = hits
    n = d.shape[1]
    rng = np.random.default_rng(11)
    power = rng.uniform(0.1, 1.0, (3, n)).astype(np.float32)
    bounced = rng.uniform(0, 1, n) < 0.5
    u = rng.random((4, n), dtype=np.float32)
    store = True
    want_stored, want_next = numpy_bounce(geometry, table, material_index, h, d, power, bounced, u, store, caustic)
    rows = lambda: np.empty((n, 3), np.float32)
    columns = lambda: np.empty((3, n), np.float32)
    next_o, next_d, next_power, next_bounced = rows(), rows(), rows(), np.empty(n, bool)
    ids = np.arange(n, dtype=np.int32)
    kept = [columns() for _ in range(4)] + [np.empty(n, bool)]
    kept_ids, next_ids = np.empty(n, np.int32), np.empty(n, np.int32)
    photons = PhotonRays(rows(), np.ascontiguousarray(d.T), np.ascontiguousarray(power.T), bounced, ids)
    out = PhotonRays(next_o, next_d, next_power, next_bounced, next_ids)
    alive, count = shading.photon_bounce(geometry.tables, material_table(table), material_index, h, photons, u,
                                         store, caustic, False, out, StoredPhotons(*kept, kept_ids))
    assert count == want_stored[0].shape[1] > 0
    for got, want in zip(kept[:4], want_stored[:4]):
        np.testing.assert_allclose(got[:, :count], want, rtol=1e-5, atol=2e-6)
    np.testing.assert_array_equal(kept[4][:count], want_stored[4])
    np.testing.assert_array_equal(kept_ids[:count], want_stored[5])     # each photon's id goes with it
    assert alive == want_next[0].shape[1] > 0
    if caustic:
        assert alive < 0.5 * len(np.flatnonzero(h.hit))        # the diffuse lobes end caustic paths
    got_next = (next_o[:alive].T, next_d[:alive].T, next_power[:alive].T)
    for got, want in zip(got_next, want_next[:3]):
        close = np.isclose(got, want, rtol=1e-4, atol=1e-5).all(axis=0)
        assert close.mean() > 0.999                 # numpy in float32: a grazing GGX sample, see above
        np.testing.assert_allclose(got, want, rtol=1e-2, atol=1e-3)
    np.testing.assert_array_equal(next_bounced[:alive], want_next[3])
    np.testing.assert_array_equal(next_ids[:alive], want_next[4])
    # the last bounce stores and sends nothing on
    alive, count_last = shading.photon_bounce(geometry.tables, material_table(table), material_index, h, photons,
                                              u, store, caustic, True, out, StoredPhotons(*kept, kept_ids))
    assert alive == 0 and count_last == count
