"""The core's tests run, and pytest exits 0, where the bpy module cannot be imported at all."""

import os
import subprocess
import sys

from conftest import ROOT

# Installed as sitecustomize in the child: every import of Blender's modules fails as if none were installed.
_NO_BLENDER = """
import sys

class NoBlender:
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in ("bpy", "_bpy", "mathutils", "bl_math", "bpy_extras"):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None

sys.meta_path.insert(0, NoBlender())
"""


def test_the_core_tests_pass_and_exit_0_without_blender(tmp_path):
    (tmp_path / "sitecustomize.py").write_text(_NO_BLENDER)
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    probe = subprocess.run([sys.executable, "-c", "import bpy"], env=env, capture_output=True, text=True)
    assert probe.returncode != 0 and "No module named 'bpy'" in probe.stderr      # the stand-in works
    run = subprocess.run([sys.executable, "-m", "pytest", "tests/core/test_sources.py", "-q", "-p", "no:cacheprovider"],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    assert "2 passed" in run.stdout
