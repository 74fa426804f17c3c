"""Command line: render a .blend with Photon Map through the bpy module, writing a multilayer EXR of every pass.

    python -m photon_engine render scene.blend -o OUT [-f N] [--set photon_map.NAME=VALUE ...]

writes OUT.exr (every pass, float32) and OUT.png (Combined, with the scene's
colour management). It does what `blender -b scene.blend -E PHOTON_MAP -o OUT -f N`
does where a Blender binary is installed. The .blend file is never modified.
"""

import argparse
import os
import sys


def _parse(argv):
    parser = argparse.ArgumentParser(prog="python -m photon_engine",
                                     description="Render Blender scenes with the Photon Map engine.")
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render one frame of a .blend into a multilayer EXR and a PNG")
    r.add_argument("blend", help="the .blend file to render")
    r.add_argument("-o", "--output", required=True,
                   help="output path without extension: writes OUTPUT.exr and OUTPUT.png")
    r.add_argument("-f", "--frame", type=int, default=None, help="frame to render (default: the scene's current)")
    r.add_argument("--scene", default=None, help="scene name (default: the file's active scene)")
    r.add_argument("--set", action="append", default=[], metavar="photon_map.NAME=VALUE",
                   help="override a setting, e.g. --set photon_map.samples=64 or --set render.resolution_x=256")
    return parser.parse_args(argv)


def _assign(scene, assignment):
    """Apply 'path.to.attr=value' to the scene, converting value to the attribute's type."""
    if "=" not in assignment:
        raise ValueError(f"--set {assignment!r}: expected NAME=VALUE")
    path, text = assignment.split("=", 1)
    *owners, attr = path.strip().split(".")
    target = scene
    for name in owners:
        if not hasattr(target, name):
            raise ValueError(f"--set {assignment!r}: the scene has no '{name}'")
        target = getattr(target, name)
    if not hasattr(target, attr):
        raise ValueError(f"--set {assignment!r}: '{'.'.join(owners) or 'scene'}' has no setting '{attr}'")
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
        raise ValueError(f"--set {assignment!r}: {error}") from None
    prop = target.bl_rna.properties.get(attr) if hasattr(target, "bl_rna") else None
    if prop is not None and prop.type in ("INT", "FLOAT") and not isinstance(value, bool):
        # Blender would clamp silently; a value out of range on the command line is a mistake
        if value < prop.hard_min or value > prop.hard_max:
            raise ValueError(f"--set {assignment!r}: {path} must be between {prop.hard_min} and {prop.hard_max}")
    try:
        setattr(target, attr, value)
    except (TypeError, ValueError, AttributeError) as error:
        raise ValueError(f"--set {assignment!r}: {error}") from None


def render(args):
    import bpy

    from . import register

    blend = os.path.abspath(args.blend)
    if not os.path.isfile(blend):
        raise SystemExit(f"error: no such .blend file: {blend}")
    register()
    bpy.ops.wm.open_mainfile(filepath=blend, load_ui=False)
    register()  # loading a file keeps the classes, but be safe after a factory reset
    scene = bpy.data.scenes[args.scene] if args.scene else bpy.context.scene
    if args.scene and args.scene not in bpy.data.scenes:
        raise SystemExit(f"error: the file has no scene named {args.scene!r}")
    scene.render.engine = "PHOTON_MAP"
    for assignment in args.set:
        try:
            _assign(scene, assignment)
        except ValueError as error:
            raise SystemExit(f"error: {error}")
    if args.frame is not None:
        scene.frame_set(args.frame)

    out = os.path.abspath(args.output)
    if out.lower().endswith(".exr"):
        out = out[:-4]
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    image = scene.render.image_settings
    image.media_type = "MULTI_LAYER_IMAGE"
    image.file_format = "OPEN_EXR_MULTILAYER"
    image.color_depth = "32"
    image.exr_codec = "ZIP"
    scene.render.use_file_extension = False
    scene.render.filepath = out + ".exr"
    try:
        bpy.ops.render.render(write_still=True, scene=scene.name)
    except RuntimeError as error:
        reason = str(error).strip().removeprefix("Error:").strip()
        raise SystemExit(f"error: {reason}")

    # Combined as a PNG, through the scene's view transform (what Blender shows).
    image.media_type = "IMAGE"
    image.file_format = "PNG"
    image.color_mode = "RGBA"
    image.color_depth = "8"
    bpy.data.images["Render Result"].save_render(out + ".png", scene=scene)
    print(f"Photon Map: wrote {out}.exr and {out}.png")


def main(argv=None):
    args = _parse(sys.argv[1:] if argv is None else argv)
    if args.command == "render":
        render(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
