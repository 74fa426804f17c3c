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


def run_cli(*args, env=None, timeout=600):
    """Run `python -m photon_engine ...` in a fresh interpreter; returns the CompletedProcess."""
    full_env = dict(os.environ)
    full_env["PYTHONPATH"] = ROOT + os.pathsep + full_env.get("PYTHONPATH", "")
    full_env.update(env or {})
    return subprocess.run([sys.executable, "-m", "photon_engine", *args], cwd=ROOT, env=full_env,
                          capture_output=True, text=True, timeout=timeout)
