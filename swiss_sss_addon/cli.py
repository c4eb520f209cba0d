"""Command line of S(wi)SS batch rendering (argument handling is bpy-free; bpy is used in ``run``).

Real Blender (the extension installed, or the working tree via the script):

    blender -b shot.blend -P tools/swiss_render.py -- --out /renders/shot --frames 1-100
    blender -b shot.blend --python-expr "import bl_ext.user_default.swiss_sss.swiss_sss_addon.cli as c; c.main()" -- --out DIR

The bpy module (``pip install bpy``), from the repository root:

    python -m tools.swiss_render shot.blend --out /renders/shot --frames 1-3

Arguments after ``--`` are ours when ``--`` is present (Blender's own come before it). Exit
status: 0 when every frame is written or skipped, 1 when a frame failed, 2 for bad arguments
(bad frame range, missing .blend, unwritable output folder), each with one clear message line.
"""
import argparse
import os
import sys
import tempfile

PROG = "swiss_render"
EXIT_OK, EXIT_FRAME_FAILED, EXIT_USAGE = 0, 1, 2


class UsageError(ValueError):
    """Bad command-line input; the message says why."""


def argv_from(sys_argv, real_blender=False):
    """Our arguments: those after the first ``--``; without one, everything after the program
    name for a plain Python process, nothing for a real Blender (its arguments are its own)."""
    if "--" in sys_argv:
        return list(sys_argv[sys_argv.index("--") + 1:])
    return [] if real_blender else list(sys_argv[1:])


def parse_frames(text):
    """'7' -> [7]; '1-3' -> [1, 2, 3]; '1-3,8,10-11' -> [1, 2, 3, 8, 10, 11] (sorted, unique)."""
    frames = set()
    if not text or not text.strip():
        raise UsageError("empty frame range")
    for part in text.split(","):
        part = part.strip()
        start, sep, end = part.partition("-") if not part.startswith("-") else ("", "", "")
        try:
            if sep:
                first, last = int(start), int(end)
            else:
                first = last = int(part)
        except ValueError:
            raise UsageError("bad frame range {!r}: use N, A-B or a comma list (e.g. 1-3,8)".format(text))
        if last < first:
            raise UsageError("bad frame range {!r}: {} comes after {}".format(text, first, last))
        if first < 0:
            raise UsageError("bad frame range {!r}: frames are >= 0".format(text))
        frames.update(range(first, last + 1))
    return sorted(frames)


def check_output_dir(path):
    """Create the output folder if needed and prove it is writable; UsageError otherwise."""
    path = os.path.abspath(path)
    try:
        os.makedirs(path, exist_ok=True)
        handle, probe = tempfile.mkstemp(prefix=".swiss_sss_write_test_", dir=path)
        os.close(handle)
        os.remove(probe)
    except OSError as error:
        raise UsageError("output folder {} is not writable ({})".format(path, error.strerror or error))
    return path


def build_parser():
    parser = argparse.ArgumentParser(prog=PROG, description="Render S(wi)SS frames headless: per frame the "
                                     "prepass, then the render (multilayer EXR, composited beauty, components).")
    parser.add_argument("blend", nargs="?", help=".blend file (with a real Blender: the file given to -b)")
    parser.add_argument("-o", "--out", required=True, help="output folder (created if missing)")
    parser.add_argument("-f", "--frames", help="frames: N, A-B or a comma list (default: the scene's range)")
    parser.add_argument("--overwrite", action="store_true", help="render frames whose files already exist")
    parser.add_argument("--no-prepass", action="store_true", help="render with the results already stored")
    parser.add_argument("--no-setup", action="store_true",
                        help="use the file's passes and compositor as they are (no setup_passes/build_compositor)")
    parser.add_argument("--samples", type=int, help="Cycles samples of the render (default: the file's)")
    parser.add_argument("--prepass-samples", type=int, help="Cycles samples of the prepass bake (default: its own)")
    parser.add_argument("--scene", help="scene name (default: the active scene)")
    parser.add_argument("--name", help="file name prefix (default: the .blend's name)")
    return parser


def parse_args(argv):
    """Namespace with .frames as a list (or None); UsageError for any bad argument."""
    parser = build_parser()

    def fail(message):
        raise UsageError(message)

    parser.error = fail
    args = parser.parse_args(argv)
    if args.frames is not None:
        args.frames = parse_frames(args.frames)
    if args.blend is not None and not os.path.isfile(args.blend):
        raise UsageError("no such .blend file: {}".format(args.blend))
    if args.samples is not None and args.samples < 1:
        raise UsageError("--samples must be >= 1 (got {})".format(args.samples))
    if args.prepass_samples is not None and args.prepass_samples < 1:
        raise UsageError("--prepass-samples must be >= 1 (got {})".format(args.prepass_samples))
    args.out = check_output_dir(args.out)
    return args


def run(args, log=print):
    """Open the file if asked, then batch.render_frames; returns the exit status."""
    import bpy
    from . import batch
    if args.blend is not None and os.path.abspath(bpy.data.filepath or "") != os.path.abspath(args.blend):
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.blend), load_ui=False)
    elif args.blend is None and not bpy.data.filepath and not bpy.app.binary_path:
        raise UsageError("give the .blend file to render")
    scene = bpy.context.scene if args.scene is None else bpy.data.scenes.get(args.scene)
    if scene is None:
        raise UsageError("no scene {!r} in {}".format(args.scene, bpy.data.filepath))
    frames = args.frames if args.frames is not None else list(range(scene.frame_start, scene.frame_end + 1))
    name = args.name or os.path.splitext(os.path.basename(bpy.data.filepath or "untitled"))[0]
    report = batch.render_frames(scene, frames, args.out, name=name, overwrite=args.overwrite,
                                 prepass=not args.no_prepass, setup=not args.no_setup, samples=args.samples,
                                 prepass_options={"samples": args.prepass_samples} if args.prepass_samples else None,
                                 log=log)
    return EXIT_FRAME_FAILED if report["failed"] else EXIT_OK


def main(argv=None, log=None, prepare=None):
    """Entry point; returns the exit status. ``prepare()`` (optional) runs after the arguments are
    checked and before rendering (e.g. registering the extension); it may return a cleanup."""
    log = log or (lambda message: print(message, flush=True))
    try:
        import bpy
        real_blender = bool(bpy.app.binary_path)
    except ImportError:
        real_blender = False
    if argv is None:
        argv = argv_from(sys.argv, real_blender)
    try:
        args = parse_args(argv)
        cleanup = prepare() if prepare is not None else None
        try:
            status = run(args, log)
        finally:
            if cleanup is not None:
                cleanup()
    except UsageError as error:
        print("{}: error: {}".format(PROG, error), file=sys.stderr, flush=True)
        status = EXIT_USAGE
    except RuntimeError as error:  # an operator refused (bpy turns its ERROR report into RuntimeError)
        print("{}: error: {}".format(PROG, str(error).strip()), file=sys.stderr, flush=True)
        status = EXIT_FRAME_FAILED
    return status
