#!/usr/bin/env python3
"""Cost of instances made real: N collection instances of the demo head, each with its own prepass.

Scene: the demo head (tools/demo.py, skin preset, Subdivision 2: 7,958 evaluated vertices) moved into
a collection excluded from the view layer, and N collection instances of it on a grid 0.3 m apart
(one in front of the camera, the others beside and behind it). Per N:
  make_real_s     api.make_instances_real (N linked duplicates sharing the head's mesh)
  prepass_s       api.bake_prepass over the N duplicates (one Cycles bake for all, N gathers)
  per_instance_s  prepass_s / N
  sample_s, bake_s, energy_s, gather_s   the prepass's steps summed over the instances (energy:
                  the energy cap and quadrature factors, computed once for identical duplicates)
  samples         surface samples over all instances
  peak_rss_mb     the process's peak resident memory after the prepass (it only grows: N ascending)
Prints a table and one JSON line; writes out/bench/instances.csv.

Usage: bench_instances.py [--instances 1,10,100] [--samples 16] [--out out/bench]
"""
import argparse
import csv
import importlib
import json
import os
import resource
import sys
import tempfile
import time

if __name__ == "__main__":  # started as written (tools/bench_instances.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="swiss_bench_user_"))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import demo  # noqa: E402  (build_scene, enable_extension)


def peak_rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run(bpy, api, count, samples):
    scene, head = demo.build_scene(bpy, 32, 1)
    api.setup_material(head, preset="skin")
    collection = bpy.data.collections.new("Head {}".format(count))
    scene.collection.children.link(collection)
    collection.objects.link(head)
    for other in list(head.users_collection):
        if other != collection:
            other.objects.unlink(head)
    view_layer = scene.view_layers[0]
    view_layer.layer_collection.children[collection.name].exclude = True
    origin = head.matrix_world.translation.copy()
    side = max(1, int(round(count ** 0.5)))
    for index in range(count):
        empty = bpy.data.objects.new("Instance {}".format(index), None)
        empty.instance_type, empty.instance_collection = 'COLLECTION', collection
        empty.location = (0.3 * (index % side - side // 2), 0.3 * (index // side), 0.0)
        scene.collection.objects.link(empty)
    view_layer.update()
    start = time.perf_counter()
    made = api.make_instances_real(scene, view_layer)
    make_real = time.perf_counter() - start
    start = time.perf_counter()
    report = api.bake_prepass(samples=samples, write_cache_files=False)
    prepass = time.perf_counter() - start
    objects = report["objects"]
    return {"instances": count, "made_real": sum(made.values()), "make_real_s": round(make_real, 3),
            "prepass_s": round(prepass, 2), "per_instance_s": round(prepass / count, 3),
            "samples": sum(info.get("samples", 0) for info in objects.values()),
            **{key: round(sum(info.get(key, 0.0) for info in objects.values()), 2)
               for key in ("sample_s", "bake_s", "energy_s", "gather_s")},
            "peak_rss_mb": round(peak_rss_mb()), "origin": [round(v, 3) for v in origin]}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--instances", default="1,10,100", help="numbers of instances, ascending")
    parser.add_argument("--samples", type=int, default=16, help="bake samples")
    parser.add_argument("--out", default=os.path.join(ROOT, "out", "bench"))
    args = parser.parse_args(argv)
    counts = [int(n) for n in args.instances.split(",")]
    import bpy
    enabled = demo.enable_extension(bpy)
    rows = []
    try:
        api = importlib.import_module(enabled.package + ".swiss_sss_addon.api")
        for count in counts:
            rows.append(run(bpy, api, count, args.samples))
            print("S(wi)SS bench: {} instances done".format(count), flush=True)
    finally:
        demo.disable_extension(bpy, enabled)
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "instances.csv")
    fields = ["instances", "made_real", "make_real_s", "prepass_s", "per_instance_s", "sample_s", "bake_s",
              "energy_s", "gather_s", "samples", "peak_rss_mb"]
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    print(" ".join("{:>11}".format(f[:11]) for f in fields))
    for row in rows:
        print(" ".join("{:>11}".format(row[f]) for f in fields))
    print("wrote " + path)
    print(json.dumps({"bpy": bpy.app.version_string, "samples": args.samples, "rows": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
