#!/usr/bin/env python3
"""Time per frame on the demo head (tools/demo.py builds it): the prepass, then a Cycles F12 render
(nothing written), of this checkout or of another one (--checkout: a worktree of an older commit,
`git worktree add /tmp/old e643b05`), so that two commits compare on one machine.

The skin preset with the material's defaults, the prepass at 16 bake samples, the render at
--render-samples per pixel and --size px. --deform swells the head by another amount (a shape key)
before every prepass, as a deforming character's frames do; without it the head is static, and a
checkout that keeps the prepass's geometry work between runs (core.prepass_gather.GatherCache)
reuses it from the second run on (each run prints how much it keeps). The first run of a process
compiles or loads the numba kernels: the medians are of the later runs. Prints one line per run
(with the parts of the prepass a checkout reports: the thickness rays, the energy cap's and Slab
Shapes' kernel weights, the thin samples' gathers) and a JSON line (the last).

Uses only what every checkout since the demo has (tools/demo.py's build_scene, enable_extension;
the api's setup_material, bake_profiles; prepass.bake_prepass).

Usage: python tools/bench_frame.py [--checkout DIR] [--runs N] [--deform] [--size PX] [--render-samples SPP]
"""
import argparse
import importlib
import json
import math
import os
import statistics
import sys
import tempfile
import time

if __name__ == "__main__":  # started as written (tools/bench_frame.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SWELL = 0.002      # m: the largest displacement along the normal (as tools/demo.py swell_key)
# the prepass's parts printed where the checkout reports them (seconds, its report's object info)
PARTS = ("thickness_s", "energy_s", "energy_weights_s", "shape_weights_s", "thin_gather_s")


def _swell(head):
    """tools/demo.py's swell_key, repeated here: the checkout measured may be older than it."""
    head.shape_key_add(name="Basis")
    key = head.shape_key_add(name="Swell")
    for vertex, point in zip(head.data.vertices, key.data):
        p = vertex.co
        point.co = p + vertex.normal * SWELL * (0.5 + 0.5 * math.sin(40.0 * p.x + 25.0 * p.z))
    return key


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkout", default=ROOT, help="the checkout whose extension and tools/demo.py run (default: this one)")
    ap.add_argument("--runs", type=int, default=4, help="frames (the first is not in the medians)")
    ap.add_argument("--deform", action="store_true", help="the head swells by another amount before every prepass")
    ap.add_argument("--size", type=int, default=540, help="render resolution (sets the prepass's sample density)")
    ap.add_argument("--render-samples", type=int, default=32, help="Cycles samples per pixel of the render")
    args = ap.parse_args(argv)
    if args.runs < 2:
        ap.error("--runs: at least 2 (the first is left out of the medians)")
    checkout = os.path.abspath(args.checkout)
    sys.path.insert(0, os.path.join(checkout, "tools"))
    os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="swiss_bench_user_"))
    import bpy
    import demo                      # the checkout's own
    enabled = demo.enable_extension(bpy)
    try:
        api = importlib.import_module(enabled.package + ".swiss_sss_addon.api")
        prepass = importlib.import_module(enabled.package + ".swiss_sss_addon.prepass")
        scene, head = demo.build_scene(bpy, args.size, 4)
        material = api.setup_material(head, preset="skin")
        api.bake_profiles(material)
        swell = _swell(head) if args.deform else None
        rows = []
        for run in range(args.runs):
            if swell is not None:
                swell.value = (run + 1) / (args.runs + 1)
            start = time.perf_counter()
            report = prepass.bake_prepass(objects=[head], samples=16, cache_dir=tempfile.mkdtemp(prefix="swiss_bench_"))
            prepass_s = time.perf_counter() - start
            info = report["objects"][head.name]
            scene.cycles.samples = args.render_samples
            start = time.perf_counter()
            bpy.ops.render.render(write_still=False)
            render_s = time.perf_counter() - start
            # what the prepass keeps for the next one (checkouts that keep nothing: 0)
            kept = getattr(getattr(prepass, "GATHER_CACHE", None), "bytes", 0)
            parts = {key: info[key] for key in PARTS if key in info}
            rows.append({"prepass_s": prepass_s, "bake_s": info["bake_s"], "gather_s": info["gather_s"],
                         "render_s": render_s, "frame_s": prepass_s + render_s, "samples": info["samples"],
                         "kept_mb": kept / 2 ** 20, "parts": parts})
            print("run {}: prepass {prepass_s:.2f} s (bake {bake_s:.2f}, gather {gather_s:.2f}), render {render_s:.2f} s, "
                  "frame {frame_s:.2f} s; kept for the next prepass {kept_mb:.1f} MB".format(run, **rows[-1]) +
                  "".join("; {} {:.2f}".format(key, value) for key, value in parts.items()), flush=True)
    finally:
        demo.disable_extension(bpy, enabled)
    later = rows[1:]
    summary = {"bench": "frame", "checkout": checkout, "blender": bpy.app.version_string, "deform": args.deform,
               "size": args.size, "render_samples": args.render_samples, "samples": rows[0]["samples"],
               "runs": rows, **{"median_" + key: statistics.median(r[key] for r in later)
                                 for key in ("prepass_s", "bake_s", "gather_s", "render_s", "frame_s")}}
    print("median of runs 1-{}: prepass {median_prepass_s:.2f} s, render {median_render_s:.2f} s, frame "
          "{median_frame_s:.2f} s".format(args.runs - 1, **summary))
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
