#!/usr/bin/env python3
"""What the prepass's Cycles bake pays for: a colour-attribute bake traces every face *corner*.

Cycles bakes a POINT colour attribute per face corner and averages the corners of each vertex
(``object_bake_api.cc``: one bake pixel per corner, seeded by the vertex). Are those corners
copies of one path (wasted work) or independent samples (more samples per vertex)? This bakes the
demo head's evaluated mesh (Suzanne 0.2 m, Subdivision --level, smooth; an area key, a sun, a
floor for the bounce light) the way the prepass does, twice with two seeds, and a proxy mesh
holding each vertex in exactly one corner (disjoint triangles: a packing of the mesh's own
triangles, the rest a tiny triangle each in the tangent plane; custom normals = the vertex
normals; invisible to every ray, so the real mesh still shadows and bounces) at several sample
counts. Per run: seconds, the mean, and the noise: RMS of seed 1 - seed 0 over the mean, / sqrt 2.

--objects K instead: K copies of the head (a sun only) baked as the prepass bakes them, each
selected object in turn (a Cycles scene sync each), and as one joined mesh: seconds of each and
the joining, and the means (what one joined bake of every object would save).

Usage: bench_bake.py [--level 2] [--samples 16] [--proxy-samples 16,48,64] [--out DIR]
       bench_bake.py --objects 6 --level 4 --samples 1
Prints a table and one JSON line; writes out/bench/bake.csv (--objects: bake_objects.csv).
"""
import argparse
import csv
import json
import os
import sys
import time

if __name__ == "__main__":  # started as written (tools/bench_bake.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

import numpy as np  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RAYS = ("visible_camera", "visible_diffuse", "visible_glossy", "visible_transmission", "visible_volume_scatter",
        "visible_shadow")


def _empty_scene(bpy):
    bpy.ops.wm.read_homefile(use_factory_startup=True)
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    sc = bpy.context.scene
    sc.render.engine = 'CYCLES'
    sc.cycles.device = 'CPU'
    return sc


def _head_mesh(bpy, level):
    """The demo head's evaluated mesh (Suzanne 0.2 m, Subdivision ``level``, smooth), white; the
    object it came from removed."""
    bpy.ops.mesh.primitive_monkey_add(size=0.2)
    head = bpy.context.object
    modifier = head.modifiers.new("Subdivision", 'SUBSURF')
    modifier.levels = modifier.render_levels = level
    bpy.ops.object.shade_smooth()
    mesh = bpy.data.meshes.new_from_object(head.evaluated_get(bpy.context.evaluated_depsgraph_get()))
    bpy.data.objects.remove(head)
    mesh.materials.append(bpy.data.materials.new("White"))
    return mesh


def _baked_object(bpy, sc, name, mesh, location=(0.0, 0.0, 0.0)):
    """An object of ``mesh`` in the scene with the POINT colour attribute "E" the bakes write."""
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    sc.collection.objects.link(obj)
    mesh.color_attributes.active_color = mesh.color_attributes.new("E", 'FLOAT_COLOR', 'POINT')
    return obj


def scene(bpy, level):
    sc = _empty_scene(bpy)
    bpy.ops.mesh.primitive_plane_add(size=2.0, location=(0.0, 0.0, 0.1))
    key = bpy.data.objects.new("Key", bpy.data.lights.new("Key", 'AREA'))
    key.data.energy, key.data.size = 30.0, 0.3
    key.location, key.rotation_euler = (0.4, -0.6, 0.6), (0.9, 0.0, 0.6)
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", 'SUN'))
    sun.data.energy = 2.0
    sun.rotation_euler = (0.5, 0.3, 2.5)
    for light in (key, sun):
        sc.collection.objects.link(light)
    mesh = _head_mesh(bpy, level)
    return sc, _baked_object(bpy, sc, "Baked", mesh, (0.0, 0.0, 0.25)), mesh.materials[0]


def bake(bpy, sc, objs, samples, seed=0):
    """The prepass's bake (DIFFUSE direct + indirect to the colour attribute) of ``objs``, each
    selected object in turn; its seconds."""
    sc.cycles.samples, sc.cycles.seed = samples, seed
    with bpy.context.temp_override(active_object=objs[0], object=objs[0], selected_objects=objs,
                                   selected_editable_objects=objs):
        start = time.perf_counter()
        result = bpy.ops.object.bake(type='DIFFUSE', pass_filter={'DIRECT', 'INDIRECT'}, target='VERTEX_COLORS',
                                     use_clear=True)
    if 'FINISHED' not in result:
        raise RuntimeError("the bake did not finish: {}".format(result))
    return time.perf_counter() - start


def colours(mesh):
    attribute = mesh.color_attributes["E"]
    values = np.empty(len(attribute.data) * 4, np.float32)
    attribute.data.foreach_get("color", values)
    return values.reshape(-1, 4)[:, :3].astype(np.float64)


def write_csv(path, rows):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print("wrote " + path)


def proxy(bpy, sc, temp, white, offset):
    """Every vertex of ``temp`` in exactly one corner of a mesh that no ray sees."""
    mesh = temp.data
    n = len(mesh.vertices)
    matrix = np.array(temp.matrix_world)
    co = np.empty(n * 3)
    mesh.vertices.foreach_get("co", co)
    normals = np.empty(n * 3)
    mesh.vertices.foreach_get("normal", normals)
    world = co.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]
    nrm = normals.reshape(-1, 3) @ np.linalg.inv(matrix[:3, :3])
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    mesh.calc_loop_triangles()
    tris = np.empty(len(mesh.loop_triangles) * 3, np.int64)
    mesh.loop_triangles.foreach_get("vertices", tris)
    used = np.zeros(n, bool)
    faces = []
    for a, b, c in tris.reshape(-1, 3):
        if not (used[a] or used[b] or used[c]):
            used[a] = used[b] = used[c] = True
            faces.append([a, b, c])
    packed = len(faces)
    left = np.flatnonzero(~used)
    t1 = np.cross(nrm, [0.577, 0.577, 0.577])
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    t2 = np.cross(nrm, t1)
    extra = np.empty((2 * len(left), 3))
    extra_n = np.repeat(nrm[left], 2, axis=0)
    extra[0::2] = world[left] + 1e-6 * t1[left]
    extra[1::2] = world[left] + 1e-6 * t2[left]
    faces += [[v, n + 2 * k, n + 2 * k + 1] for k, v in enumerate(left)]
    points = np.concatenate([world, extra]) + offset * np.concatenate([nrm, extra_n])
    point_normals = np.concatenate([nrm, extra_n])
    faces = np.array(faces, np.int64)
    g = np.cross(points[faces[:, 1]] - points[faces[:, 0]], points[faces[:, 2]] - points[faces[:, 0]])
    flip = (g * point_normals[faces].sum(axis=1)).sum(axis=1) < 0          # wound along the normals
    faces[flip] = faces[flip][:, [0, 2, 1]]
    pm = bpy.data.meshes.new("Proxy")
    pm.vertices.add(len(points))
    pm.vertices.foreach_set("co", points.ravel())
    pm.loops.add(faces.size)
    pm.loops.foreach_set("vertex_index", faces.ravel())
    pm.polygons.add(len(faces))
    pm.polygons.foreach_set("loop_start", np.arange(0, faces.size, 3))
    pm.polygons.foreach_set("use_smooth", np.ones(len(faces), bool))
    pm.update()
    pm.normals_split_custom_set_from_vertices([tuple(v) for v in point_normals])
    pm.materials.append(white)
    obj = _baked_object(bpy, sc, "Proxy", pm)
    for name in RAYS:
        setattr(obj, name, False)
    return obj, n, packed, len(left)


def objects(bpy, count, level, samples, out):
    """``count`` heads baked one selected object after another, then joined into one mesh."""
    sc = _empty_scene(bpy)
    base = _head_mesh(bpy, level)
    sc.collection.objects.link(bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", 'SUN')))
    heads = [_baked_object(bpy, sc, "Head.{:03d}".format(k), base.copy(), (0.3 * (k % 8), 0.3 * (k // 8), 0.0))
             for k in range(count)]
    separate = bake(bpy, sc, heads, samples)
    start = time.perf_counter()
    meshes = []
    for obj in heads:
        mesh = obj.data.copy()
        mesh.transform(obj.matrix_world)
        meshes.append(mesh)
        obj.hide_render = True
    joined = bpy.data.objects.new("Joined", meshes[0])
    sc.collection.objects.link(joined)
    for mesh in meshes[1:]:
        other = bpy.data.objects.new("Part", mesh)
        sc.collection.objects.link(other)
        with bpy.context.temp_override(active_object=joined, object=joined, selected_objects=[joined, other],
                                       selected_editable_objects=[joined, other]):
            bpy.ops.object.join()
    join_s = time.perf_counter() - start
    one = bake(bpy, sc, [joined], samples)
    means = [float(np.mean(colours(obj.data))) for obj in (heads + [joined])]
    row = {"objects": count, "vertices": len(joined.data.vertices), "samples": samples,
           "separate_s": round(separate, 3), "joined_s": round(one, 3), "join_s": round(join_s, 3),
           "mean_separate": round(float(np.mean(means[:-1])), 5), "mean_joined": round(means[-1], 5)}
    print("  ".join("{} {}".format(k, v) for k, v in row.items()))
    write_csv(os.path.join(out, "bake_objects.csv"), [row])
    print(json.dumps({"bpy": bpy.app.version_string, "row": row}))
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--level", type=int, default=2, help="Subdivision level of the head")
    parser.add_argument("--samples", type=int, default=16, help="bake samples of the prepass's own bake")
    parser.add_argument("--proxy-samples", default="16,48,64")
    parser.add_argument("--offset", type=float, default=1e-5, help="the proxy above the surface (m)")
    parser.add_argument("--objects", type=int, default=0, metavar="K",
                        help="K heads baked one by one and joined (see above) instead")
    parser.add_argument("--out", default=os.path.join(ROOT, "out", "bench"))
    args = parser.parse_args(argv)
    import bpy
    if args.objects:
        return objects(bpy, args.objects, args.level, args.samples, args.out)
    sc, temp, white = scene(bpy, args.level)
    mesh = temp.data
    n, corners = len(mesh.vertices), len(mesh.loops)
    rows = []
    runs = {}
    for seed in (0, 1):
        runs[seed] = (bake(bpy, sc, [temp], args.samples, seed), colours(mesh))
    reference = 0.5 * (runs[0][1] + runs[1][1])

    def row(kind, samples, paths, pair):
        (s0, v0), (s1, v1) = pair
        mean = float(v0.mean())
        noise = float(np.sqrt(np.mean((v1 - v0) ** 2)) / mean / np.sqrt(2.0))
        bias = float(np.mean(0.5 * (v0 + v1)) / reference.mean() - 1.0)
        rows.append({"bake": kind, "samples": samples, "paths_per_vertex": round(paths, 2),
                     "seconds": round(0.5 * (s0 + s1), 3), "mean": round(mean, 5), "noise": round(noise, 5),
                     "mean_vs_corner_bake": round(bias, 5)})

    row("corners (the prepass)", args.samples, args.samples * corners / n, (runs[0], runs[1]))
    obj, _n, packed, left = proxy(bpy, sc, temp, white, args.offset)
    for samples in (int(v) for v in args.proxy_samples.split(",")):
        pair = []
        for seed in (0, 1):
            seconds = bake(bpy, sc, [obj], samples, seed)
            pair.append((seconds, colours(obj.data)[:n]))
        row("one corner per vertex", samples, samples * (1.0 + 2.0 * left / n), pair)
    print("vertices {}, corners {} ({:.2f} per vertex); proxy: {} packed triangles, {} tiny ones".format(
        n, corners, corners / n, packed, left))
    print("{:>24} {:>8} {:>10} {:>9} {:>9} {:>8} {:>10}".format("bake", "samples", "paths/vtx", "seconds", "mean",
                                                               "noise", "mean vs"))
    for r in rows:
        print("{bake:>24} {samples:>8} {paths_per_vertex:>10} {seconds:>9} {mean:>9} {noise:>8} "
              "{mean_vs_corner_bake:>+10}".format(**r))
    write_csv(os.path.join(args.out, "bake.csv"), rows)
    print(json.dumps({"bpy": bpy.app.version_string, "vertices": n, "corners": corners, "rows": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
