#!/usr/bin/env python3
"""Convert from Principled BSDF, measured: the converted S(wi)SS material against the Principled render.

Two scenes, each rendered with its Principled BSDF material and with ``api.convert_principled`` of it
(then Bake Prepass), same camera, lights and samples, film transparent (alpha = the object's mask):

  head    the demo head (tools/demo.py: subdivided Suzanne 0.2 m, key + rim light), a skin-like
          Principled: Random Walk, Base Color (0.80, 0.45, 0.35), Radius (1, 0.35, 0.2) × 5 mm,
          Roughness 0.45, IOR 1.4; regions: ears (the outer 30 % of the head's width on screen),
          face (the middle 40 %);
  sphere_rw  the head's material on a 0.1 m sphere (20 mean free paths thick in red);
  sphere  a 0.1 m sphere under the same lights, Christensen–Burley, a checker texture on Base Color
          (0.8, 0.3, 0.2) / (0.9, 0.8, 0.6), a noise texture on Roughness (0.3–0.6), a Bump node on
          Normal, a coat (weight 0.3); regions: top and bottom halves on screen.

Per scene and region: the mean linear RGB of each render, the ratio converted / Principled per
channel, and the Principled render against itself at another seed (the noise floor). Prints a
table; writes principled.csv and principled.md into --out.

Usage: compare_principled.py [--size PX] [--samples N] [--prepass-samples N] [--out DIR]
"""
import argparse
import csv
import importlib
import os
import sys
import tempfile

if __name__ == "__main__":  # started as written (tools/compare_principled.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="swiss_principled_user_"))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import numpy as np  # noqa: E402

import demo  # noqa: E402  (build_scene, enable_extension)
import demo_figures as figures  # noqa: E402


def principled_material(bpy, compat, name, base, radius, scale, method, roughness, ior=1.4, coat=0.0):
    material = bpy.data.materials.new(name)
    compat.ensure_node_tree(material)
    node = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    node.subsurface_method = method
    node.inputs["Base Color"].default_value = tuple(base) + (1.0,)
    node.inputs["Subsurface Weight"].default_value = 1.0
    node.inputs["Subsurface Radius"].default_value = radius
    node.inputs["Subsurface Scale"].default_value = scale
    node.inputs["Roughness"].default_value = roughness
    node.inputs["IOR"].default_value = ior
    node.inputs["Coat Weight"].default_value = coat
    return material, node


def textured_sphere(bpy, material, node):
    tree = material.node_tree
    coordinates = tree.nodes.new("ShaderNodeTexCoord")
    checker = tree.nodes.new("ShaderNodeTexChecker")
    checker.inputs["Scale"].default_value = 40.0
    checker.inputs["Color1"].default_value = (0.8, 0.3, 0.2, 1.0)
    checker.inputs["Color2"].default_value = (0.9, 0.8, 0.6, 1.0)
    tree.links.new(coordinates.outputs["Object"], checker.inputs["Vector"])
    tree.links.new(checker.outputs["Color"], node.inputs["Base Color"])
    noise = tree.nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = 30.0
    tree.links.new(coordinates.outputs["Object"], noise.inputs["Vector"])
    ramp = tree.nodes.new("ShaderNodeMapRange")
    ramp.inputs["To Min"].default_value, ramp.inputs["To Max"].default_value = 0.3, 0.6
    tree.links.new(noise.outputs["Fac"], ramp.inputs["Value"])
    tree.links.new(ramp.outputs["Result"], node.inputs["Roughness"])
    bump = tree.nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value = 0.3
    tree.links.new(noise.outputs["Fac"], bump.inputs["Height"])
    tree.links.new(bump.outputs["Normal"], node.inputs["Normal"])


def render(bpy, exr, scene, path, samples, seed):
    scene.cycles.samples, scene.cycles.seed = samples, seed
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    channels = exr.read_channels(path)
    names = {name.rpartition(".")[2]: name for name in channels}
    return np.stack([channels[names[c]] for c in "RGBA"], axis=-1).astype(np.float64)


def regions(kind, alpha):
    if kind == "head":
        return figures.head_regions(alpha)
    mask = alpha > 0.5
    rows = np.where(mask.any(axis=1))[0]
    y = (np.arange(alpha.shape[0]) - rows.min()) / max(1, rows.max() - rows.min())
    yy = np.broadcast_to(y[:, None], alpha.shape)
    return {"whole": mask, "top": mask & (yy > 0.5), "bottom": mask & (yy <= 0.5)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=96)
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--prepass-samples", type=int, default=16)
    parser.add_argument("--out", default=os.path.join(ROOT, "out", "principled"))
    args = parser.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    import bpy
    enabled = demo.enable_extension(bpy)
    rows = []
    try:
        api = importlib.import_module(enabled.package + ".swiss_sss_addon.api")
        compat = importlib.import_module(enabled.package + ".swiss_sss_addon.compat")
        exr = importlib.import_module(enabled.package + ".core.exr")
        for kind in ("head", "sphere_rw", "sphere"):
            scene, head = demo.build_scene(bpy, args.size, 1)
            scene.render.film_transparent = True
            scene.cycles.use_adaptive_sampling = False
            compat.set_single_exr(scene.render.image_settings)
            obj = head
            if kind == "head":
                material, node = principled_material(bpy, compat, "Principled skin", (0.80, 0.45, 0.35), (1.0, 0.35, 0.2),
                                                     0.005, 'RANDOM_WALK', 0.45)
            else:
                bpy.data.objects.remove(head)
                bpy.ops.mesh.primitive_uv_sphere_add(radius=0.1, segments=64, ring_count=32)
                obj = bpy.context.active_object
                bpy.ops.object.shade_smooth()
                if kind == "sphere_rw":
                    material, node = principled_material(bpy, compat, "Principled skin", (0.80, 0.45, 0.35),
                                                         (1.0, 0.35, 0.2), 0.005, 'RANDOM_WALK', 0.45)
                else:
                    material, node = principled_material(bpy, compat, "Principled textured", (0.8, 0.5, 0.4),
                                                         (1.0, 0.4, 0.25), 0.004, 'BURLEY', 0.45, coat=0.3)
                    textured_sphere(bpy, material, node)
            obj.data.materials.clear()
            obj.data.materials.append(material)
            base = os.path.join(args.out, kind)
            reference = render(bpy, exr, scene, base + "_principled.exr", args.samples, 1)
            again = render(bpy, exr, scene, base + "_principled_seed2.exr", args.samples, 2)
            converted, notes = api.convert_principled(obj)
            for note in notes:
                print("note:", note)
            api.bake_prepass(samples=args.prepass_samples, write_cache_files=False)
            swiss = render(bpy, exr, scene, base + "_swiss.exr", args.samples, 1)
            for region, mask in regions(kind, reference[..., 3]).items():
                mean_p = reference[..., :3][mask].mean(axis=0)
                mean_s = swiss[..., :3][mask].mean(axis=0)
                mean_n = again[..., :3][mask].mean(axis=0)
                rows.append({"scene": kind, "region": region, "pixels": int(mask.sum()),
                             **{"principled_" + c: round(float(v), 5) for c, v in zip("rgb", mean_p)},
                             **{"swiss_" + c: round(float(v), 5) for c, v in zip("rgb", mean_s)},
                             **{"ratio_" + c: round(float(v), 4) for c, v in zip("rgb", mean_s / mean_p)},
                             **{"noise_" + c: round(float(v), 4) for c, v in zip("rgb", mean_n / mean_p)}})
    finally:
        demo.disable_extension(bpy, enabled)
    path = os.path.join(args.out, "principled.csv")
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = ["| scene | region | pixels | Principled mean RGB | S(wi)SS mean RGB | ratio R / G / B | "
             "Principled seed 2 / seed 1 |", "|---|---|---|---|---|---|---|"]
    for row in rows:
        lines.append("| {scene} | {region} | {pixels} | {principled_r:.4f}, {principled_g:.4f}, {principled_b:.4f} | "
                     "{swiss_r:.4f}, {swiss_g:.4f}, {swiss_b:.4f} | {ratio_r:.3f} / {ratio_g:.3f} / {ratio_b:.3f} | "
                     "{noise_r:.3f} / {noise_g:.3f} / {noise_b:.3f} |".format(**row))
    table = "\n".join(lines)
    with open(os.path.join(args.out, "principled.md"), "w") as handle:
        handle.write("Blender {}, {} px, {} samples, prepass {} bake samples\n\n{}\n".format(
            bpy.app.version_string, args.size, args.samples, args.prepass_samples, table))
    print(table)
    print("wrote " + path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
