"""Command line: render a .blend with Photon Map through the bpy module, writing a multilayer EXR of every pass.

    python -m photon_engine render scene.blend -o OUT [-f N | -a [-s START] [-e END]] [--set NAME=VALUE ...]

does what `blender -b scene.blend -E PHOTON_MAP -o OUT -f N` (or `-a`) does
where a Blender binary is installed: OUT.exr (every pass, float32) and OUT.png
(Combined through the scene's colour management) per frame. The .blend file
is never modified. A progress bar goes to stderr; a failure exits non-zero
with a one-line reason.
"""

import argparse
import os
import re
import signal
import sys
import time

# Exit codes.
OK, RENDER_FAILED, USAGE, CANCELLED = 0, 1, 2, 130


class Failure(Exception):
    """A one-line reason to stop, and the exit code that goes with it."""

    def __init__(self, reason, code=RENDER_FAILED):
        super().__init__(reason)
        self.code = code


def _parser():
    parser = argparse.ArgumentParser(
        prog="python -m photon_engine",
        description="Render Blender scenes with the Photon Map engine, without a Blender binary.",
        epilog="Exit codes: 0 rendered, 1 the render failed, 2 bad arguments or input, 130 cancelled (Ctrl+C).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="render")
    r = sub.add_parser(
        "render", help="render frames of a .blend into multilayer EXRs and PNGs",
        description="Render a .blend with Photon Map: per frame, OUTPUT.exr (every pass, 32-bit float) and "
                    "OUTPUT.png (Combined with the scene's view transform).",
        epilog="Animation output: a run of # in OUTPUT is replaced by the frame number padded to its length "
               "(out/shot_#### -> out/shot_0007.exr); without #, the frame number is appended as four digits. "
               "Photon maps are traced once for all frames when only the camera moves.")
    r.add_argument("blend", help="the .blend file to render")
    r.add_argument("-o", "--output", required=True, metavar="OUTPUT",
                   help="output path without extension")
    frames = r.add_mutually_exclusive_group()
    frames.add_argument("-f", "--frame", type=int, default=None, help="render this frame (default: the file's current)")
    frames.add_argument("-a", "--animation", action="store_true", help="render the scene's frame range")
    r.add_argument("-s", "--frame-start", type=int, default=None, metavar="START",
                   help="with -a: first frame (default: the scene's)")
    r.add_argument("-e", "--frame-end", type=int, default=None, metavar="END",
                   help="with -a: last frame (default: the scene's)")
    r.add_argument("--scene", default=None, help="scene name (default: the file's active scene)")
    r.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a setting by its path from the scene, e.g. --set photon_map.samples=64 "
                        "or --set render.resolution_x=256 (repeatable; out-of-range values are refused)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    return parser


def _assign(scene, assignment):
    """Apply 'path.to.attr=value' to the scene, converting value to the attribute's type."""
    if "=" not in assignment:
        raise Failure(f"--set {assignment!r}: expected NAME=VALUE", USAGE)
    path, text = assignment.split("=", 1)
    *owners, attr = path.strip().split(".")
    target = scene
    for name in owners:
        if not hasattr(target, name):
            raise Failure(f"--set {assignment!r}: the scene has no '{name}'", USAGE)
        target = getattr(target, name)
    if not hasattr(target, attr):
        raise Failure(f"--set {assignment!r}: '{'.'.join(owners) or 'scene'}' has no setting '{attr}'", USAGE)
    current = getattr(target, attr)
    try:
        if isinstance(current, bool):
            value = text.strip().lower() in ("1", "true", "yes", "on")
        elif isinstance(current, int):
            value = int(text)
        elif isinstance(current, float):
            value = float(text)
        else:
            value = text
    except (TypeError, ValueError) as error:
        raise Failure(f"--set {assignment!r}: {error}", USAGE) from None
    prop = target.bl_rna.properties.get(attr) if hasattr(target, "bl_rna") else None
    if prop is not None and prop.type in ("INT", "FLOAT") and not isinstance(value, bool):
        # Blender would clamp silently; a value out of range on the command line is a mistake
        if not (prop.hard_min <= value <= prop.hard_max):
            raise Failure(f"--set {assignment!r}: {path} must be between {prop.hard_min} and {prop.hard_max}",
                          USAGE)
    try:
        setattr(target, attr, value)
    except (TypeError, ValueError, AttributeError) as error:
        raise Failure(f"--set {assignment!r}: {error}", USAGE) from None


def frame_path(output, frame, animation):
    """The output path (without extension) of `frame`."""
    hashes = re.search(r"#+", os.path.basename(output))
    if hashes:
        head = output[:len(output) - len(os.path.basename(output))]
        name = os.path.basename(output)
        return head + name[:hashes.start()] + f"{frame:0{len(hashes.group())}d}" + name[hashes.end():]
    return f"{output}{frame:04d}" if animation else output


class ProgressBar:
    """A bar on stderr: redrawn in place on a terminal, a line per tenth elsewhere (logs of a farm)."""

    WIDTH = 30

    def __init__(self, stream=sys.stderr, enabled=True):
        self.stream, self.enabled = stream, enabled
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.label, self.last_tenth, self.last_draw = "", -1, 0.0

    def start(self, label):
        self.label, self.last_tenth = label, -1

    def __call__(self, fraction, message):
        if not self.enabled:
            return
        fraction = min(max(float(fraction), 0.0), 1.0)
        filled = int(round(fraction * self.WIDTH))
        line = f"{self.label} [{'#' * filled}{'.' * (self.WIDTH - filled)}] {100 * fraction:5.1f}% {message}"
        if self.tty:
            now = time.monotonic()
            if now - self.last_draw >= 0.1 or fraction >= 1.0:
                self.stream.write("\r" + line[:120].ljust(120))
                self.stream.flush()
                self.last_draw = now
        elif int(fraction * 10) > self.last_tenth:
            self.last_tenth = int(fraction * 10)
            self.stream.write(line + "\n")
            self.stream.flush()

    def finish(self):
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def render(args):
    """Render the frames `args` asks for, each into OUTPUT.exr and OUTPUT.png."""
    scene = _open_scene(args)
    frames = _frames(args, scene)
    output = os.path.abspath(args.output)
    if output.lower().endswith(".exr"):
        output = output[:-4]
    bar = ProgressBar(enabled=not args.quiet)

    def listener(fraction, message):
        bar(fraction, message)
        return not INTERRUPTED

    from .blender import engine, export
    engine.progress_listeners.append(listener)
    if len(frames) > 1 and scene.photon_map.importance:
        # photons are placed for every frame's camera, so that the frames share one set of maps
        engine.animation_views[scene.name] = export.animation_views(scene, frames)
    try:
        for number, frame in enumerate(frames, 1):
            bar.start(f"frame {frame} ({number}/{len(frames)})")
            _render_frame(scene, frame, frame_path(output, frame, args.animation), bar)
    finally:
        engine.progress_listeners.remove(listener)
        engine.animation_views.pop(scene.name, None)


def _open_scene(args):
    """The scene of args.blend to render, with the engine picked and --set applied; its settings checked."""
    import bpy

    from . import register
    from .blender.properties import to_settings
    from .core import SettingsError

    blend = os.path.abspath(args.blend)
    if not os.path.isfile(blend):
        raise Failure(f"no such .blend file: {blend}", USAGE)
    if (args.frame_start is not None or args.frame_end is not None) and not args.animation:
        raise Failure("-s/--frame-start and -e/--frame-end go with -a/--animation", USAGE)
    register()
    try:
        bpy.ops.wm.open_mainfile(filepath=blend, load_ui=False)
    except RuntimeError as error:
        raise Failure(f"cannot open {blend}: {str(error).strip()}", USAGE) from None
    register()  # loading a file keeps the classes, but be safe after a factory reset
    if args.scene and args.scene not in bpy.data.scenes:
        raise Failure(f"the file has no scene named {args.scene!r}", USAGE)
    scene = bpy.data.scenes[args.scene] if args.scene else bpy.context.scene
    scene.render.engine = "PHOTON_MAP"
    for assignment in args.set:
        _assign(scene, assignment)
    try:
        to_settings(scene).validate()
    except SettingsError as error:
        raise Failure(f"the scene's settings cannot be rendered: {error}", USAGE) from None
    return scene


def _frames(args, scene):
    """The frame numbers to render: the range with -a, else -f's frame or the file's current one."""
    if not args.animation:
        return [scene.frame_current if args.frame is None else args.frame]
    start = scene.frame_start if args.frame_start is None else args.frame_start
    end = scene.frame_end if args.frame_end is None else args.frame_end
    if end < start:
        raise Failure(f"the frame range {start}..{end} is empty", USAGE)
    return list(range(start, end + 1, max(1, scene.frame_step)))


def _render_frame(scene, frame, out, bar):
    """Render `frame` and write out.exr (every pass) and out.png (Combined through the view transform)."""
    import bpy

    from .blender import compat
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    scene.frame_set(frame)
    try:
        bpy.ops.render.render(scene=scene.name)
    except RuntimeError as error:
        bar.finish()
        reason = str(error).strip().removeprefix("Error:").strip()
        raise Failure(reason.splitlines()[0] if reason else "the render failed") from None
    bar.finish()
    kept = _passes_kept(scene)
    if INTERRUPTED and not kept:
        # nothing is written, so no earlier output is overwritten by a partial frame
        raise Failure(f"cancelled at frame {frame}", CANCELLED)
    result = bpy.data.images["Render Result"]
    image = scene.render.image_settings
    compat.set_file_format(image, "OPEN_EXR_MULTILAYER")
    image.color_depth = "32"
    image.exr_codec = "ZIP"
    result.save_render(out + ".exr", scene=scene)
    compat.set_file_format(image, "PNG")
    image.color_mode = "RGBA"
    image.color_depth = "8"
    result.save_render(out + ".png", scene=scene)
    print(f"Photon Map: wrote {out}.exr and {out}.png", flush=True)
    if INTERRUPTED:
        # a progressive render cancelled after its first pass: the passes done are the frame
        raise Failure(f"cancelled at frame {frame}, which was written with the {kept} pass(es) done", CANCELLED)


def _passes_kept(scene):
    """The passes a cancelled progressive render of `scene` kept in every view layer it rendered (0: none,
    or the render was not cancelled after a pass)."""
    from .blender import engine
    stats = [engine.LAST_RENDER.get((scene.name, layer.name), {}).get("stats", {})
             for layer in scene.view_layers if layer.use]
    if not stats or not all(s.get("cancelled") for s in stats):
        return 0
    return min(s.get("passes", 0) for s in stats)


# Ctrl+C asks the render to stop at its next progress report; a second one
# stops the process at once (export and the map's precomputation report no progress).
INTERRUPTED = []


def _interrupt(signum, frame):
    INTERRUPTED.append(signum)
    signal.signal(signal.SIGINT, signal.default_int_handler)


def main(argv=None):
    args = _parser().parse_args(sys.argv[1:] if argv is None else argv)
    previous = signal.signal(signal.SIGINT, _interrupt)
    try:
        if args.command == "render":
            render(args)
    except Failure as failure:
        print(f"error: {failure}", file=sys.stderr, flush=True)
        return failure.code
    except KeyboardInterrupt:
        print("error: cancelled", file=sys.stderr, flush=True)
        return CANCELLED
    except (OSError, RuntimeError, ValueError) as error:   # a file that cannot be written, Blender refusing
        print(f"error: {type(error).__name__}: {str(error).strip().splitlines()[0] if str(error).strip() else ''}",
              file=sys.stderr, flush=True)
        return RENDER_FAILED
    finally:
        signal.signal(signal.SIGINT, previous)
    return OK


if __name__ == "__main__":
    code = main()
    if "bpy" in sys.modules:
        from .blender import compat
        compat.exit_before_finalizing(code)
    sys.exit(code)
