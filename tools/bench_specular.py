#!/usr/bin/env python3
"""Cost and effect of exact specular passes on the demo head (docs/compositing.md §3a).

The demo head (tools/demo.py) with the skin preset (specular 1 glossiness 0.55, specular 2 0.85),
one prepass, then renders with Exact Specular Passes off and on, alternated (--repeat each), at
--size pixels and --samples spp. Per mode: the median render time (bpy.ops.render.render, every
view layer and the compositor), the ratio on / off, and over the head's pixels the correlation of
the specular1 and specular2 outputs (the regrade tool, unit weights) and their mean ratio: the split
by closure weight gives the same image scaled (correlation near 1), the exact route the layers' own.
Prints a table and one JSON line; writes out/bench/specular.csv.

Usage: bench_specular.py [--size 128] [--samples 32] [--repeat 3] [--out out/bench]
"""
import argparse
import csv
import json
import os
import statistics
import sys
import tempfile
import time

if __name__ == "__main__":  # started as written (tools/bench_specular.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="swiss_bench_user_"))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import demo  # noqa: E402  (build_scene, enable_extension)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=128, help="render resolution in pixels (square)")
    parser.add_argument("--samples", type=int, default=32, help="Cycles samples per pixel")
    parser.add_argument("--repeat", type=int, default=3, help="renders per mode (alternated)")
    parser.add_argument("--out", default=os.path.join(ROOT, "out", "bench"))
    args = parser.parse_args(argv)
    import bpy
    import numpy as np
    enabled = demo.enable_extension(bpy)
    folder = tempfile.mkdtemp(prefix="swiss_bench_specular_")
    times = {False: [], True: []}
    stats = {}
    try:
        api, compat, regrade = demo.extension_modules(enabled, "swiss_sss_addon.api", "swiss_sss_addon.compat",
                                                      "core.regrade")
        scene, head = demo.build_scene(bpy, args.size, args.samples)
        api.setup_material(head, preset="skin")
        api.bake_prepass(samples=8, write_cache_files=False)
        scene.swiss_sss.plain_renders = 'OFF'          # the results above are the frame's: render them
        compat.set_multilayer_exr(scene.render.image_settings)
        for index in range(args.repeat):
            for exact in (False, True):
                scene.swiss_sss.exact_specular = exact
                api.setup_passes(scene)
                api.build_compositor(scene, file_output_dir=folder)
                scene.render.filepath = os.path.join(folder, "exact{}_{}.exr".format(int(exact), index))
                start = time.perf_counter()
                bpy.ops.render.render(write_still=True)
                times[exact].append(time.perf_counter() - start)
                if index == 0:
                    _layer, passes, specular_passes = regrade.read_render(scene.render.filepath)
                    out = regrade.regrade(passes, None, specular_passes)
                    mask = passes["sss_combined"][..., :3].sum(-1) > 0
                    one, two = out["specular1"][mask].mean(-1), out["specular2"][mask].mean(-1)
                    stats[exact] = {"correlation": float(np.corrcoef(one, two)[0, 1]),
                                    "ratio_1_to_2": float(one.mean() / two.mean())}
    finally:
        demo.disable_extension(bpy, enabled)
    rows = []
    for exact in (False, True):
        rows.append({"mode": "exact" if exact else "split", "median_render_s": round(statistics.median(times[exact]), 3),
                     "ratio_to_split": round(statistics.median(times[exact]) / statistics.median(times[False]), 2),
                     "specular_correlation": round(stats[exact]["correlation"], 3),
                     "specular1_over_2": round(stats[exact]["ratio_1_to_2"], 3)})
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "specular.csv")
    fields = list(rows[0])
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    print(" ".join("{:>20}".format(f) for f in fields))
    for row in rows:
        print(" ".join("{:>20}".format(row[f]) for f in fields))
    print("wrote " + path)
    print(json.dumps({"bpy": bpy.app.version_string, "size": args.size, "samples": args.samples,
                      "repeat": args.repeat, "rows": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
