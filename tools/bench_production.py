#!/usr/bin/env python3
"""Production-size prepass: a character of 0.8 M faces (--heads 8: 1.06 M), built from code, at 1920 × 1080.

The character: --heads subdivided heads (Suzanne, Subdivision 4: 126k faces each) on a body (a
sphere, Subdivision 3), each head with three S(wi)SS materials in its slots (skin, lips: the faces
below the mouth line, ears: the outer faces), the skin's scatter colour from a noise texture with
Pre-Scatter 0.5, and --teeth small S(wi)SS objects (enamel) as collection instances made real
(linked duplicates). A key area light and a rim spot, the camera framing it all at 1920 × 1080.
The prepass runs with the defaults (Auto density, 16 bake samples); per phase its wall time (the
objects' sample/thickness/bake/gather seconds summed, the gather's parts in it: energy cap, normal
weights, quadrature factors, thin gathers; and the job's own step times, step_*_s), the samples, and
the process's peak resident memory, overall and per step (rss_*_mb: sampled every 0.2 s, Linux). Prints a table, one line per object (samples, bake and gather
seconds, Auto Thin Parts' choice per material) and one JSON line; writes out/bench/production.csv.

--render WIDTH also renders the character (16 samples, that wide) to production.png; --docs copies it
to docs/figures/production/character.png.

Usage: bench_production.py [--heads 6] [--teeth 20] [--samples 16] [--resolution 1920x1080]
                           [--oblique-light on|off] [--slab-shapes on|off] [--thin-auto on|off] [--render WIDTH] [--docs]
                           [--out DIR]
"""
import argparse
import csv
import importlib
import json
import math
import os
import resource
import shutil
import sys
import tempfile
import threading
import time

if __name__ == "__main__":  # started as written (tools/bench_production.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="swiss_bench_user_"))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import numpy as np  # noqa: E402

import demo  # noqa: E402  (enable_extension, aim)


# The objects' timings, summed (docs/prepass.md §8): gather_s is the whole gather of an object and
# holds energy_s (the energy cap: its weights, the Thin Parts normal weights, the quadrature
# factors) and thin_gather_s (the thin samples' gathers); thickness_s is the Thin Parts rays.
PHASES = ("sample_s", "thickness_s", "bake_s", "gather_s", "energy_s", "energy_weights_s", "normal_weights_s",
          "shape_weights_s", "lattice_s", "thin_gather_s")


def peak_rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class RssSampler:
    """The process's resident memory every ``interval`` seconds in a thread (Linux: /proc/self/statm),
    so that the peak can be told per step of the prepass (``per_step``)."""

    def __init__(self, interval=0.2):
        self.interval, self.samples = interval, []
        self._stop = threading.Event()
        self._page_mb = os.sysconf("SC_PAGE_SIZE") / 2.0 ** 20 if hasattr(os, "sysconf") else 0.0
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.is_set():
            try:
                with open("/proc/self/statm") as f:
                    self.samples.append((time.perf_counter(), int(f.read().split()[1]) * self._page_mb))
            except (OSError, ValueError, IndexError):
                return                                     # not Linux: no per-step figures
            self._stop.wait(self.interval)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    def per_step(self, start, steps):
        """{step: the largest resident MB sampled in it}: the steps ({name: seconds}, in the order
        they ran) laid end to end from ``start``."""
        out, begin = {}, start
        for name, spent in steps.items():
            inside = [mb for t, mb in self.samples if begin <= t <= begin + spent + self.interval]
            if inside:
                out[name] = round(max(inside))
            begin += spent
        return out


def _material(bpy, api, name, preset, colour=None, options=None):
    material = bpy.data.materials.new(name)
    api.setup_material(material, preset=preset, allow_shared=True)
    if colour is not None:
        api.configure(material, {"sss1": {"scatter_color": colour}})
    if options:
        api.configure(material, options)
    api.bake_profiles(material)
    return material


def build(bpy, api, heads, teeth, width, height, options=None):
    bpy.ops.wm.read_homefile(use_factory_startup=True)
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = width, height, 100
    skin = _material(bpy, api, "Skin", "skin", options=options)
    lips = _material(bpy, api, "Lips", "skin", (0.75, 0.35, 0.35), options)
    ears = _material(bpy, api, "Ears", "skin", (0.85, 0.55, 0.45), options)
    enamel = _material(bpy, api, "Enamel", "marble", options=options)
    tree = skin.node_tree
    noise = tree.nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = 40.0
    ramp = tree.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (0.70, 0.45, 0.35, 1.0)
    ramp.color_ramp.elements[1].color = (0.90, 0.70, 0.60, 1.0)
    tree.links.new(noise.outputs["Fac"], ramp.inputs["Fac"])
    tree.links.new(ramp.outputs["Color"], api.group_nodes(skin)[0].inputs["SSS1 Scatter Map"])
    faces = 0
    for index in range(heads):
        bpy.ops.mesh.primitive_monkey_add(size=0.2, location=(0.25 * (index - (heads - 1) / 2), 0.0, 0.25))
        head = bpy.context.active_object
        head.name = "Head {}".format(index)
        for material in (skin, lips, ears):
            head.data.materials.append(material)
        centres = np.empty(len(head.data.polygons) * 3)
        head.data.polygons.foreach_get("center", centres)
        centres = centres.reshape(-1, 3)
        slots = np.zeros(len(centres), np.int32)
        slots[(centres[:, 2] < -0.03) & (centres[:, 1] < -0.05)] = 1          # the lower front: lips
        slots[np.abs(centres[:, 0]) > 0.1] = 2                                 # the outer faces: ears
        head.data.polygons.foreach_set("material_index", slots)
        head.modifiers.new("Subdivision", 'SUBSURF').levels = 4
        head.modifiers["Subdivision"].render_levels = 4
        bpy.ops.object.shade_smooth()
        faces += len(head.data.polygons) * 4 ** 4
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.15 * max(1, heads / 2), segments=64, ring_count=32,
                                         location=(0.0, 0.1, -0.1 * max(1, heads / 2)))
    body = bpy.context.active_object
    body.name = "Body"
    body.data.materials.append(skin)
    body.modifiers.new("Subdivision", 'SUBSURF').levels = 2
    body.modifiers["Subdivision"].render_levels = 2
    faces += len(body.data.polygons) * 4 ** 2
    # teeth: one source in an excluded collection, collection instances, made real
    collection = bpy.data.collections.new("Tooth")
    scene.collection.children.link(collection)
    bpy.ops.mesh.primitive_cube_add(size=0.008)
    tooth = bpy.context.active_object
    tooth.name = "Tooth"
    tooth.data.materials.append(enamel)
    tooth.modifiers.new("Subdivision", 'SUBSURF').levels = 2
    collection.objects.link(tooth)
    for other in list(tooth.users_collection):
        if other != collection:
            other.objects.unlink(tooth)
    scene.view_layers[0].layer_collection.children[collection.name].exclude = True
    for index in range(teeth):
        empty = bpy.data.objects.new("Tooth {}".format(index), None)
        empty.instance_type, empty.instance_collection = 'COLLECTION', collection
        empty.location = (0.01 * (index - teeth / 2), -0.09, 0.2)
        scene.collection.objects.link(empty)
    scene.view_layers[0].update()
    start = time.perf_counter()
    api.make_instances_real(scene, scene.view_layers[0])
    make_real = time.perf_counter() - start
    faces += teeth * 6 * 16
    span = 0.25 * heads + 0.3
    bpy.ops.object.camera_add(location=(0.0, -1.2 * span, 0.2), rotation=(math.pi / 2, 0.0, 0.0))
    scene.camera = bpy.context.active_object
    bpy.ops.object.light_add(type='AREA', location=(0.5 * span, -span, span))
    key = bpy.context.active_object
    key.data.energy, key.data.size = 30.0 * span, 0.5 * span
    demo.aim(key, (0.0, 0.0, 0.1))
    bpy.ops.object.light_add(type='SPOT', location=(0.0, span, 0.5))
    rim = bpy.context.active_object
    rim.data.energy = 100.0 * span
    demo.aim(rim, (0.0, 0.0, 0.2))
    return scene, faces, make_real


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--heads", type=int, default=6)
    parser.add_argument("--teeth", type=int, default=20)
    parser.add_argument("--samples", type=int, default=16, help="bake samples")
    parser.add_argument("--resolution", default="1920x1080")
    parser.add_argument("--oblique-light", choices=("on", "off"), default=None,
                        help="the materials' Oblique Light (default: as the presets, on)")
    parser.add_argument("--slab-shapes", choices=("on", "off"), default=None,
                        help="the materials' Slab Shapes (default: as the presets, on)")
    parser.add_argument("--thin-auto", choices=("on", "off"), default=None,
                        help="the materials' Auto Thin Parts (default: as the presets, on)")
    parser.add_argument("--render", type=int, default=0, metavar="WIDTH",
                        help="after the prepass, render the character this wide (16 samples) to production.png")
    parser.add_argument("--docs", action="store_true", help="also copy production.png to docs/figures/production/")
    parser.add_argument("--out", default=os.path.join(ROOT, "out", "bench"))
    args = parser.parse_args(argv)
    if args.docs and not args.render:
        args.render = 640
    width, height = (int(v) for v in args.resolution.lower().split("x"))
    import bpy
    enabled = demo.enable_extension(bpy)
    try:
        api = importlib.import_module(enabled.package + ".swiss_sss_addon.api")
        options = {key: getattr(args, key) == "on" for key in ("oblique_light", "slab_shapes", "thin_auto")
                   if getattr(args, key) is not None}
        scene, faces, make_real = build(bpy, api, args.heads, args.teeth, width, height, options)
        before = peak_rss_mb()
        start = time.perf_counter()
        with RssSampler() as rss:
            report = api.bake_prepass(samples=args.samples, write_cache_files=False)
        wall = time.perf_counter() - start
        objects = report["objects"]
        row = {"heads": args.heads, "teeth": args.teeth, "faces": faces, "objects": len(objects),
               "samples": sum(info.get("samples", 0) for info in objects.values()),
               "queries": sum(info.get("queries", 0) for info in objects.values()),
               "prepass_s": round(wall, 2), "make_real_s": round(make_real, 3),
               **{key: round(sum(info.get(key, 0.0) for info in objects.values()), 2) for key in PHASES},
               "commit_s": round(report.get("commit_s", 0.0), 2),
               **{"step_{}_s".format(step): round(spent, 2) for step, spent in report.get("steps_s", {}).items()},
               "peak_rss_mb_before": round(before), "peak_rss_mb": round(peak_rss_mb()),
               **{"rss_{}_mb".format(step): mb for step, mb in rss.per_step(start, report.get("steps_s", {})).items()}}
        # Auto Thin Parts: how many object-material pairs got each option
        chosen = [c["option"] for info in objects.values() for c in info.get("thin_option", {}).values()]
        if chosen:
            row["thin_options"] = " ".join("{}:{}".format(o, chosen.count(o)) for o in sorted(set(chosen)))
        if args.render:
            picture = os.path.join(args.out, "production.png")
            os.makedirs(args.out, exist_ok=True)
            scene.render.resolution_percentage = max(1, int(round(100.0 * args.render / width)))
            scene.cycles.samples = 16
            scene.render.image_settings.file_format = 'PNG'
            scene.render.filepath = picture
            start = time.perf_counter()
            bpy.ops.render.render(write_still=True)
            row["render_s"] = round(time.perf_counter() - start, 1)
            if args.docs:
                folder = os.path.join(ROOT, "docs", "figures", "production")
                os.makedirs(folder, exist_ok=True)
                shutil.copyfile(picture, os.path.join(folder, "character.png"))
    finally:
        demo.disable_extension(bpy, enabled)
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "production.csv")
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(row))
        writer.writeheader()
        writer.writerow(row)
    for key, value in row.items():
        print("{:>20} {}".format(key, value))
    for name, info in objects.items():          # per object: where the gather's time goes, what Auto chose
        print("object {}: {} samples, bake {:.2f} s, gather {:.2f} s (thin {:.2f} s){}".format(
            name, info.get("samples", 0), info.get("bake_s", 0.0), info.get("gather_s", 0.0),
            info.get("thin_gather_s", 0.0), "".join("; {} {}".format(m, c["option"])
                                                   for m, c in sorted(info.get("thin_option", {}).items()))))
    print("wrote " + path)
    print(json.dumps({"bpy": bpy.app.version_string, "cores": os.cpu_count(), "resolution": args.resolution,
                      "row": row, "warnings": len(report["warnings"])}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
