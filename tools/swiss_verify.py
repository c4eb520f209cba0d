#!/usr/bin/env python3
"""Check every frame of a S(wi)SS batch job and write the regrade inputs (the farm's last step).

    python tools/swiss_verify.py /renders/shot/frames --frames 1-100 --blend /shots/shot.blend
    blender -b --python-exit-code 1 -P tools/swiss_verify.py -- /renders/shot/frames --frames 1-100

bpy-free (numpy and the OpenEXR module): each frame's three EXRs (passes, beauty, components) are
read in full (core.exr.verify: every part, pixels and the Combined / Image layers) and their pixels
must be finite. Writes ``<folder>/regrade_inputs.json``: per frame the passes EXR the regrade tool
reads (``tools/swiss_regrade.py PASSES -o GRADED --weight sss1_front=1.2``) and the components EXR.
Exit status 0 when every frame is complete, 1 otherwise (one line per missing or broken frame),
2 for bad arguments.
"""
import argparse
import json
import os
import sys

if __name__ == "__main__":  # started as written (tools/swiss_verify.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("numpy", "OpenEXR")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402

from core import exr, output  # noqa: E402
from core.cli_args import parse_frames  # noqa: E402
from core.errors import ExrError, UsageError  # noqa: E402

PROG = "swiss_verify"


def frame_problem(paths):
    """None when the frame's files are complete and finite, else what is wrong."""
    for key, path in paths.items():
        if not os.path.isfile(path):
            return "{}: missing".format(path)
        try:
            exr.verify(path, output.REQUIRED_LAYERS[key])
            bad = [name for name, pixels in exr.read_channels(path).items() if not np.all(np.isfinite(pixels))]
        except ExrError as error:
            return str(error)
        if bad:
            return "{}: NaN or Inf in {}".format(path, ", ".join(sorted(bad)[:4]))
    return None


def main(argv=None):
    parser = argparse.ArgumentParser(prog=PROG, description="Verify the frames of a S(wi)SS batch job and "
                                     "write regrade_inputs.json.")
    parser.add_argument("folder", help="the job's frames folder (swiss_render --out)")
    parser.add_argument("-f", "--frames", required=True, help="frames: N, A-B or a comma list")
    parser.add_argument("--blend", help="the .blend rendered (its name is the files' prefix; default: the "
                        "only prefix in the folder)")
    parser.add_argument("--name", help="the files' prefix (swiss_render --name)")
    if argv is None and "--" in sys.argv:           # under Blender (-P this script -- ARGS): ours follow "--"
        argv = sys.argv[sys.argv.index("--") + 1:]
    args = parser.parse_args(argv)
    try:
        frames = parse_frames(args.frames)
        if not os.path.isdir(args.folder):
            raise UsageError("no such folder: {}".format(args.folder))
        name = args.name or (os.path.splitext(os.path.basename(args.blend))[0] if args.blend else None)
        if name is None:
            prefixes = {n.rsplit("_", 1)[0] for n in os.listdir(args.folder)
                        if n.endswith(".exr") and n[:-4].rsplit("_", 1)[-1].isdigit()}
            if len(prefixes) != 1:
                raise UsageError("give --blend or --name: the folder holds the prefixes {}".format(
                    sorted(prefixes) or "none"))
            name = prefixes.pop()
    except UsageError as error:
        print("{}: error: {}".format(PROG, error), file=sys.stderr)
        return 2
    inputs, broken = {}, {}
    for frame in frames:
        paths = output.frame_paths(os.path.abspath(args.folder), name, frame)
        problem = frame_problem(paths)
        if problem:
            broken[frame] = problem
            print("{}: frame {}: {}".format(PROG, frame, problem), flush=True)
        else:
            inputs[str(frame)] = {"passes": paths["passes"], "components": paths["components"]}
    manifest = os.path.join(args.folder, "regrade_inputs.json")
    temporary = manifest + ".partial"
    with open(temporary, "w", encoding="utf-8") as handle:
        json.dump({"name": name, "frames": inputs, "broken": {str(k): v for k, v in broken.items()},
                   "regrade": "tools/swiss_regrade.py <passes> -o <graded.exr> [--weight COMPONENT=W ...]"},
                  handle, indent=1)
    os.replace(temporary, manifest)
    print("{}: {} of {} frames complete -> {}".format(PROG, len(inputs), len(frames), manifest), flush=True)
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
