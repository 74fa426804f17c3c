"""The compiled kernels: every one compiled once, for the types a render passes, and cached where a folder allows."""

import os
import pathlib
import shutil
import subprocess
import sys
import tempfile

import pytest

from conftest import ROOT
from photon_engine.core.kernels import jit


# Warms the kernels up, then renders every kind of map read (estimates, lookups, walls, the indirect cache):
# the signatures each kernel has before and after, in a process of its own (so that no other test's calls
# count).
_SIGNATURES = """
import json
from dataclasses import replace
from photon_engine.core import Settings, render
from photon_engine.core.kernels import jit, warm_up
from scenes import cornell_box


def signatures():
    return {kernel.name.removeprefix("photon_engine.core."): [str(s) for s in kernel.dispatcher.signatures]
            for kernel in jit.KERNELS if kernel.dispatcher.signatures}


warm_up.warm_up()
before = signatures()
settings = Settings(global_photons=20_000, caustic_photons=20_000, samples=2, final_gather_rays=2)
lit = []
for s in (settings, replace(settings, final_gather_rays=0)):
    out = render(cornell_box(spheres=True, width=24, height=24), s)
    lit.append(bool(out.passes["Caustics"].sum() > 0.0 and out.passes["Indirect"].sum() > 0.0))
print(json.dumps({"before": before, "after": signatures(), "lit": lit}))
"""


def test_a_render_runs_on_the_kernels_warm_up_compiled_and_no_others():
    import json
    result = json.loads(run_child({}, _SIGNATURES)[-1])
    assert result["lit"] == [True, True]
    assert {"maps.photon_map._estimate_serial", "maps.irradiance._lookup_serial", "maps.kdtree._build_parallel"} <= set(
        result["before"])
    # a kernel compiled again for other argument types would cost seconds in the middle of a render
    assert result["after"] == result["before"]


# Prints where kernels are cached, then renders a little: in a process of its own, with the folders given.
_CHILD = """
import numpy as np
from photon_engine.core import Settings, render
from photon_engine.core.kernels import jit, warm_up
from scenes import cornell_box
print(jit.cache_directory())
print(warm_up.warm_up())
out = render(cornell_box(width=8, height=8), Settings(global_photons=2000, samples=1, final_gather_rays=1))
print(bool(np.all(np.isfinite(out.passes["Combined"]))) and out.passes["Direct"].sum() > 0)
"""


def start_child(env, script=None):
    """A fresh interpreter running a script (_CHILD by default) with `env` added, started. What it prints
    goes to files, which hold any amount of it however long the child runs before it is finished."""
    full = {k: v for k, v in os.environ.items() if k not in (jit.CACHE_ENV, "XDG_CACHE_HOME")}
    full.update(env, PYTHONPATH=os.pathsep.join([ROOT, os.path.join(ROOT, "tests"), os.path.join(ROOT, "sample_blends")]))
    output = (tempfile.TemporaryFile("w+"), tempfile.TemporaryFile("w+"))
    child = subprocess.Popen([sys.executable, "-c", script or _CHILD], env=full, stdout=output[0],
                             stderr=output[1], text=True)
    child.output = output
    return child


def finish_child(child):
    """The last lines a started child prints, once it has ended well."""
    try:
        child.wait(timeout=900)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()
        raise
    out, err = (file.seek(0) or file.read() for file in child.output)
    for file in child.output:
        file.close()
    assert child.returncode == 0, err[-3000:]
    return out.strip().splitlines()[-3:]


def run_child(env, script=None):
    """The last lines a script (_CHILD by default) prints, run in a fresh interpreter with `env` added."""
    return finish_child(start_child(env, script))


# The two children that compile every kernel from nothing, once started: {name: (folder, child)}.
_early = {}
_folders = []


def start_early():
    """Start the two children that compile every kernel from nothing (each takes minutes on one core),
    side by side: one caching into a folder it names, one with no writable folder at all. The session
    starts them as soon as it has collected a test of this module (conftest.py), so that they run beside
    the other tests; `compiling` starts them here otherwise."""
    if _early:
        return
    base = pathlib.Path(tempfile.mkdtemp(prefix="photon_map_jit_"))
    _folders.append(base)
    folder = base / "cache" / "kernels"
    blocker = base / "blocked" / "a file"
    blocker.parent.mkdir()
    blocker.write_text("not a folder")
    # neither the folder named nor the per-user cache folder can be made (both lie under a file)
    _early.update(cached=(folder, start_child({jit.CACHE_ENV: str(folder)})),
                  blocked=(blocker, start_child({jit.CACHE_ENV: str(blocker / "kernels"),
                                                 "XDG_CACHE_HOME": str(blocker), "HOME": str(blocker)})))


def stop_early():
    """End the children still running and remove their folders."""
    for _, child in _early.values():
        if child.poll() is None:
            child.kill()
            child.wait()
    while _folders:
        shutil.rmtree(_folders.pop(), ignore_errors=True)


@pytest.fixture(scope="module")
def compiling():
    """The two children that compile every kernel from nothing (start_early's), started."""
    start_early()
    yield _early
    stop_early()


def test_kernels_are_cached_in_the_folder_named_and_load_from_it_the_next_time(compiling):
    folder, child = compiling["cached"]
    where, said, rendered = finish_child(child)
    assert where.startswith(str(folder)) and rendered == "True"   # a folder of its own for these sources
    assert said.startswith("render kernels compiled in") and str(folder) in said
    assert any(name.endswith(".nbi") for _, _, files in os.walk(folder) for name in files)
    where, said, rendered = run_child({jit.CACHE_ENV: str(folder)})
    assert said.startswith("render kernels loaded from") and rendered == "True"


def test_without_a_writable_folder_the_kernels_are_compiled_and_the_render_still_works(compiling):
    _, child = compiling["blocked"]
    where, said, rendered = finish_child(child)
    assert where == "None" and rendered == "True"
    assert said.startswith("render kernels compiled in") and "no writable folder" in said


def test_one_parallel_kernel_at_a_time_and_none_from_a_batch_thread(monkeypatch):
    import threading

    from photon_engine.core.kernels import threads as parallel
    monkeypatch.setattr(parallel, "WORKERS", 2)
    seen, inside, go_on = [], threading.Event(), threading.Event()

    def first():
        with parallel.compiled_call("kdtree_query") as threads:
            seen.append(("first", threads))
            inside.set()
            go_on.wait(10)

    thread = threading.Thread(target=first)
    thread.start()
    inside.wait(10)
    with parallel.compiled_call("kdtree_query") as threads:      # while the first holds the parallel slot
        seen.append(("second", threads))
    go_on.set()
    thread.join()
    with parallel.compiled_call("kdtree_query") as threads:      # free again
        seen.append(("after", threads))
    batch = []
    parallel.run_batches(lambda b: batch.append(_threads_in_a_call(parallel)), 2)
    assert seen == [("first", 2), ("second", 1), ("after", 2)] and batch == [1, 1]


def _threads_in_a_call(parallel):
    with parallel.compiled_call("kdtree_query") as threads:
        return threads
