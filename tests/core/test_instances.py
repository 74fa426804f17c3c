"""Instances: a mesh held once and drawn at many places renders as the same mesh copied into the world does."""

import numpy as np
import pytest

from photon_engine.core import AreaLight, Camera, SceneBuilder, Settings, SunLight, render
from photon_engine.core.rays.camera import look_at, orthographic, perspective
from photon_engine.core.rays.geometry import Geometry
from photon_engine.core.scene.records import validate
from scenes import icosphere, quad

BALLS = 40


def placements(count=BALLS, seed=3):
    """(4, 4) matrices: turned about z, scaled unevenly, every seventh mirrored, spread over the floor."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        a = rng.uniform(0.0, 2.0 * np.pi)
        scale = np.diag(rng.uniform(0.6, 1.4, 3))
        if k % 7 == 0:
            scale[0, 0] *= -1.0
        turn = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
        m = np.eye(4)
        m[:3, :3] = turn @ scale
        m[:3, 3] = (rng.uniform(-2.5, 2.5), rng.uniform(-2.5, 2.5), 0.3)
        out.append(m)
    return out


def balls(instanced, image=None, **row):
    """A floor under BALLS smooth balls of one mesh (material `row`; `image` (h, w, 3) its colour at the
    balls' UVs), each placed by placements(), as instances of the mesh or as copies of it moved into the
    world (the normals turned as an exporter turns them), lit by an area light, seen in perspective."""
    b = SceneBuilder()
    if image is not None:
        row = dict(row, texture=b.texture("stripes", image, "CLOSEST"), texture_use=1)
    floor = b.material("floor", diffuse=(0.6, 0.6, 0.6))
    ball = b.material("ball", **(row or dict(diffuse=(0.8, 0.2, 0.1), specular=(0.1,) * 3, roughness=0.3)))
    v, f = quad(4.0)
    b.add_mesh("Floor", v, f, material=floor)
    sv, sf = icosphere(0.25, subdivisions=2)
    normals = (sv / 0.25)[sf]
    uv = sv[sf][..., :2] / 0.5 + 0.5
    prototype = b.add_prototype(sv, sf, corner_normals=normals, material=ball, uv=uv) if instanced else None
    for k, m in enumerate(placements()):
        if instanced:
            b.add_instance(prototype, m, f"Ball {k}")
        else:
            turned = normals.reshape(-1, 3) @ np.linalg.inv(m[:3, :3])
            turned = (turned / np.linalg.norm(turned, axis=1, keepdims=True)).reshape(-1, 3, 3)
            b.add_mesh(f"Ball {k}", sv @ m[:3, :3].T + m[:3, 3], sf, corner_normals=turned, material=ball, uv=uv)
    light = AreaLight("Light", np.array([0.0, 0.0, 4.0]), np.array([0.5, 0.0, 0.0]), np.array([0.0, 0.5, 0.0]),
                      np.array([0.0, 0.0, -1.0]), np.full(3, 300.0))
    camera = Camera(look_at((0.0, -6.0, 4.0), (0.0, 0.0, 0.0)), perspective(np.radians(50.0), 96, 72), 96, 72)
    return b.build(camera=camera, lights=[light])


def test_instances_hold_their_mesh_once():
    flat, instanced = balls(False), balls(True)
    ball = len(icosphere(0.25, subdivisions=2)[1])
    assert flat.instances is None and flat.triangle_count == 2 + BALLS * ball
    assert instanced.triangle_count == 2 + ball and len(instanced.instances) == BALLS
    assert instanced.instances.prototypes.tolist() == [[2, ball]]
    # where they are drawn: the same bounds as the copies'
    np.testing.assert_allclose(np.array(instanced.bounds()) + instanced.origin, np.array(flat.bounds()) + flat.origin,
                               atol=1e-5)


def test_instances_render_as_their_copies_do():
    """Camera rays find the same surfaces (Direct, Normal, Albedo to float rounding); the terms photons carry
    diverge as any change of a photon's path does, and agree in the mean."""
    settings = Settings(samples=4, global_photons=40_000, caustic_photons=20_000)
    flat, _ = validate(balls(False))
    instanced, warnings = validate(balls(True))
    assert not warnings
    ours = render(instanced, settings)
    a, b = render(flat, settings).passes, ours.passes
    ball = len(icosphere(0.25, subdivisions=2)[1])
    assert f"instances: {BALLS} of 1 mesh(es) holding {ball} triangles, {BALLS * ball:,} triangles drawn" in ours.log
    for name in ("Direct", "Normal", "Albedo", "Depth"):
        np.testing.assert_allclose(b[name], a[name], atol=2e-4, rtol=1e-4, err_msg=name)
    for name in ("Indirect", "Photon Map", "Combined"):
        assert abs(b[name].mean() - a[name].mean()) <= 0.02 * a[name].mean(), name
    assert np.all(np.isfinite(b["Combined"]))


def test_rays_meet_instances_where_they_meet_the_copies():
    """The nearest hits of random rays: the same triangle of the same ball, at the same distance."""
    flat, _ = validate(balls(False))
    instanced, _ = validate(balls(True))
    g_flat = Geometry(flat.positions, flat.triangles, flat.corner_normals)
    g_inst = Geometry(instanced.positions, instanced.triangles, instanced.corner_normals, instanced.instances)
    rng = np.random.default_rng(1)
    n = 20_000
    origins = np.vstack([rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), np.full(n, 2.0)]).astype(np.float32)
    directions = np.vstack([rng.normal(0, 0.3, n), rng.normal(0, 0.3, n), -np.ones(n)])
    directions = (directions / np.linalg.norm(directions, axis=0)).astype(np.float32)
    hf, hi = g_flat.intersect(origins, directions), g_inst.intersect(origins, directions)
    assert np.array_equal(hf.prim >= 0, hi.prim >= 0)
    ball = len(icosphere(0.25, subdivisions=2)[1])
    on = hf.prim >= 2
    nt = instanced.triangle_count
    # flat: ball k's triangle j is row 2 + k * ball + j; instanced: (k + 1) * nt + 2 + j
    k, j = divmod(hf.prim[on] - 2, ball)
    assert np.array_equal(hi.prim[on], (k + 1) * nt + 2 + j)
    assert np.array_equal(hi.prim[~on], hf.prim[~on])
    np.testing.assert_allclose(hi.t[on], hf.t[on], rtol=1e-5, atol=1e-5)
    # the world frames there: the same points and normals
    sf = g_flat.surface(hf.prim[on], hf.u[on], hf.v[on], directions[:, on])
    si = g_inst.surface(hi.prim[on], hi.u[on], hi.v[on], directions[:, on])
    np.testing.assert_allclose(si.points, sf.points, atol=1e-4)
    np.testing.assert_allclose(si.ng, sf.ng, atol=1e-4)
    np.testing.assert_allclose(si.ns, sf.ns, atol=1e-3)
    assert np.array_equal(si.front, sf.front)
    shadowed_flat = g_flat.occluded(origins, directions, np.full(n, 3.0, np.float32))
    shadowed_inst = g_inst.occluded(origins, directions, np.full(n, 3.0, np.float32))
    assert np.mean(shadowed_flat != shadowed_inst) < 1e-3


def test_a_mesh_drawn_once_or_that_emits_is_drawn_as_world_triangles():
    b = SceneBuilder()
    glow = b.material("glow", emission=(5.0, 5.0, 5.0))
    grey = b.material("grey")
    v, f = quad(0.5)
    lamp = b.add_prototype(v, f, material=glow)
    once = b.add_prototype(v, f, material=grey)
    for k in range(3):
        m = np.eye(4)
        m[:3, 3] = (k, 0.0, 1.0)
        b.add_instance(lamp, m, f"Lamp {k}")
    b.add_instance(once, np.eye(4), "Once")
    scene = b.build(camera=Camera(look_at((0, -5, 2), (0, 0, 0)), perspective(1.0, 8, 8), 8, 8))
    assert scene.instances is None and scene.triangle_count == 8
    assert len(scene.emissive_triangles()) == 6          # the lights are built from the world's triangles


def test_instances_whose_matrix_is_broken_are_left_out_by_name():
    b = SceneBuilder()
    v, f = quad(0.5)
    mesh = b.add_prototype(v, f)
    good = np.eye(4)
    flat = np.diag([1.0, 0.0, 1.0, 1.0])
    broken = np.eye(4)
    broken[0, 3] = np.nan
    for name, m in (("Good", good), ("Good 2", good), ("Flat", flat), ("Broken", broken)):
        b.add_instance(mesh, m, name)
    sun = SunLight("Sun", np.array([0.0, 0.0, -1.0]), np.full(3, 1.0), 0.0)
    scene, warnings = validate(b.build(camera=Camera(look_at((0, 0, 5), (0, 0, 0), up=(0, 1, 0)),
                                                     orthographic(2.0, 8, 8), 8, 8, orthographic=True),
                                       lights=[sun]))
    assert len(scene.instances) == 2
    assert any("'Flat'" in w and "flat" in w for w in warnings), warnings
    assert any("'Broken'" in w and "not finite" in w for w in warnings), warnings
    out = render(scene, Settings(samples=1, global_photons=1000, caustic_photons=0, final_gather_rays=0)).passes
    assert np.all(np.isfinite(out["Combined"])) and out["Direct"].max() > 0.0


@pytest.mark.parametrize("what", ["alpha", "texture"])
def test_instances_read_their_holes_and_textures_as_their_copies(what):
    """A ball whose alpha is 0.5 (holes chosen per hit) or whose colour is an image at its UVs: drawn by
    instances, it renders as its copies do."""
    if what == "alpha":
        row = dict(diffuse=(0.8, 0.2, 0.1), alpha=0.5)
    else:
        stripes = np.zeros((8, 8, 3), np.float32)
        stripes[::2, :, 0] = 1.0
        stripes[1::2, :, 2] = 1.0
        row = dict(diffuse=(1.0, 1.0, 1.0), image=stripes)
    settings = Settings(samples=4, global_photons=20_000, caustic_photons=0)
    a = render(validate(balls(False, **row))[0], settings).passes
    b = render(validate(balls(True, **row))[0], settings).passes
    if what == "texture":
        np.testing.assert_allclose(b["Albedo"], a["Albedo"], atol=2e-4)
        np.testing.assert_allclose(b["Direct"], a["Direct"], atol=2e-4, rtol=1e-4)
        assert b["Albedo"][..., 2].max() > 0.5 and b["Albedo"][..., 0].max() > 0.5      # both stripes seen
    else:
        # holes are a hash of the hit's triangle number, which an instance's differs in: the same share
        for name in ("Direct", "Albedo"):
            assert abs(b[name].mean() - a[name].mean()) <= 0.03 * a[name].mean(), name


def test_instances_copied_into_the_world_render_as_the_copies(monkeypatch):
    """Where Embree's instances cannot be loaded, a scene's instances are copied into the world, with a
    warning: the same triangles as the copies', the same image."""
    flat, _ = validate(balls(False))
    instanced, _ = validate(balls(True))
    copied = instanced.flattened()
    assert copied.instances is None and copied.triangle_count == flat.triangle_count
    settings = Settings(samples=2, global_photons=20_000, caustic_photons=0)
    from photon_engine.core.rays import embree

    def missing():
        raise OSError("no Embree 4 library found")
    monkeypatch.setattr(embree, "library", missing)
    out = render(instanced, settings)
    assert any("instances could not be loaded" in w and f"{BALLS}" in w for w in out.warnings), out.warnings
    a = render(flat, settings).passes
    for name in ("Direct", "Normal", "Albedo"):
        np.testing.assert_allclose(out.passes[name], a[name], atol=2e-4, rtol=1e-4, err_msg=name)


def test_a_mesh_whose_instances_are_all_left_out_is_not_drawn():
    """Its rows stay in the table, in the mesh's own space: no ray may meet them there."""
    b = SceneBuilder()
    v, f = quad(4.0)
    b.add_mesh("Floor", v, f, material=b.material("floor", diffuse=(0.5,) * 3))
    v, f = quad(1.0, z=1.0)
    mesh = b.add_prototype(v, f, material=b.material("roof", diffuse=(0.5,) * 3))
    broken = np.eye(4)
    broken[1, 3] = np.inf
    b.add_instance(mesh, broken, "Roof")
    b.add_instance(mesh, broken, "Roof 2")
    sun = SunLight("Sun", np.array([0.0, 0.0, -1.0]), np.full(3, 2.0), 0.0)
    camera = Camera(look_at((0, 0, 5), (0, 0, 0), up=(0, 1, 0)), orthographic(4.0, 16, 16), 16, 16, orthographic=True)
    scene, warnings = validate(b.build(camera=camera, lights=[sun], rebase=False))
    assert len(scene.instances) == 0 and any("'Roof'" in w for w in warnings)
    out = render(scene, Settings(samples=1, global_photons=2000, caustic_photons=0, final_gather_rays=0)).passes
    # the floor in full sun everywhere: no roof over its middle
    np.testing.assert_allclose(out["Direct"], 0.5 * 2.0 / np.pi, rtol=1e-3)


def test_a_scene_of_instances_alone_far_from_the_origin():
    """No world triangles at all, and instances 1e5 away, built without the builder's rebasing (validate()
    rebases the scene: the meshes kept in their own space, the instances moved): the balls render as their
    copies do, built rebased (copies built where they are would be rounded to float32 there)."""
    far = np.array([1e5, -2e5, 3e4])

    def shifted(instanced, rebase):
        b = SceneBuilder()
        ball = b.material("ball", diffuse=(0.7, 0.7, 0.7))
        sv, sf = icosphere(0.25, subdivisions=2)
        normals = (sv / 0.25)[sf]
        prototype = b.add_prototype(sv, sf, corner_normals=normals, material=ball) if instanced else None
        for k, m in enumerate(placements(10)):
            m = m.copy()
            m[:3, 3] += far
            if instanced:
                b.add_instance(prototype, m, f"Ball {k}")
            else:
                turned = normals.reshape(-1, 3) @ np.linalg.inv(m[:3, :3])
                turned = (turned / np.linalg.norm(turned, axis=1, keepdims=True)).reshape(-1, 3, 3)
                b.add_mesh(f"Ball {k}", sv @ m[:3, :3].T + m[:3, 3], sf, corner_normals=turned, material=ball)
        sun = SunLight("Sun", np.array([0.3, 0.2, -1.0]) / np.linalg.norm([0.3, 0.2, -1.0]), np.full(3, 2.0), 0.0)
        camera = Camera(look_at(far + (0.0, 0.0, 8.0), far, up=(0.0, 1.0, 0.0)), orthographic(6.0, 48, 48), 48, 48,
                        orthographic=True)
        return validate(b.build(camera=camera, lights=[sun], rebase=rebase))[0]
    flat, instanced = shifted(False, True), shifted(True, False)
    assert instanced.world_triangles == 0 and len(instanced.instances) == 10
    assert np.abs(instanced.origin - far).max() < 5.0        # rebased near the balls
    settings = Settings(samples=2, global_photons=5000, caustic_photons=0, final_gather_rays=0)
    a, b = render(flat, settings).passes, render(instanced, settings).passes
    assert b["Direct"].max() > 0.1
    np.testing.assert_allclose(b["Direct"], a["Direct"], atol=2e-3)
    np.testing.assert_allclose(b["Normal"], a["Normal"], atol=2e-3)


def test_instanced_glass_focuses_light_as_its_copies_do():
    """Glass balls drawn by instances: the caustic photons are aimed at each instance (specular_targets
    places each one's box), and the caustics they focus on the floor hold the light the copies' do."""
    from photon_engine.core.photons.tracing import specular_targets
    row = dict(diffuse=(0.0,) * 3, transmission=(1.0,) * 3, ior=1.5, roughness=0.0)
    flat, _ = validate(balls(False, **row))
    instanced, _ = validate(balls(True, **row))
    targets_flat = specular_targets(flat, Geometry(flat.positions, flat.triangles, flat.corner_normals))
    targets = specular_targets(instanced, Geometry(instanced.positions, instanced.triangles,
                                                   instanced.corner_normals, instanced.instances))
    assert targets is not None and targets.centers.shape == targets_flat.centers.shape
    # the targets hold every ball's every corner where it is drawn
    corners = (flat.positions[flat.triangles[2:]].reshape(-1, 3) + flat.origin - instanced.origin).T     # (3, k)
    gap = np.linalg.norm(corners[:, :, None] - targets.centers[:, None, :], axis=0)          # (k, targets)
    assert np.all((gap <= targets.radii[None, :] * (1 + 1e-6)).any(axis=1))
    settings = Settings(samples=2, global_photons=20_000, caustic_photons=200_000, final_gather_rays=0)
    a, b = render(flat, settings).passes, render(instanced, settings).passes
    assert a["Caustics"].mean() > 0.0
    assert abs(b["Caustics"].mean() - a["Caustics"].mean()) <= 0.05 * a["Caustics"].mean()
