"""Deliberate defects, to show that an accuracy test fails on the errors it is there to catch.

Loaded as a pytest plugin with the defect named in PHOTON_MAP_DEFECT:

    PHOTON_MAP_DEFECT=bright:Direct ./dev test -p defects tests/blender/test_against_cycles.py -k cornell

A defect changes what the renderer returns or emits, in Python, without touching the compiled kernels (so
that nothing is compiled again):
- bright:PASS    the pass 3% too bright (and Combined, which sums it, with it);
- moved:PASS     the pass moved by one pixel to the right (and Combined with it);
- cosine         each photon an area light emits takes its cosine to the light's normal once more
                 (1.5 cos, the mean kept), and a point light's, its cosine to the vertical (2 |cos|);
- none           nothing changed: the test must pass.
bench/defects.py runs a list of tests against each defect and prints which fail.
"""

import os

import numpy as np

DEFECT = os.environ.get("PHOTON_MAP_DEFECT", "none")
COMBINED = "Combined"


def changed_passes(passes, defect):
    """A copy of `passes` (name -> (h, w, c)) with `defect` applied."""
    kind, _, name = defect.partition(":")
    if name not in passes:
        raise KeyError(f"defect {defect!r}: the render has no pass {name!r} (it has {', '.join(passes)})")
    out = dict(passes)
    before = passes[name]
    if kind == "bright":
        after = before * np.float32(1.03)
    elif kind == "moved":
        after = np.roll(before, 1, axis=1)
    else:
        raise ValueError(f"unknown defect {defect!r}")
    out[name] = after.astype(before.dtype)
    if name != COMBINED and COMBINED in passes:
        combined = passes[COMBINED].copy()
        combined[..., :3] += (after - before)[..., :3]
        out[COMBINED] = combined
    return out


def _wrap_render(defect):
    from photon_engine import core
    from photon_engine.core.rendering import driver

    original = driver.render

    def render(*args, **kwargs):
        result = original(*args, **kwargs)
        result.passes = changed_passes(result.passes, defect)
        return result

    driver.render = render
    core.render = render


def _wrap_emission():
    from photon_engine.core.lights.area import Area
    from photon_engine.core.lights.emission import Photons
    from photon_engine.core.lights.point import Point

    def with_cosine(method, factor):
        def emit(self, *args, **kwargs):
            p = method(self, *args, **kwargs)
            return Photons(p.origins, p.directions, (p.power * factor(self, p.directions)).astype(np.float32))
        return emit

    def area_cosine(light, directions):
        return 1.5 * np.maximum(np.einsum("i,ij->j", light.normal[:, 0].astype(np.float32), directions), 0.0)

    def vertical_cosine(light, directions):
        return 2.0 * np.abs(directions[2])

    for cls, factor in ((Area, area_cosine), (Point, vertical_cosine)):
        for name in ("emit", "emit_toward"):
            setattr(cls, name, with_cosine(getattr(cls, name), factor))


def pytest_configure(config):
    if DEFECT == "none":
        return
    if DEFECT == "cosine":
        _wrap_emission()
    else:
        changed_passes({"X": np.zeros((1, 1, 3), np.float32)}, DEFECT.split(":")[0] + ":X")   # a known kind
        _wrap_render(DEFECT)


def pytest_report_header(config):
    return f"deliberate defect: {DEFECT}"
