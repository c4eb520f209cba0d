#!/usr/bin/env python3
"""Per-light-group SSS on the demo head: the prepass's cost per group, and a relight in compositing.

The demo head (tools/demo.py: skin preset, a Key area light and a Rim spot) with the two lights in
two Cycles light groups, "key" and "rim". Prepass with Light Group SSS Passes off and on (the same
scene, --repeat each, alternated): median wall time and its bake and gather parts. Then one render
(--size, --samples) with the compositor, and the regrade tool (core.regrade) relights the SSS only:
the rim group's SSS × 3 with a warm tint, the key group's × 0.5. Writes out/bench/light_groups.csv
and out/bench/light_groups.png (beauty, each group's SSS, the relit beauty); --docs copies the
picture to docs/figures/demo/light_groups.png.

Usage: bench_light_groups.py [--size 192] [--samples 32] [--prepass-samples 8] [--repeat 3]
                             [--out out/bench] [--docs]
"""
import argparse
import csv
import json
import os
import shutil
import statistics
import sys
import tempfile
import time

if __name__ == "__main__":  # started as written (tools/bench_light_groups.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="swiss_bench_user_"))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import demo  # noqa: E402  (build_scene, enable_extension)
import demo_figures as figures  # noqa: E402

RELIGHT = {"@rim": (3.0, (1.0, 0.75, 0.55, 1.0)), "@key": (0.5, (1.0, 1.0, 1.0, 1.0))}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=192, help="render resolution in pixels (square)")
    parser.add_argument("--samples", type=int, default=32, help="Cycles samples per pixel of the render")
    parser.add_argument("--prepass-samples", type=int, default=8, help="Cycles samples of the irradiance bakes")
    parser.add_argument("--repeat", type=int, default=3, help="prepasses per mode (alternated)")
    parser.add_argument("--out", default=os.path.join(ROOT, "out", "bench"))
    parser.add_argument("--docs", action="store_true", help="copy the picture to docs/figures/demo/")
    args = parser.parse_args(argv)
    import bpy
    import numpy as np
    enabled = demo.enable_extension(bpy)
    folder = tempfile.mkdtemp(prefix="swiss_bench_light_groups_")
    os.makedirs(args.out, exist_ok=True)
    timings = {False: [], True: []}
    try:
        api, compat, regrade = demo.extension_modules(enabled, "swiss_sss_addon.api", "swiss_sss_addon.compat",
                                                      "core.regrade")
        scene, head = demo.build_scene(bpy, args.size, args.samples)
        api.setup_material(head, preset="skin")
        view_layer = scene.view_layers[0]
        for name in ("key", "rim"):
            view_layer.lightgroups.add(name=name)
        bpy.data.objects["Key"].lightgroup, bpy.data.objects["Rim"].lightgroup = "key", "rim"
        for index in range(args.repeat):
            for on in (False, True):
                scene.swiss_sss.light_group_passes = on
                start = time.perf_counter()
                report = api.bake_prepass(samples=args.prepass_samples, write_cache_files=False)
                info = report["objects"][head.name]
                timings[on].append((time.perf_counter() - start, info.get("bake_s", 0.0),
                                    info.get("gather_s", 0.0) + info.get("light_groups_gather_s", 0.0)))
        samples = info.get("samples", 0)
        scene.swiss_sss.plain_renders = 'OFF'          # the results above are the frame's: render them
        api.setup_passes(scene)
        api.build_compositor(scene, file_output_dir=folder)
        compat.set_multilayer_exr(scene.render.image_settings)
        scene.render.filepath = os.path.join(folder, "frame.exr")
        bpy.ops.render.render(write_still=True)
        passes = regrade.read_render(scene.render.filepath)[1]
        graded, unit = regrade.regrade(passes, RELIGHT), regrade.regrade(passes)
    finally:
        demo.disable_extension(bpy, enabled)
    rows = []
    for on in (False, True):
        wall, bake, gather = (statistics.median(t[i] for t in timings[on]) for i in range(3))
        rows.append({"light_groups": 2 if on else 0, "prepass_s": round(wall, 3), "bake_s": round(bake, 3),
                     "gather_s": round(gather, 3), "ratio": round(wall / statistics.median(t[0] for t in timings[False]), 2),
                     "samples": samples})
    path = os.path.join(args.out, "light_groups.csv")
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    beauty = unit["Image"][..., :3]
    exposure = figures.exposure_for(beauty)
    picture = os.path.join(args.out, "light_groups.png")
    figures.grid(picture, [("beauty", beauty), ("sss_combined_key", unit["sss_combined_key"]),
                           ("sss_combined_rim", unit["sss_combined_rim"]),
                           ("relit in compositing:\nrim SSS ×3 warm, key SSS ×0.5", graded["Image"][..., :3])],
                 exposure, auto_gain=False)
    check = float(np.abs(unit["Check"]).max())
    for row in rows:
        print(" ".join("{}={}".format(k, v) for k, v in row.items()))
    print("unit weights: max |Image - Combined| = {:.2e}".format(check))
    print("wrote " + path)
    print("wrote " + picture)
    if args.docs:
        target = os.path.join(ROOT, "docs", "figures", "demo", "light_groups.png")
        shutil.copyfile(picture, target)
        print("wrote " + target)
    print(json.dumps({"bpy": bpy.app.version_string, "size": args.size, "samples": args.samples,
                      "prepass_samples": args.prepass_samples, "repeat": args.repeat, "rows": rows,
                      "unit_check": check}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
