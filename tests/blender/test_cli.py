"""The command line: help, frames and animations, the progress bar, exit codes, Ctrl+C."""

import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import ROOT, run_cli, sample_path
from photon_engine.__main__ import frame_path
from photon_engine.core.rendering import film

pytestmark = pytest.mark.blender

SAMPLE = sample_path("cornell_box")  # a file this Blender can read
SMALL = ("--set", "render.resolution_percentage=5", "--set", "photon_map.samples=1",
         "--set", "photon_map.global_photons=5000")


def test_help_names_every_option_and_the_exit_codes():
    result = run_cli("render", "--help")
    assert result.returncode == 0
    for option in ("--output", "--frame", "--animation", "--frame-start", "--frame-end", "--set", "--scene",
                   "--quiet"):
        assert option in result.stdout, option
    top = run_cli("--help")
    assert top.returncode == 0 and "130" in top.stdout and "render" in top.stdout


def test_frame_paths_follow_blenders_hash_convention():
    assert frame_path("/o/shot_####", 7, True) == "/o/shot_0007"
    assert frame_path("/o/shot_##_v2", 7, True) == "/o/shot_07_v2"
    assert frame_path("/o/shot_", 12, True) == "/o/shot_0012"
    assert frame_path("/o/still", 12, False) == "/o/still"
    assert frame_path("/o#/still", 3, False) == "/o#/still"   # only the file name is numbered


def test_an_animation_writes_every_frame_traces_photons_once_and_shows_progress(tmp_path):
    result = run_cli("render", SAMPLE, "-o", str(tmp_path / "shot_###"), "-a", "-s", "2", "-e", "4", *SMALL)
    assert result.returncode == 0, result.stderr
    for frame in (2, 3, 4):
        passes = film.passes_from_channels(film.read_exr(tmp_path / f"shot_{frame:03d}.exr"), layer="ViewLayer")
        assert passes["Combined"].shape[:2] == (25, 25)   # 5% of 512, as Blender rounds it
        assert (tmp_path / f"shot_{frame:03d}.png").stat().st_size > 100
    assert not (tmp_path / "shot_001.exr").exists() and not (tmp_path / "shot_005.exr").exists()
    assert result.stdout.count("Photon Map: global map: 5,000 photons emitted") == 1
    assert result.stdout.count("photon maps reused from memory") == 2
    # not a terminal: the bar is a line per tenth, ending at 100% for each frame
    bars = [line for line in result.stderr.splitlines() if "[" in line and "%" in line]
    assert sum("100.0%" in line for line in bars) == 3
    assert all(line.startswith("frame ") for line in bars)
    quiet = run_cli("render", SAMPLE, "-o", str(tmp_path / "q"), "-q", *SMALL)
    assert quiet.returncode == 0 and "%" not in quiet.stderr


def _moving_camera_file(bpy, path):
    """The Cornell box sample, small, its camera moving from frame 1 to frame 3; saved at path."""
    import make_samples
    scene = make_samples.cornell_box(resolution=32)
    camera = scene.camera
    scene.frame_start, scene.frame_end = 1, 3
    camera.keyframe_insert("location", frame=1)
    camera.location.x += 0.6
    camera.keyframe_insert("location", frame=3)
    scene.photon_map.global_photons, scene.photon_map.caustic_photons = 5000, 0
    scene.photon_map.samples = 1
    make_samples.save(str(path))
    return scene


def test_a_moving_cameras_frames_share_photons_placed_for_all_of_them(bpy, tmp_path):
    _moving_camera_file(bpy, tmp_path / "moving.blend")
    result = run_cli("render", str(tmp_path / "moving.blend"), "-o", str(tmp_path / "f_#"), "-a")
    assert result.returncode == 0, result.stderr
    assert result.stdout.count("Photon Map: global map: 5,000 photons emitted") == 1
    assert result.stdout.count("photon maps reused from memory") == 2
    assert result.stdout.count("camera paths from 3 view(s)") == 3
    # Photons Where Seen off: the maps follow no camera, and are traced once too
    off = run_cli("render", str(tmp_path / "moving.blend"), "-o", str(tmp_path / "g_#"), "-a",
                  "--set", "photon_map.importance=False")
    assert off.returncode == 0, off.stderr
    assert off.stdout.count("Photon Map: global map: 5,000 photons emitted") == 1 and "camera paths" not in off.stdout


def test_an_animation_blender_renders_in_the_background_places_photons_for_every_frame(bpy, tmp_path):
    from photon_engine.blender import engine
    scene = _moving_camera_file(bpy, tmp_path / "moving.blend")
    scene.render.filepath = str(tmp_path / "anim_")
    bpy.ops.render.render(animation=True, scene=scene.name)
    record = engine.LAST_RENDER[(scene.name, scene.view_layers[0].name)]
    seen = [line for line in record["notes"] if line.startswith("importance:")]
    assert seen and "from 3 view(s)" in seen[0], record["notes"]
    # the last frame read the first frame's maps
    assert record["stats"]["maps_source"] == "memory", record["notes"]


def test_bad_frame_options_are_refused_before_any_work(tmp_path):
    only_start = run_cli("render", SAMPLE, "-o", str(tmp_path / "x"), "-s", "3")
    assert only_start.returncode == 2 and "--animation" in only_start.stderr
    empty = run_cli("render", SAMPLE, "-o", str(tmp_path / "x"), "-a", "-s", "5", "-e", "4")
    assert empty.returncode == 2 and "empty" in empty.stderr
    both = run_cli("render", SAMPLE, "-o", str(tmp_path / "x"), "-a", "-f", "3")
    assert both.returncode == 2
    assert not list(tmp_path.iterdir())


def test_an_output_that_cannot_be_written_fails_in_one_line(tmp_path):
    (tmp_path / "file").write_text("in the way")
    result = run_cli("render", SAMPLE, "-o", str(tmp_path / "file" / "out"), "-q", *SMALL)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert lines[-1].startswith("error: ") and "Traceback" not in result.stderr


def interrupted_render(out, settings, stream, waited_for, timeout, program=("-m", "photon_engine"), again=None):
    """Run the command line's render of SAMPLE into `out` with --set `settings`, send it Ctrl+C once
    `stream` ("stdout" or "stderr") shows the text `waited_for` (and again `again` seconds later, checking that
    it still runs then); returns (process, seconds from the last signal to its end, its stdout, its stderr).
    program: the interpreter's arguments that run the command line."""
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    command = [sys.executable, *program, "render", SAMPLE, "-o", str(out)]
    if stream == "stdout":
        command.append("-q")     # the progress bar, unread on stderr meanwhile, could fill its pipe
    for setting in settings:
        command += ["--set", setting]
    process = subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    try:
        for line in getattr(process, stream):
            if waited_for in line:
                break
        process.send_signal(signal.SIGINT)
        if again is not None:
            time.sleep(again)
            assert process.poll() is None, "the first Ctrl+C ended the render before its next progress report"
            process.send_signal(signal.SIGINT)
        sent = time.monotonic()
        rest = process.communicate(timeout=timeout)
        return process, time.monotonic() - sent, rest[0], rest[1]
    finally:
        if process.poll() is None:
            process.kill()


@pytest.mark.slow
def test_ctrl_c_cancels_promptly_with_its_exit_code(tmp_path):
    # sent once photons are being traced (20 M photons take far longer than the test allows)
    process, seconds, _, rest = interrupted_render(
        tmp_path / "long", ("photon_map.global_photons=20000000", "render.resolution_percentage=10"), "stderr",
        "Tracing global photons", 60)
    assert seconds < 20
    assert process.returncode == 130
    assert "error: cancelled" in rest
    assert not list(tmp_path.iterdir())   # no partial frame was written


# The command line with an export that takes a minute and reports no progress (as a heavy scene's can): a
# first Ctrl+C is honoured at the next progress report only, so a second one has to stop it.
_SILENT_EXPORT = """
import runpy, sys, time
from photon_engine.blender import export
scene_from_depsgraph = export.scene_from_depsgraph
def silent(*args, **kwargs):
    print("exporting", flush=True)
    for _ in range(600):
        time.sleep(0.1)
    return scene_from_depsgraph(*args, **kwargs)
export.scene_from_depsgraph = silent
runpy.run_module("photon_engine", run_name="__main__", alter_sys=True)
"""


def test_a_second_ctrl_c_stops_at_once_with_one_line_and_its_exit_code(tmp_path):
    settings = [setting for setting in SMALL if setting != "--set"]
    process, seconds, _, err = interrupted_render(tmp_path / "x", settings, "stdout", "exporting", 60,
                                                  program=("-c", _SILENT_EXPORT), again=1.0)
    assert seconds < 15                        # the export alone would take 60 s
    assert process.returncode == 130, err
    # one line, the reason: no traceback of the interrupt from Blender
    assert err.strip().splitlines() == ["error: cancelled at frame 1"], err
    assert not list(tmp_path.iterdir())        # no partial frame was written


@pytest.mark.parametrize("assignment, shown", [
    ("photon_map.global_photons=-5", "-5"), ("photon_map.samples=0", "=0"), ("photon_map.max_radius=nan", "nan"),
    ("photon_map.max_radius=inf", "inf"), ("photon_map.global_gather=20000", "20000"),
    ("photon_map.samples=many", "many"), ("photon_map.caustic_photons=5000000000", "5000000000"),
])
def test_an_out_of_range_setting_is_refused_naming_it_and_its_value(bpy, tmp_path, capsys, assignment, shown):
    from photon_engine.__main__ import main
    code = main(["render", SAMPLE, "-o", str(tmp_path / "x"), "-q", "--set", assignment])
    err = capsys.readouterr().err
    assert code == 2, err
    name = assignment.split("=")[0].split(".")[1]
    assert len(err.strip().splitlines()) == 1 and err.startswith("error: "), err
    assert name in err and shown in err, err
    assert not list(tmp_path.iterdir())


def test_a_missing_scene_file_is_named_by_its_path(bpy, tmp_path, capsys, monkeypatch):
    from photon_engine.__main__ import main
    monkeypatch.chdir(tmp_path)
    code = main(["render", os.path.join("shots", "nope.blend"), "-o", "x"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.strip() == f"error: no such .blend file: {tmp_path / 'shots' / 'nope.blend'}", err


def test_a_cancelled_render_leaves_blender_usable(bpy, tmp_path):
    import blend
    from photon_engine.blender import engine
    bpy.ops.wm.open_mainfile(filepath=SAMPLE)
    scene = bpy.context.scene
    blend.small_render(scene, 24, 24, samples=2)
    engine.map_cache().clear()
    seen = []
    cancel = lambda fraction, message: seen.append(fraction) or fraction < 0.1
    engine.progress_listeners.append(cancel)
    try:
        blend.render_passes(bpy, scene, tmp_path / "cancelled.exr")   # writes what it has: nothing, black
    finally:
        engine.progress_listeners.remove(cancel)
    assert engine.LAST_RENDER[(scene.name, "ViewLayer")]["summary"] == "cancelled"
    assert max(seen) < 0.3    # stopped during photon tracing
    passes = blend.render_passes(bpy, scene, tmp_path / "after.exr")
    assert np.all(np.isfinite(passes["Combined"])) and passes["Combined"].mean() > 0.01


@pytest.mark.slow
def test_ctrl_c_after_a_pass_writes_the_passes_done(tmp_path):
    settings = [setting for setting in SMALL if setting != "--set"] + ["photon_map.passes=0",
                                                                       "photon_map.time_limit=600"]
    process, _, _, err = interrupted_render(tmp_path / "kept", settings, "stdout", "pass 2 done", 120)
    assert process.returncode == 130, err
    found = re.search(r"error: cancelled at frame 1, which was written with the (\d+) pass\(es\) done", err)
    assert found and int(found.group(1)) >= 2, err
    passes = film.passes_from_channels(film.read_exr(tmp_path / "kept.exr"), layer="ViewLayer")
    assert np.all(np.isfinite(passes["Combined"])) and passes["Combined"][..., :3].mean() > 0.01
    assert (tmp_path / "kept.png").stat().st_size > 100


def test_a_progressive_render_in_blender_keeps_its_passes_when_cancelled(bpy, tmp_path):
    import blend
    from photon_engine.blender import engine
    bpy.ops.wm.open_mainfile(filepath=SAMPLE)
    scene = bpy.context.scene
    blend.small_render(scene, 24, 24, samples=2)
    scene.photon_map.passes = 4
    full = blend.render_passes(bpy, scene, tmp_path / "full.exr")
    record = engine.LAST_RENDER[(scene.name, "ViewLayer")]
    assert record["stats"]["passes"] == 4 and "4 passes" in record["summary"]
    cancel = lambda fraction, message: not message.startswith("Pass 3")
    engine.progress_listeners.append(cancel)
    try:
        kept = blend.render_passes(bpy, scene, tmp_path / "kept.exr")
    finally:
        engine.progress_listeners.remove(cancel)
    record = engine.LAST_RENDER[(scene.name, "ViewLayer")]
    assert record["stats"]["passes"] == 2 and record["stats"]["cancelled"]
    assert "cancelled, kept" in record["summary"]
    # two passes of the same render: as bright as four, within their noise
    assert kept["Combined"][..., :3].mean() == pytest.approx(full["Combined"][..., :3].mean(), rel=0.1)
    assert not np.array_equal(kept["Combined"], full["Combined"])
