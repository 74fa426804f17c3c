"""Builds the installable extension: one photon_map-<version>-<platform>.zip per platform, each with the wheels it needs.

    ./dev extension [--platform NAME ...] [--output-dir DIR] [--offline] [--blender PATH]

Blender ships Python and numpy but not Embree, OpenEXR or numba, so each zip
bundles their wheels for its platform, once for each Python the supported
Blenders embed (3.11 and 3.13): Blender installs the wheels whose Python tag
matches its own. Wheels are downloaded once into dist/wheels/<platform>/
(ignored by git; --offline uses only what is there).
The repository root is the extension's source: this script copies it into a
temporary stage, adds the wheels and writes their list and the platforms into the
staged manifest (the committed manifest names neither, so the repository
stays a valid extension without them), then runs Blender's own builder
(`blender --command extension build` where a Blender binary is given or on
PATH, else blender_ext.py from the bpy module) with --split-platforms, and
validates every zip with Blender's validator. What a zip leaves out is the
manifest's [build] paths_exclude_pattern.
"""

import argparse
import glob
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MANIFEST = "blender_manifest.toml"

# The wheels each zip bundles, per Python version that a supported Blender
# embeds. Each set must load against the numpy of every Blender with that
# Python: Blender 4.2, 4.5 and 5.0 embed Python 3.11 and bundle numpy 1.24.3
# (4.2) or 1.26.4; 5.1, 5.2 and 5.3 embed Python 3.13 and bundle numpy 2.x
# (5.2.4 and 5.3.1: 2.5.5). numba 0.68 (with its llvmlite) supports numpy
# 1.22 to 2.5; embreex and OpenEXR are built against numpy 2's headers,
# which load on numpy 1.x as well.
WHEELS = {
    "3.11": {"embreex": "4.4.0.post1", "OpenEXR": "3.5.3", "numba": "0.68.1", "llvmlite": "0.50.0"},
    "3.13": {"embreex": "4.4.0.post1", "OpenEXR": "3.5.3", "numba": "0.68.1", "llvmlite": "0.50.0"},
}

# The Pythons of the Blenders built for each platform, where not all of them: Blender 5.0 and
# later have no build for Intel Macs, so the macos-x64 zip serves 4.2 and 4.5 (Python 3.11).
PLATFORM_PYTHONS = {"macos-x64": ["3.11"]}

# Versions that differ on a platform: numba 0.62 is the last with Intel Mac wheels (numpy 1.22 to
# 2.3, enough for Blender 4.2 and 4.5).
PLATFORM_WHEELS = {"macos-x64": {"numba": "0.62.1", "llvmlite": "0.45.1"}}

# Blender's platform name -> the wheel platform tags asked of pip. pip takes a
# macOS tag with every older macOS version, but a manylinux tag alone, so
# Linux lists each glibc from 2.28 (the floor of Blender's own Linux builds)
# down. embreex publishes macOS wheels for macOS 13 and later only, so the
# macOS zips need macOS 13 (Blender itself needs 11.2).
PLATFORMS = {
    "linux-x64": [f"manylinux_2_{minor}_x86_64" for minor in range(28, 16, -1)] + ["manylinux2014_x86_64"],
    "windows-x64": ["win_amd64"],
    "macos-arm64": ["macosx_13_0_arm64"],
    "macos-x64": ["macosx_13_0_x86_64"],
}

# What is never copied into the stage (big or machine-local); everything else
# is copied and the manifest's [build] section decides what ships.
STAGE_IGNORE = shutil.ignore_patterns(".git", ".venv*", "dist", "out", "__pycache__", "*.pyc", ".pytest_cache",
                                      "*.zip")


class BuildError(Exception):
    """A failure with a message for the person building."""


def log(message):
    print(message, flush=True)


def this_platform():
    """Blender's name for the platform this runs on, e.g. linux-x64."""
    import platform
    system = {"darwin": "macos"}.get(platform.system().lower(), platform.system().lower())
    machine = {"x86_64": "x64", "amd64": "x64", "aarch64": "arm64"}.get(platform.machine().lower(),
                                                                       platform.machine().lower())
    return f"{system}-{machine}"


def _normalized(name):
    return re.sub(r"[-_.]+", "_", name).lower()


def cached_wheel(directory, name, version, abi):
    """The path of name==version's wheel built for the CPython ABI `abi` (cp311, cp313) in directory, or None."""
    for path in sorted(glob.glob(os.path.join(directory, "*.whl"))):
        parts = os.path.basename(path)[:-len(".whl")].split("-")
        if (len(parts) >= 5 and _normalized(parts[0]) == _normalized(name) and parts[1] == version
                and abi in parts[-2].split(".")):
            return path
    return None


def pythons(platform):
    """The Python versions (X.Y) whose wheels the zip for `platform` bundles."""
    return PLATFORM_PYTHONS.get(platform, list(WHEELS))


def wheels_for(platform, python):
    """{name: version} of the wheels the zip for `platform` bundles for Python `python` (X.Y)."""
    return {**WHEELS[python], **{name: version for name, version in PLATFORM_WHEELS.get(platform, {}).items()
                                 if name in WHEELS[python]}}


def fetch_wheels(platform, cache, offline):
    """Paths of the WHEELS of each Python that a Blender for `platform` embeds, downloading those not in
    cache/<platform>/."""
    directory = os.path.join(cache, platform)
    os.makedirs(directory, exist_ok=True)
    paths = []
    for python in pythons(platform):
        wheels = wheels_for(platform, python)
        abi = "cp" + python.replace(".", "")
        for name, version in wheels.items():
            path = cached_wheel(directory, name, version, abi)
            if path is None:
                if offline:
                    raise BuildError(f"{name}=={version} for {platform} and Python {python} is not in {directory} "
                                     "and --offline was given")
                log(f"  downloading {name}=={version} for {platform}, Python {python}")
                tags = [arg for tag in PLATFORMS[platform] for arg in ("--platform", tag)]
                command = [sys.executable, "-m", "pip", "download", "--disable-pip-version-check", "--no-deps",
                           "--only-binary=:all:", *tags, "--python-version", python,
                           "--implementation", "cp", "--abi", abi, "-d", directory, f"{name}=={version}"]
                result = subprocess.run(command, capture_output=True, text=True)
                path = cached_wheel(directory, name, version, abi)
                if result.returncode != 0 or path is None:
                    lines = (result.stderr + result.stdout).strip().splitlines()
                    said = list(dict.fromkeys(line.strip() for line in lines
                                              if line.startswith(("ERROR", "WARNING"))))
                    raise BuildError(f"could not download the wheel {name}=={version} for {platform} "
                                     f"({PLATFORMS[platform][0]}, Python {python}); the build needs the package "
                                     f"index, or the wheel already in {directory}. pip said:\n  "
                                     + "\n  ".join(said[:3] or lines[-1:] or ["nothing"]))
            paths.append(path)
    return paths


def staged_manifest(text, platforms, wheels):
    """The manifest with `platforms` and `wheels` added as top-level keys (before the first table)."""
    if re.search(r"^\s*(platforms|wheels)\s*=", text, re.MULTILINE):
        raise BuildError(f"{MANIFEST} already sets platforms or wheels; this build writes them itself")
    lines = [f"platforms = {json.dumps(list(platforms))}", "wheels = ["]
    lines += [f"    {json.dumps('./wheels/' + os.path.basename(w))}," for w in wheels] + ["]", ""]
    generated = "# Written by tools/build_extension.py\n" + "\n".join(lines)
    table = re.search(r"^\[", text, re.MULTILINE)
    at = table.start() if table else len(text)
    return text[:at] + generated + "\n" + text[at:]


def blender_ext_script():
    """blender_ext.py, Blender's extension builder, from the installed bpy module."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        raise BuildError("neither a Blender binary (--blender, or blender on PATH) nor the bpy module is available "
                         "to run Blender's extension builder")
    for location in spec.submodule_search_locations:
        found = glob.glob(os.path.join(location, "*", "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py"))
        if found:
            return found[0]
    raise BuildError("the bpy module has no scripts/addons_core/bl_pkg/cli/blender_ext.py")


def builder_command(blender):
    """The command prefix that runs Blender's extension tool: [..., 'build' | 'validate' follows]."""
    if blender:
        return [blender, "--command", "extension"]
    return [sys.executable, blender_ext_script()]


def run_builder(prefix, *args):
    result = subprocess.run([*prefix, *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"Blender's extension tool failed ({' '.join(args[:1])}):\n"
                         + (result.stdout + result.stderr).strip())
    return result.stdout


def build(platforms, output_dir, cache, offline=False, blender=None):
    """Build and validate one zip per platform; returns their paths."""
    unknown = [p for p in platforms if p not in PLATFORMS]
    if unknown:
        raise BuildError(f"unknown platform {', '.join(unknown)}; choose from {', '.join(PLATFORMS)}")
    # A stage of its own for each build, so that builds at the same time do not meet.
    stage = os.path.join(tempfile.mkdtemp(prefix="photon_map_stage_"), "photon_map")
    try:
        return _build_staged(stage, platforms, output_dir, cache, offline, blender)
    finally:
        shutil.rmtree(os.path.dirname(stage), ignore_errors=True)


def _build_staged(stage, platforms, output_dir, cache, offline, blender):
    shutil.copytree(ROOT, stage, ignore=STAGE_IGNORE)
    # The cache may sit inside the root (the default dist/): never ship it.
    for name in os.listdir(stage):
        if os.path.realpath(os.path.join(ROOT, name)) == os.path.realpath(cache):
            shutil.rmtree(os.path.join(stage, name))
    wheels_dir = os.path.join(stage, "wheels")
    os.makedirs(wheels_dir, exist_ok=True)
    wheels = []
    for platform in platforms:
        for path in fetch_wheels(platform, os.path.join(cache, "wheels"), offline):
            shutil.copy2(path, wheels_dir)
            wheels.append(path)
    with open(os.path.join(ROOT, MANIFEST), encoding="utf-8") as handle:
        text = handle.read()
    with open(os.path.join(stage, MANIFEST), "w", encoding="utf-8") as handle:
        handle.write(staged_manifest(text, platforms, wheels))

    prefix = builder_command(blender)
    os.makedirs(output_dir, exist_ok=True)
    version = re.search(r'^version\s*=\s*"([^"]+)"', text, re.MULTILINE).group(1)
    ext_id = re.search(r'^id\s*=\s*"([^"]+)"', text, re.MULTILINE).group(1)
    zips = [os.path.join(output_dir, f"{ext_id}-{version}-{p.replace('-', '_')}.zip") for p in platforms]
    for path in zips:
        if os.path.exists(path):
            os.remove(path)
    run_builder(prefix, "build", "--source-dir", stage, "--output-dir", os.path.abspath(output_dir),
                "--split-platforms")
    for path in zips:
        if not os.path.isfile(path):
            raise BuildError(f"Blender's builder did not write {path}")
        run_builder(prefix, "validate", path)
    return zips


def main(argv=None):
    parser = argparse.ArgumentParser(prog="./dev extension", description=__doc__.split("\n\n")[0])
    parser.add_argument("--platform", action="append", choices=list(PLATFORMS), default=None,
                        help="build for this platform only (repeatable; default: all of "
                             + ", ".join(PLATFORMS) + ")")
    parser.add_argument("--this-platform", action="store_true", help="build for the platform this runs on only")
    parser.add_argument("--output-dir", default=os.path.join(ROOT, "dist"), help="where the zips go (default: dist/)")
    parser.add_argument("--cache", default=os.path.join(ROOT, "dist"),
                        help="where downloaded wheels are kept, under wheels/ (default: dist/)")
    parser.add_argument("--offline", action="store_true", help="use only wheels already downloaded")
    parser.add_argument("--blender", default=shutil.which("blender"),
                        help="a Blender binary to build with (default: blender on PATH, else the bpy module)")
    args = parser.parse_args(argv)
    platforms = args.platform or ([this_platform()] if args.this_platform else list(PLATFORMS))
    started = time.perf_counter()
    try:
        zips = build(platforms, args.output_dir, args.cache, offline=args.offline, blender=args.blender)
    except BuildError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    for path in zips:
        log(f"{os.path.relpath(path)}: {os.path.getsize(path) / 1e6:.1f} MB, validated")
    log(f"built {len(zips)} zip{'s' if len(zips) != 1 else ''} in {time.perf_counter() - started:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
