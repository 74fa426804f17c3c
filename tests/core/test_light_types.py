"""A new light type needs only its own module: a disk light, written here against the Light interface with
the area kind's compiled row and registered for a record type of its own, renders as the built-in elliptical
area light of the same disk does, bit for bit."""

from dataclasses import dataclass, replace

import numpy as np
import pytest

from photon_engine.core import AreaLight, Settings, render
from photon_engine.core.lights import direct
from photon_engine.core.lights.base import Light, register
from photon_engine.core.lights.build import build_lights
from photon_engine.core.lights.emission import photons, sample_cones
from photon_engine.core.rays import sampling
from photon_engine.core.rays.geometry import Geometry
from photon_engine.core.rays.sampling import column
from photon_engine.core.scene.records import LightRecord, validate
from scenes import cornell_box


@dataclass(frozen=True)
class DiskLight(LightRecord):
    name: str
    center: np.ndarray   # (3,)
    normal: np.ndarray   # (3,) unit, the side that emits
    radius: float
    power: np.ndarray    # (3,) W, one-sided
    camera_visible: bool = False

    def problem(self):
        return None if self.radius > 0.0 else "disk light of zero radius"

    def moved(self, origin):
        return replace(self, center=np.asarray(self.center, np.float64) - origin)


@register(DiskLight)
class Disk(Light):
    """A Lambertian disk of radiance P / (pi A): the area kind's row with an elliptical shape."""

    has_shape = True

    def __init__(self, record):
        self.name = record.name
        normal = np.asarray(record.normal, np.float64) / np.linalg.norm(record.normal)
        t, b = sampling.orthonormal_basis(normal.reshape(3, 1))
        self.center, self.normal = column(record.center), column(normal)
        self.half_u, self.half_v = column(t[:, 0] * record.radius), column(b[:, 0] * record.radius)
        self.area = float(np.pi * record.radius ** 2)
        self.radiance = column(np.asarray(record.power, np.float64) / (np.pi * self.area))
        self.camera_visible = bool(record.camera_visible)

    def direct_row(self, row):
        for at, value in ((direct.A_CENTER, self.center), (direct.A_HALF_U, self.half_u),
                          (direct.A_HALF_V, self.half_v), (direct.A_NORMAL, self.normal),
                          (direct.A_RADIANCE, self.radiance)):
            row[at:at + 3] = value[:, 0]
        row[direct.A_ELLIPSE], row[direct.A_AREA], row[direct.A_TAN_HALF] = 1.0, self.area, -1.0
        return direct.AREA

    def power(self):
        return self.radiance[:, 0].astype(np.float64) * np.pi * self.area

    def _points(self, u):
        xy = sampling.uniform_disk(u[0], u[1])
        return self.center + xy[0] * self.half_u + xy[1] * self.half_v

    def emit(self, n, rng):
        origins = self._points(rng.random((2, n)))
        normal = np.broadcast_to(self.normal.astype(np.float64), (3, n))
        local = sampling.cosine_hemisphere(rng.random(n), rng.random(n))
        directions = sampling.to_world(local, np.ascontiguousarray(normal))
        return photons(origins, directions, self.power()[:, None] * ((local[2] > 0.0) / n))

    def emit_toward(self, n, rng, targets):
        origins = self._points(rng.random((2, n)))
        directions, pdf = sample_cones(origins, targets, rng)
        cos = np.einsum("ij,ij->j", np.broadcast_to(self.normal.astype(np.float64), (3, n)), directions)
        return photons(origins, directions, self.radiance.astype(np.float64) * (np.maximum(cos, 0.0) * self.area
                                                                               / (n * pdf)))


RADIUS, POWER = 0.25, np.full(3, 40.0)


def _scenes():
    """The Cornell box lit by the disk light, and by the built-in area light of the same disk; built far from
    the origin, so that validation moves both lights (LightRecord.moved) with the geometry."""
    box = cornell_box(width=24, height=24, offset=(3000.0, -2000.0, 500.0), rebase=False)
    center, normal = box.lights[0].center, np.array([0.0, 0.0, -1.0])
    disk = DiskLight("Disk", center, normal, RADIUS, POWER)
    runtime = Disk(disk)
    ellipse = AreaLight("Ellipse", center, runtime.half_u[:, 0].astype(np.float64),
                        runtime.half_v[:, 0].astype(np.float64), normal, POWER, shape="ELLIPSE")
    return replace(box, lights=(disk,)), replace(box, lights=(ellipse,))


def test_the_new_light_type_is_built_and_compiled_as_the_area_light_it_matches():
    lights = []
    for scene in _scenes():
        scene, warnings = validate(scene)
        assert not warnings
        lights.append(build_lights(scene, Geometry(scene.positions, scene.triangles))[0])
    assert type(lights[0]) is Disk and type(lights[1]) is not Disk
    np.testing.assert_array_equal(lights[0].power(), lights[1].power())
    a, b = direct.LightTable.build(lights[:1]), direct.LightTable.build(lights[1:])
    assert list(a.kinds) == list(b.kinds) == [direct.AREA]
    np.testing.assert_array_equal(a.rows, b.rows)
    assert list(a.shaped) == list(b.shaped) == [True]


@pytest.mark.slow
def test_a_disk_light_of_its_own_module_renders_as_the_built_in_elliptical_area_light():
    settings = Settings(global_photons=20_000, caustic_photons=0, samples=2, final_gather_rays=2, seed=3)
    with_disk, with_ellipse = (render(s, settings) for s in _scenes())
    assert not with_disk.warnings
    assert with_disk.passes["Direct"].mean() > 0.01 and with_disk.passes["Indirect"].mean() > 0.001
    assert set(with_disk.passes) == set(with_ellipse.passes)
    for name, image in with_ellipse.passes.items():
        np.testing.assert_array_equal(with_disk.passes[name], image, err_msg=name)
