"""The installable extension: the zip that ./dev extension builds installs into Blender, loads its bundled wheels and renders.

Blender runs in a subprocess whose user directory (BLENDER_USER_RESOURCES) is
a temporary one, so nothing touches the real user configuration, and whose
Python path does not hold this repository: the engine it renders with is the
installed bl_ext.user_default.photon_map.
"""

import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile

import numpy as np
import pytest

from conftest import ROOT, sample_path
from photon_engine.core.rendering import film

pytestmark = [pytest.mark.blender, pytest.mark.slow]

sys.path.insert(0, os.path.join(ROOT, "tools"))
import build_extension  # noqa: E402

SAMPLE = sample_path("cornell_box")  # a file this Blender can read

EXTENSION = "bl_ext.user_default.photon_map"

# The first Blender session: install the zip from disk as a user would, enabled, and keep the preferences.
INSTALL = r"""
import json, sys
import bpy

bpy.ops.extensions.package_install_files(filepath=sys.argv[-1], repo="user_default", enable_on_install=True)
module = "%(module)s"
report = {"enabled": module in bpy.context.preferences.addons, "file": sys.modules[module].__file__,
          "engine": [cls.__module__ for cls in bpy.types.RenderEngine.__subclasses__()
                     if getattr(cls, "bl_idname", "") == "PHOTON_MAP"]}
bpy.ops.wm.save_userpref()
print("REPORT " + json.dumps(report), flush=True)
sys.modules[module + ".photon_engine.blender.compat"].exit_before_finalizing(0)
""" % {"module": EXTENSION}

# The next session: Blender puts the extensions' wheels first on its path at start-up; render the sample.
RENDER = r"""
import json, sys
import bpy

blend, out = sys.argv[-2:]
module = "%(module)s"
report = {"enabled_at_start": module in bpy.context.preferences.addons}
if not report["enabled_at_start"]:  # Blender as a Python module enables no add-ons from the preferences
    bpy.ops.preferences.addon_enable(module=module)
import warnings
with warnings.catch_warnings(record=True) as caught:  # each wheel loads cleanly with this Blender's numpy
    warnings.simplefilter("always")
    import embreex, OpenEXR, numba, llvmlite
report["wheels"] = {m.__name__: m.__file__ for m in (embreex, OpenEXR, numba, llvmlite)}
report["import_warnings"] = [f"{w.category.__name__}: {w.message}" for w in caught]
report["file"] = sys.modules[module].__file__
compat = sys.modules[module + ".photon_engine.blender.compat"]

bpy.ops.wm.open_mainfile(filepath=blend, load_ui=False)
scene = bpy.context.scene
scene.render.engine = "PHOTON_MAP"
scene.render.resolution_x = scene.render.resolution_y = 48
scene.render.resolution_percentage = 100
settings = scene.photon_map
settings.samples = 2
settings.global_photons = 20000
settings.caustic_photons = 5000
settings.final_gather_rays = 2
image = scene.render.image_settings
compat.set_file_format(image, "OPEN_EXR_MULTILAYER")
image.color_depth = "32"
scene.render.use_file_extension = False
scene.render.filepath = out
bpy.ops.render.render(write_still=True)
import os
report["kernel_cache"] = os.environ.get("PHOTON_MAP_CACHE_DIR", "")
report["extension_dir"] = os.path.dirname(sys.modules[module].__file__)
report["layer"] = scene.view_layers[0].name
report["engine"] = [cls.__module__ for cls in bpy.types.RenderEngine.__subclasses__()
                    if getattr(cls, "bl_idname", "") == "PHOTON_MAP"]
print("REPORT " + json.dumps(report), flush=True)
compat.exit_before_finalizing(0)  # Blender 4.2 as a module crashes while Python shuts down
""" % {"module": EXTENSION}


# Install a zip that this Blender should refuse; what is left on disk and what Blender said.
REFUSE = r"""
import io, json, os, sys, contextlib
import bpy

said = io.StringIO()
with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
    try:
        bpy.ops.extensions.package_install_files(filepath=sys.argv[-1], repo="user_default",
                                                 enable_on_install=True)
    except RuntimeError as error:
        print(error)
directory = bpy.utils.user_resource("EXTENSIONS", path="user_default")
report = {"enabled": "%(module)s" in bpy.context.preferences.addons, "said": said.getvalue(),
          "installed": sorted(n for n in os.listdir(directory) if not n.startswith(".")) if os.path.isdir(directory)
          else []}
print("REPORT " + json.dumps(report), flush=True)
""" % {"module": EXTENSION}


# The subprocesses still running, so that stop_early can end them.
_running = set()


def run(command, timeout, **options):
    """Run a command to its end (or kill it after `timeout` seconds): its exit code, stdout and stderr."""
    child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **options)
    _running.add(child)
    try:
        stdout, stderr = child.communicate(timeout=timeout)
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
        _running.discard(child)
    return child.returncode, stdout, stderr


def run_blender(script, *args, user, cwd, environ=None):
    """Run a script in a fresh Blender (the bpy module) whose user directory is `user`, in `environ` (this
    process's environment by default); its REPORT as a dict."""
    environ = os.environ if environ is None else environ
    env = {k: v for k, v in environ.items() if k != "PYTHONPATH"}  # the repository stays off the path
    env["BLENDER_USER_RESOURCES"] = str(user)
    path = cwd / "script.py"
    path.write_text(script)
    code, stdout, stderr = run([sys.executable, str(path), *map(str, args)], 600, cwd=cwd, env=env)
    lines = [line for line in stdout.splitlines() if line.startswith("REPORT ")]
    assert code == 0 and lines, stdout[-4000:] + stderr[-4000:]
    return dict(json.loads(lines[-1][len("REPORT "):]), stdout=stdout)


def _current_platform_or_skip():
    platform = build_extension.this_platform()
    if platform not in build_extension.PLATFORMS:
        pytest.skip(f"the extension is built for {', '.join(build_extension.PLATFORMS)}, not {platform}")
    return platform


def build(out, environ):
    """The extension for this platform, built into `out` by the README's command (wheels come from
    dist/wheels or PyPI), in `environ`."""
    code, stdout, stderr = run([sys.executable, os.path.join(ROOT, "tools", "build_extension.py"),
                                "--platform", build_extension.this_platform(), "--output-dir", str(out)],
                               900, cwd=ROOT, env=environ)
    if code != 0:
        # No silent pass: without the package index and without cached wheels the build cannot happen.
        pytest.fail("building the extension failed:\n" + stdout + stderr, pytrace=False)
    zips = sorted(out.glob("photon_map-*.zip"))
    assert len(zips) == 1, stdout
    return zips[0]


def install_and_render(built, folder, environ):
    """Install the built zip (a future of build's) into a fresh user directory, then render the sample in
    the next Blender (which compiles the kernels) and again in the one after (which loads them), in
    `environ`: the three Blenders' reports, the user directory and the first render's file."""
    user, cwd = folder / "user", folder / "work"
    user.mkdir()
    cwd.mkdir()
    installed = run_blender(INSTALL, built.result(), user=user, cwd=cwd, environ=environ)
    out = cwd / "render.exr"
    report = run_blender(RENDER, SAMPLE, out, user=user, cwd=cwd, environ=environ)
    again = run_blender(RENDER, SAMPLE, cwd / "again.exr", user=user, cwd=cwd, environ=environ)
    return installed, report, again, user, out


# The zip being built and the Blenders installing and rendering it, once started: {name: future or folder}.
_early = {}


def start_early():
    """Build the zip, then install it and render with it in turn (the first render compiles every kernel,
    minutes on one core), in a thread of this process that waits for the subprocesses. The session starts
    it as soon as it has collected a test of this module (conftest.py), so that it runs beside the other
    tests; the fixtures start it otherwise. Nothing is started on a platform the extension is not built for.
    The subprocesses run in this process's environment as it is now, whatever a test sets meanwhile."""
    from concurrent.futures import ThreadPoolExecutor
    if _early or build_extension.this_platform() not in build_extension.PLATFORMS:
        return
    folder = pathlib.Path(tempfile.mkdtemp(prefix="photon_map_extension_"))
    (folder / "zip").mkdir()
    (folder / "installed").mkdir()
    pool = ThreadPoolExecutor(1)                 # one job after the other: the build, then the Blenders
    environ = dict(os.environ)
    built = pool.submit(build, folder / "zip", environ)
    _early.update(folder=folder, pool=pool, built=built,
                  rendered=pool.submit(install_and_render, built, folder / "installed", environ))


def stop_early():
    """Cancel what has not started, end the Blender still running, and remove the folder."""
    from concurrent.futures import wait
    if not _early:
        return
    _early["pool"].shutdown(wait=False, cancel_futures=True)
    while not (_early["built"].done() and _early["rendered"].done()):
        for child in list(_running):
            child.kill()
        wait([_early["built"], _early["rendered"]], timeout=0.2)
    _early["pool"].shutdown(wait=True)
    shutil.rmtree(_early["folder"], ignore_errors=True)
    _early.clear()


@pytest.fixture(scope="module")
def extension_zip():
    """The extension for this platform, built by the README's command (start_early's build)."""
    _current_platform_or_skip()
    start_early()
    yield _early["built"].result()
    stop_early()


def test_the_zip_holds_the_engine_and_this_platforms_wheels_for_each_python_and_nothing_for_development(
        extension_zip):
    import zipfile
    names = zipfile.ZipFile(extension_zip).namelist()
    assert "__init__.py" in names and "blender_manifest.toml" in names
    assert "photon_engine/blender/engine.py" in names and "photon_engine/core/rendering/driver.py" in names
    wheels = sorted(tuple(n.split("/")[1].split("-")[i] for i in (0, 1, 2))
                    for n in names if n.startswith("wheels/"))
    expected = sorted((name.lower(), version, "cp" + python.replace(".", ""))
                      for python in build_extension.pythons(build_extension.this_platform())
                      for name, version in build_extension.wheels_for(build_extension.this_platform(), python).items())
    assert wheels == expected
    # Blender 4.2 to 5.0 and 5.1 to 5.3 (the Intel Mac zip: 4.2 and 4.5 alone)
    expected_pythons = {"cp311"} if build_extension.this_platform() == "macos-x64" else {"cp311", "cp313"}
    assert {python for _, _, python in wheels} == expected_pythons
    for prefix in ("tests/", "bench/", "docs/", "sample_blends/", "tools/", ".git", "dist/"):
        assert not any(n.startswith(prefix) for n in names), prefix
    assert not any("__pycache__" in n for n in names)


def test_blenders_validator_accepts_the_zip(bpy, extension_zip):
    tool = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")
    result = subprocess.run([sys.executable, tool, "validate", str(extension_zip)], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_installed_extension_renders_every_pass_with_its_own_wheels(extension_zip):
    installed, report, again, user, out = _early["rendered"].result()
    assert installed["enabled"], installed
    assert installed["file"].startswith(str(user)), installed
    assert installed["engine"] and all(m.startswith(EXTENSION) for m in installed["engine"]), installed

    assert report["file"].startswith(str(user)), report
    assert report["engine"] and all(m.startswith(EXTENSION) for m in report["engine"]), report
    for name, path in report["wheels"].items():
        assert path.startswith(str(user)), f"{name} was loaded from {path}, not from the extension's wheels"
    assert report["import_warnings"] == [], report["import_warnings"]

    passes = film.passes_from_channels(film.read_exr(out), layer=report["layer"])
    for name, channels in film.PASSES:
        assert name in passes, name
        assert passes[name].shape == (48, 48, len(channels)), name
        assert np.all(np.isfinite(passes[name])), name
    total = np.zeros_like(passes["Direct"])
    for name in film.LIGHT_TERMS:
        total += passes[name]
    np.testing.assert_array_equal(passes["Combined"][..., :3], total)
    # the box is lit: direct light on most pixels, and light bounced from the walls
    assert (passes["Direct"].sum(axis=2) > 0).mean() > 0.5
    assert passes["Indirect"].mean() > 0.01 * passes["Direct"].mean()

    # The first render compiled the kernels, said so, and cached them in the extension's user folder,
    # not inside the installed extension; the next Blender loads them from there.
    cache = report["kernel_cache"]
    assert cache.startswith(str(user)) and not cache.startswith(report["extension_dir"]), report
    assert "Photon Map: render kernels compiled in" in report["stdout"], report["stdout"][-3000:]
    cached = [name for _, _, files in os.walk(cache) for name in files if name.endswith(".nbi")]
    assert cached, f"nothing cached in {cache}"
    inside = [name for _, _, files in os.walk(report["extension_dir"]) for name in files
              if name.endswith((".nbi", ".nbc"))]
    assert inside == [], inside
    assert "Photon Map: render kernels loaded from" in again["stdout"], again["stdout"][-3000:]


def test_a_blender_outside_the_manifests_range_refuses_the_zip_and_installs_nothing(bpy, extension_zip, tmp_path):
    """The manifest's blender_version_max is the first version refused: a zip whose maximum is this Blender
    is turned away before anything is unpacked, and nothing is left enabled or on disk."""
    import zipfile
    here = "%d.%d.%d" % bpy.app.version
    refused = tmp_path / "refused.zip"
    with zipfile.ZipFile(extension_zip) as source, zipfile.ZipFile(refused, "w", zipfile.ZIP_DEFLATED) as target:
        for info in source.infolist():
            data = source.read(info.filename)
            if info.filename == "blender_manifest.toml":
                text = data.decode()
                assert 'blender_version_max = "' in text
                lines = [f'blender_version_max = "{here}"' if line.startswith("blender_version_max") else line
                         for line in text.splitlines()]
                data = ("\n".join(lines) + "\n").encode()
            target.writestr(info, data)
    user = tmp_path / "user"
    user.mkdir()
    report = run_blender(REFUSE, refused, user=user, cwd=tmp_path)
    assert not report["enabled"], report
    assert report["installed"] == [], report
    assert here in report["said"] and "maximum" in report["said"], report
