"""The batch command line's arguments, bpy-free (docs/batch.md; the job itself: swiss_sss_addon.cli).

Arguments after ``--`` are ours when ``--`` is present (Blender's own come before it). Exit
status: 0 when every frame is written or skipped, 1 when a frame failed or the job cannot run,
2 for bad arguments (bad frame range, missing .blend, unwritable output folder), each with one
clear message line.
"""
import argparse
import os

from . import output
from .contract import MAX_BAKE_SAMPLES
from .errors import OutputFolderError, UsageError

PROG = "swiss_render"
EXIT_OK, EXIT_FRAME_FAILED, EXIT_USAGE = 0, 1, 2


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


def build_parser():
    parser = argparse.ArgumentParser(prog=PROG, description="Render S(wi)SS frames headless: per frame the "
                                     "prepass, then the render (multilayer EXR, composited beauty, components).")
    parser.add_argument("blend", nargs="?", help=".blend file (with a real Blender: the file given to -b)")
    parser.add_argument("-o", "--out", required=True, help="output folder (created if missing)")
    parser.add_argument("-f", "--frames", help="frames: N, A-B or a comma list (default: the scene's range)")
    parser.add_argument("--overwrite", action="store_true", help="render frames whose files already exist")
    modes = parser.add_mutually_exclusive_group()
    modes.add_argument("--no-prepass", action="store_true", help="render with the results already stored")
    modes.add_argument("--prepass-only", action="store_true",
                       help="the farm's prepass task: per frame the prepass, its results written as caches into "
                            "--out, nothing rendered (frames whose caches are valid are skipped)")
    modes.add_argument("--from-prepass", metavar="DIR",
                       help="the farm's render task: take every object's prepass from the caches a --prepass-only "
                            "task wrote into DIR; a frame whose cache is missing or stale fails")
    parser.add_argument("--no-setup", action="store_true",
                        help="use the file's passes and compositor as they are (no setup_passes/build_compositor)")
    parser.add_argument("--exact-specular", action="store_true",
                        help="exact specular1/specular2 passes: each view layer is rendered a second time "
                             "(Render Properties > S(wi)SS > Exact Specular Passes; not with --no-setup)")
    parser.add_argument("--samples", type=int, help="Cycles samples of the render (default: the file's)")
    parser.add_argument("--prepass-samples", type=int, help="Cycles samples of the prepass bake (default: its own)")
    parser.add_argument("--max-samples", type=int,
                        help="surface samples per object in the prepass (default: its own budget, 400000)")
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
    if args.prepass_samples is not None and not 1 <= args.prepass_samples <= MAX_BAKE_SAMPLES:
        raise UsageError("--prepass-samples must be within 1 to {} (got {})".format(MAX_BAKE_SAMPLES,
                                                                                 args.prepass_samples))
    if args.max_samples is not None and args.max_samples < 100:
        raise UsageError("--max-samples must be >= 100 (got {})".format(args.max_samples))
    if args.exact_specular and (args.no_setup or args.prepass_only):
        raise UsageError("--exact-specular sets up the companion view layers of a render: not with {}".format(
            "--no-setup" if args.no_setup else "--prepass-only"))
    if args.from_prepass is not None:
        if not os.path.isdir(args.from_prepass):
            raise UsageError("--from-prepass {}: no such folder (the --out of the --prepass-only task)".format(
                args.from_prepass))
        args.from_prepass = os.path.abspath(args.from_prepass)
    try:
        args.out = output.check_output_dir(args.out)
    except OutputFolderError as error:
        raise UsageError(str(error))
    return args


