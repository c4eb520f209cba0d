#!/usr/bin/env python3
"""The look-dev preview against the final render: the preview prepass and Cycles' Random Walk.

The demo head (tools/demo.py: subdivided Suzanne 0.2 m, Key area light, Rim spot; film transparent)
with four materials: the demo's skin (every component), and the skin, marble and ketchup presets.
Per material three renders at the same samples and seed:

  final     Bake Prepass (--prepass-samples bake samples, every surface sample);
  preview   Update Preview: the prepass with the contract's PREVIEW_BAKE_SAMPLES and
            PREVIEW_MAX_SAMPLES (what Auto Update runs in a Rendered viewport);
  random_walk  the Live Preview setting: Cycles' Random Walk per layer fitted to the profile.

Per material, region (whole head, ears, face: demo_figures.head_regions) and channel: the mean of the
beauty (Combined), the ratio of each preview to the final, and whether the preview's passes are the
final's (the S(wi)SS AOVs present and non-zero). Prepass times: median of --repeat runs each.
Writes preview.csv, preview.md and preview.png (the demo skin: final, preview, Random Walk) into
--out; --docs copies the picture to docs/figures/demo/preview.png.

Usage: bench_preview.py [--size 128] [--samples 32] [--prepass-samples 16] [--repeat 3]
                        [--materials demo,skin,marble,ketchup] [--out out/bench] [--docs]
"""
import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time

if __name__ == "__main__":  # started as written (tools/bench_preview.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="swiss_bench_user_"))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import numpy as np  # noqa: E402

import demo  # noqa: E402  (build_scene, enable_extension, DEMO_SKIN)
import demo_figures as figures  # noqa: E402

MATERIALS = {"demo": ("skin", demo.DEMO_SKIN), "skin": ("skin", {}), "marble": ("marble", {}),
             "ketchup": ("ketchup", {})}
ROUTES = ("final", "preview", "random_walk")
AOVS = ("sss1_front", "sss1_back", "sss1_single", "sss2_front", "sss3_back", "sss_combined")


def render(bpy, regrade, scene, folder, name):
    scene.render.filepath = os.path.join(folder, name + ".exr")
    bpy.ops.render.render(write_still=True)
    return regrade.read_render(scene.render.filepath)[1]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=128, help="render resolution in pixels (square)")
    parser.add_argument("--samples", type=int, default=32, help="Cycles samples per pixel of the renders")
    parser.add_argument("--prepass-samples", type=int, default=16, help="bake samples of the final prepass")
    parser.add_argument("--repeat", type=int, default=3, help="prepasses per route for the times (median)")
    parser.add_argument("--materials", default=",".join(MATERIALS), help="comma-separated: " + ", ".join(MATERIALS))
    parser.add_argument("--out", default=os.path.join(ROOT, "out", "bench"))
    parser.add_argument("--docs", action="store_true", help="copy the picture to docs/figures/demo/")
    args = parser.parse_args(argv)
    names = [n for n in args.materials.split(",") if n]
    unknown = [n for n in names if n not in MATERIALS]
    if unknown or not names:
        parser.error("--materials: unknown {} (known: {})".format(", ".join(unknown) or "(none)", ", ".join(MATERIALS)))
    if args.size < 16 or args.samples < 1 or args.repeat < 1 or args.prepass_samples < 1:
        parser.error("--size must be >= 16; --samples, --prepass-samples and --repeat >= 1")
    import bpy
    enabled = demo.enable_extension(bpy)
    folder = tempfile.mkdtemp(prefix="swiss_bench_preview_")
    os.makedirs(args.out, exist_ok=True)
    rows, pictures, checks = [], {}, {}
    try:
        api, compat, contract, regrade = demo.extension_modules(enabled, "swiss_sss_addon.api", "swiss_sss_addon.compat",
                                                                "core.contract", "core.regrade")
        scene, head = demo.build_scene(bpy, args.size, args.samples)
        scene.render.film_transparent = True
        compat.set_multilayer_exr(scene.render.image_settings)
        scene.swiss_sss.plain_renders = 'OFF'       # each render shows the results made just before it
        material = api.setup_material(head, preset="skin")
        api.setup_passes(scene)                     # the S(wi)SS AOVs, to see that each route fills them
        preview_options = {"samples": contract.PREVIEW_BAKE_SAMPLES, "max_samples": contract.PREVIEW_MAX_SAMPLES,
                           "preview": True, "write_cache_files": False}
        for name in names:
            preset, changes = MATERIALS[name]
            api.apply_preset(material, preset, scene)
            api.configure(material, demo._deep(changes, {"live_preview": False}))
            api.bake_profiles(material)
            times = {"final": [], "preview": []}
            images, samples = {}, {}
            for index in range(args.repeat):       # alternated; the first preview is Update Preview itself
                for route, options in (("preview", preview_options),
                                       ("final", {"samples": args.prepass_samples, "write_cache_files": False})):
                    start = time.perf_counter()
                    report = api.update_preview() if route == "preview" and index == 0 else api.bake_prepass(**options)
                    times[route].append(time.perf_counter() - start)
                    samples[route] = report["objects"][head.name]["samples"]
            images["final"] = render(bpy, regrade, scene, folder, name + "_final")
            api.bake_prepass(**preview_options)
            images["preview"] = render(bpy, regrade, scene, folder, name + "_preview")
            api.configure(material, {"live_preview": True})
            images["random_walk"] = render(bpy, regrade, scene, folder, name + "_random_walk")
            api.configure(material, {"live_preview": False})
            final = images["final"]["Combined"]
            masks = figures.head_regions(final[..., 3])
            for route in ROUTES:
                passes = images[route]
                present = [c for c in AOVS if c in passes and float(np.abs(passes[c][..., :3]).max()) > 0]
                row = {"material": name, "route": route, "samples": samples.get(route, 0),
                       "prepass_s": round(statistics.median(times[route]), 3) if route in times else 0.0,
                       "aovs": len(present)}
                for region, mask in masks.items():
                    mean = passes["Combined"][..., :3][mask].mean(axis=0)
                    reference = final[..., :3][mask].mean(axis=0)
                    for channel, value, ref in zip("rgb", mean, reference):
                        row["{}_{}".format(region, channel)] = round(float(value / ref), 4)
                rows.append(row)
            if name == names[0]:
                pictures = {route: images[route]["Combined"][..., :3] for route in ROUTES}
    finally:
        demo.disable_extension(bpy, enabled)
    columns = [("material", "material"), ("route", "route"), ("samples", "surface samples"),
               ("prepass_s", "prepass s")] + \
              [("{}_{}".format(r, c), "{} {}".format(r, c.upper())) for r in ("whole", "face", "ears") for c in "rgb"] + \
              [("aovs", "S(wi)SS AOVs")]
    md, csv_path = figures.write_table(os.path.join(args.out, "preview.md"), os.path.join(args.out, "preview.csv"),
                                       columns, rows, title="Preview / final render, mean of the beauty per region",
                                       notes=["bpy {}, {}² px, {} samples; final prepass {} bake samples; preview "
                                              "{} bake samples, at most {} surface samples".format(
                                                  bpy.app.version_string, args.size, args.samples,
                                                  args.prepass_samples, contract.PREVIEW_BAKE_SAMPLES,
                                                  contract.PREVIEW_MAX_SAMPLES)])
    exposure = figures.exposure_for(pictures["final"])
    picture = os.path.join(args.out, "preview.png")
    figures.grid(picture, [("final (Bake Prepass)", pictures["final"]),
                           ("preview (Update Preview)", pictures["preview"]),
                           ("Random Walk (Live Preview)", pictures["random_walk"])], exposure)
    for row in rows:
        print(" ".join("{}={}".format(k, v) for k, v in row.items()))
    for path in (md, csv_path, picture):
        print("wrote " + path)
    if args.docs:
        target = os.path.join(ROOT, "docs", "figures", "demo", "preview.png")
        shutil.copyfile(picture, target)
        print("wrote " + target)
    print(json.dumps({"bpy": bpy.app.version_string, "size": args.size, "samples": args.samples,
                      "prepass_samples": args.prepass_samples, "repeat": args.repeat, "rows": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
