#!/usr/bin/env python3
"""Cost of the staleness check (scene_state.scene_digest / results_not_current) as a scene grows.

Scene: the demo head (tools/demo.py: 7,958 evaluated vertices, Subdivision 2) with S(wi)SS and a
prepass, plus N cubes as shadow casters beside it, every other one with a Subdivision modifier (level 1:
its evaluated vertices are not hashed, only its bounds), and the demo's two lights. Per N the median over --repeat runs of:
  scene_digest      the part every object shares (lights, world, every render-visible object's
                    placement and evaluated geometry), computed once per check
  results_not_current  what the panel and plain renders call (digest + the S(wi)SS objects)
Prints a table and one JSON line; writes out/bench/fingerprint.csv.

Usage: bench_fingerprint.py [--objects 0,100,1000] [--repeat 7] [--out out/bench]
"""
import argparse
import csv
import importlib
import json
import os
import statistics
import sys
import tempfile
import time

if __name__ == "__main__":  # started as written (tools/bench_fingerprint.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="swiss_bench_user_"))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import demo  # noqa: E402  (build_scene, enable_extension)


def median_ms(function, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(1000.0 * (time.perf_counter() - start))
    return statistics.median(times)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--objects", default="0,100,1000", help="numbers of extra shadow casters")
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--out", default=os.path.join(ROOT, "out", "bench"))
    args = parser.parse_args(argv)
    counts = [int(n) for n in args.objects.split(",")]
    import bpy
    enabled = demo.enable_extension(bpy)
    rows = []
    try:
        api = importlib.import_module(enabled.package + ".swiss_sss_addon.api")
        state = importlib.import_module(enabled.package + ".swiss_sss_addon.scene_state")
        scene, head = demo.build_scene(bpy, 32, 1)
        api.setup_material(head, preset="skin")
        api.bake_prepass(samples=1, write_cache_files=False)
        bpy.ops.mesh.primitive_cube_add(size=0.01)
        cube = bpy.context.active_object.data
        bpy.data.objects.remove(bpy.context.active_object)
        added = 0
        for count in counts:
            while added < count:
                caster = bpy.data.objects.new("Caster {}".format(added), cube)
                caster.location = (0.3 + 0.02 * (added % 30), 0.3 + 0.02 * (added // 30 % 30), 0.02 * (added // 900))
                if added % 2:
                    caster.modifiers.new("Subdivision", 'SUBSURF').levels = 1
                scene.collection.objects.link(caster)
                added += 1
            view_layer = scene.view_layers[0]
            view_layer.update()
            objects = len(view_layer.objects)
            digest = median_ms(lambda: state.scene_digest(scene, view_layer), args.repeat)
            check = median_ms(lambda: api.results_not_current(scene), args.repeat)
            rows.append({"extra_objects": count, "objects": objects,
                         "scene_digest_ms": round(digest, 2), "results_not_current_ms": round(check, 2)})
    finally:
        demo.disable_extension(bpy, enabled)
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "fingerprint.csv")
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print("{:>14} {:>8} {:>16} {:>22}".format("extra objects", "objects", "scene_digest ms",
                                              "results_not_current ms"))
    for row in rows:
        print("{extra_objects:>14} {objects:>8} {scene_digest_ms:>16} "
              "{results_not_current_ms:>22}".format(**row))
    print("wrote " + path)
    print(json.dumps({"bpy": bpy.app.version_string, "repeat": args.repeat, "rows": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
