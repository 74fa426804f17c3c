"""Shared fixtures: Blender (bpy) loaded once per session with the engine registered."""

import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="session")
def bpy():
    """The bpy module with Photon Map registered. Each test starts from an empty file itself."""
    import bpy as module

    import photon_engine
    photon_engine.register()
    return module


@pytest.fixture
def empty_blend(bpy):
    """An empty Blender file (no objects, no camera, no world)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


# Makes one sample with sample_blends/make_samples.py and saves it where told, in a Blender of its own.
_MAKE_SAMPLE = """
import sys
sys.path[:0] = [sys.argv[1], sys.argv[2]]
import make_samples
make_samples.SAMPLES[sys.argv[3]]()
make_samples.save(sys.argv[4])
from photon_engine.blender import compat
compat.exit_before_finalizing(0)
"""


def sample_path(name):
    """Path of sample_blends/<name>.blend, or of the same scene in a file the installed Blender can read.

    The stored samples are saved by Blender 5.0, whose file format Blender
    before 4.5 cannot read; for those the sample script makes the scene
    afresh, once per version of the script, in a subprocess (so that this
    process's Blender state is left alone).
    """
    import hashlib
    import tempfile
    from importlib.metadata import version

    stored = os.path.join(ROOT, "sample_blends", f"{name}.blend")
    blender = tuple(int(part) for part in version("bpy").split(".")[:2])
    if blender >= (4, 5):
        return stored
    script = os.path.join(ROOT, "sample_blends", "make_samples.py")
    with open(script, "rb") as handle:
        digest = hashlib.sha256(handle.read()).hexdigest()[:12]
    path = os.path.join(tempfile.gettempdir(), f"photon_map_samples_{version('bpy')}_{digest}", f"{name}.blend")
    if not os.path.exists(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
        partial = path + ".partial.blend"
        subprocess.run([sys.executable, "-c", _MAKE_SAMPLE, ROOT, os.path.dirname(script), name, partial],
                       check=True, capture_output=True, timeout=300)
        os.replace(partial, path)
    return path


def as_the_viewport_renders(settings, passes):
    """A render's settings for the image of `passes` of the viewport's passes, as its module's docstrings state
    them (core/rendering/viewport.py), written out here rather than asked of it: one sample a pixel, at most
    50,000 photons a map and one gather ray, photons over the whole scene (no importance), no time limit."""
    from dataclasses import replace
    return replace(settings, passes=passes, time_limit=0.0, samples=1, importance=False,
                   global_photons=min(settings.global_photons, 50_000),
                   caustic_photons=min(settings.caustic_photons, 50_000),
                   final_gather_rays=min(settings.final_gather_rays, 1))


def run_cli(*args, env=None, timeout=600):
    """Run `python -m photon_engine ...` in a fresh interpreter; returns the CompletedProcess."""
    full_env = dict(os.environ)
    full_env["PYTHONPATH"] = ROOT + os.pathsep + full_env.get("PYTHONPATH", "")
    full_env.update(env or {})
    return subprocess.run([sys.executable, "-m", "photon_engine", *args], cwd=ROOT, env=full_env,
                          capture_output=True, text=True, timeout=timeout)


# A test module whose tests wait for subprocesses that take minutes on one core whatever else runs (each
# compiles every kernel from nothing) has them started as soon as the tests are collected, when one of its
# tests is to run: it defines start_early(), which starts them (once, without waiting for them), and
# stop_early(), which ends whatever is still running. They then run beside the rest of the suite, on the
# core that its single-threaded parts leave idle, instead of after it; the tests wait for them as before.
_started_early = []


def pytest_collection_finish(session):
    if session.config.option.collectonly:
        return
    modules = {id(module): module for module in (getattr(item, "module", None) for item in session.items)
               if hasattr(module, "start_early")}
    for module in modules.values():
        _started_early.append(module)
        module.start_early()


_exit_status = []


def pytest_sessionfinish(session, exitstatus):
    for module in _started_early:
        module.stop_early()
    _exit_status.append(int(exitstatus))


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """Blender 4.2 as a Python module crashes while Python shuts down: end with pytest's own status first."""
    if sys.modules.get("bpy") is None or not _exit_status:
        return      # the core's tests alone, or Blender never loaded: Python shuts down as usual
    try:
        from photon_engine.blender import compat
    except ImportError:     # a bpy that cannot load the add-on has nothing to finalize either
        return
    compat.exit_before_finalizing(_exit_status[-1])
