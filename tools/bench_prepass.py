#!/usr/bin/env python
"""Speed of the whole illumination-map prepass on the demo scene (tools/demo.py builds it).

Phases per run: sampling (temporary mesh from the evaluated object, refinement, areas, front/back),
the Cycles bake of the irradiance, the gather (energy cap + outputs) and writing the results (with
the OpenEXR cache). Prints a table and one JSON line (the last line of the output).
Usage: python tools/bench_prepass.py [--samples N] [--method auto|tree|brute] [--max-samples N]
                                     [--density SAMPLES_PER_MFP] [--repeat K]
"""
import argparse
import importlib
import json
import os
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="swiss_bench_user_"))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import demo  # noqa: E402  (build_scene, enable_extension)


def _mean_attribute(obj, name):
    import numpy as np
    data = obj.data.color_attributes[name].data
    values = np.empty(len(data) * 4, np.float32)
    data.foreach_get("color", values)
    return values.reshape(-1, 4)[:, :3].mean(axis=0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=16, help="Cycles samples of the irradiance bake")
    ap.add_argument("--method", default="auto", help="gather method (profiles.gather)")
    ap.add_argument("--max-samples", type=int, default=None, help="sample budget per object")
    ap.add_argument("--density", type=float, default=None,
                    help="manual density (samples per mean free path); default Auto")
    ap.add_argument("--size", type=int, default=192, help="render resolution (sets the pixel footprint)")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--albedo", default="material", choices=("material", "white"),
                    help="colour of the stand-in Lambert during the irradiance bake")
    args = ap.parse_args(argv)

    import bpy
    module = demo.enable_extension(bpy)
    api = importlib.import_module(module + ".swiss_sss_addon.api")
    prepass = importlib.import_module(module + ".swiss_sss_addon.prepass")
    profiles = importlib.import_module(module + ".profiles")
    rows = []
    try:
        scene, head = demo.build_scene(bpy, args.size, 4)
        material = api.setup_material(head, preset="skin")
        if args.density:
            api.configure(material, {"illumination_source": "MANUAL", "illumination_density": args.density})
        api.bake_profiles(material)
        options = {"samples": args.samples, "method": args.method, "albedo": args.albedo, "cache_dir": tempfile.mkdtemp(prefix="swiss_bench_")}
        if args.max_samples:
            options["max_samples"] = args.max_samples
        for run in range(args.repeat):
            start = time.perf_counter()
            report = prepass.bake_prepass(objects=[head], **options)
            wall = time.perf_counter() - start
            info = report["objects"][head.name]
            rows.append({"run": run, "wall_s": wall, "sample_s": info["sample_s"], "bake_s": info["bake_s"],
                         "gather_s": info["gather_s"], "energy_s": info.get("energy_s", 0.0), "commit_s": report["commit_s"],
                         "samples": info["samples"], "queries": info["queries"], "refinements": info["refinements"],
                         "spacing": info["spacing"], "mfp_min": info["mfp_min"], "footprint": info["footprint"],
                         "components": info["components"], "back_fraction": info["back_fraction"],
                         "entering": info["entering"], "mean_result": {
                             c: [float(v) for v in _mean_attribute(head, c)] for c in info["components"]}})
    finally:
        import addon_utils
        addon_utils.disable(module, default_set=True)
    print("\nS(wi)SS prepass on the demo scene (Blender {}, {} bake samples, gather {}, numba {})".format(
        bpy.app.version_string, args.samples, args.method, profiles.HAVE_NUMBA))
    print("| run | samples | queries | sampling s | bake s | gather s (of it energy cap) | write s | total s |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print("| {run} | {samples} | {queries} | {sample_s:.2f} | {bake_s:.2f} | {gather_s:.2f} ({energy_s:.2f}) | "
              "{commit_s:.2f} | {wall_s:.2f} |".format(**r))
    best = min(rows, key=lambda r: r["wall_s"])
    print(json.dumps({"bench": "prepass", "blender": bpy.app.version_string, "bake_samples": args.samples,
                      "method": args.method, "numba": bool(profiles.HAVE_NUMBA), **best}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
