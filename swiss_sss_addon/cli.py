"""Command line of S(wi)SS batch rendering (the arguments: core.cli_args).

Real Blender (the extension installed, or the working tree via the script):

    blender -b shot.blend --python-exit-code 1 -P tools/swiss_render.py -- --out /renders/shot --frames 1-100
    blender -b shot.blend --python-exit-code 1 --python-expr "import bl_ext.user_default.swiss_sss.swiss_sss_addon.cli as c, sys; sys.exit(c.main())" -- --out DIR

The bpy module (``pip install bpy``), from the repository root:

    python -m tools.swiss_render shot.blend --out /renders/shot --frames 1-3

Arguments after ``--`` are ours when ``--`` is present (Blender's own come before it). Exit
status: 0 when every frame is written or skipped, 1 when a frame failed or the job cannot run, 2 for bad arguments
(bad frame range, missing .blend, unwritable output folder), each with one clear message line.
"""
import os
import sys
import traceback

import bpy

from . import batch
from ..core.cli_args import EXIT_FRAME_FAILED, EXIT_OK, EXIT_USAGE, PROG, argv_from, parse_args
from ..core.errors import UsageError


def run(args, log=print):
    """Open the file if asked, then batch.render_frames; returns the exit status."""
    if args.blend is not None and os.path.abspath(bpy.data.filepath or "") != os.path.abspath(args.blend):
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.blend), load_ui=False)
    elif args.blend is None and not bpy.data.filepath and not bpy.app.binary_path:
        raise UsageError("give the .blend file to render")
    scene = bpy.context.scene if args.scene is None else bpy.data.scenes.get(args.scene)
    if scene is None:
        raise UsageError("no scene {!r} in {}".format(args.scene, bpy.data.filepath))
    if args.exact_specular:                   # this process's copy of the file; the .blend is not saved
        scene.swiss_sss.exact_specular = True
    frames = args.frames if args.frames is not None else list(range(scene.frame_start, scene.frame_end + 1))
    name = args.name or os.path.splitext(os.path.basename(bpy.data.filepath or "untitled"))[0]
    prepass_options = {key: value for key, value in (("samples", args.prepass_samples),
                                                     ("max_samples", args.max_samples)) if value} or None
    if args.prepass_only:
        report = batch.prepass_frames(scene, frames, args.out, overwrite=args.overwrite,
                                      prepass_options=prepass_options, log=log)
        return EXIT_FRAME_FAILED if report["failed"] else EXIT_OK
    prepass = batch.from_cache(args.from_prepass, prepass_options) if args.from_prepass else not args.no_prepass
    report = batch.render_frames(scene, frames, args.out, name=name, overwrite=args.overwrite,
                                 prepass=prepass, setup=not args.no_setup, samples=args.samples,
                                 prepass_options=prepass_options, log=log)
    return EXIT_FRAME_FAILED if report["failed"] else EXIT_OK


def main(argv=None, log=None, prepare=None):
    """Entry point; returns the exit status. ``prepare()`` (optional) runs after the arguments are
    checked and before rendering (e.g. registering the extension); it may return a cleanup."""
    log = log or (lambda message: print(message, flush=True))
    real_blender = bool(bpy.app.binary_path)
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
    except Exception as error:  # anything else: nonzero even under `blender -b -P`, which exits 0 on an
        traceback.print_exc()   # uncaught exception without --python-exit-code (a farm would mark it done)
        print("{}: error: {}: {}".format(PROG, type(error).__name__, str(error).strip()), file=sys.stderr, flush=True)
        status = EXIT_FRAME_FAILED
    return status
