#!/usr/bin/env python
"""The built-in demo: a skin-like head (subdivided Suzanne) with a three-layer S(wi)SS skin material,
a key light in front and a rim light behind, rendered with Cycles on the CPU.

What it shows today (the paper's figures and the comparison with Cycles' SSS are later work):
  * profiles_skin.png / profiles_skin.csv: the three models (+ QD with the near-source correction)
    against the project's Monte Carlo for Jensen's skin1, r*Rd(r) per channel;
  * beauty.png: the material rendered from the illumination-map prepass (the exact profiles);
  * beauty_preview.png: the same through the live preview (Cycles Random Walk fitted per layer);
  * demo.blend with the packed lookup textures and the prepass results on the head;
  * summary.md: what was baked and how long each step took.
Usage: python tools/demo.py [--out DIR] [--size PX] [--samples N] [--prepass-samples N] [--no-prepass]
"""
import argparse
import json
import os
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
USER_RESOURCES = tempfile.mkdtemp(prefix="swiss_demo_user_")
os.environ.setdefault("BLENDER_USER_RESOURCES", USER_RESOURCES)   # before bpy: keep the user's config clean

import numpy as np                                    # noqa: E402

sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tests"))


def plot_profiles(out_dir):
    """r * Rd(r) of the three models + single scattering against Monte Carlo for skin1 (mm)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import profiles
    from reference.montecarlo import load_dataset

    m = profiles.MEASURED["skin1"]
    sa, ssp = np.array(m["sigma_a"]), np.array(m["sigma_s_prime"])
    stp = sa + ssp
    cases = {c["channel"]: c for c in load_dataset() if c["material"] == "Skin1"}
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharey=False)
    rows = []
    r = np.geomspace(0.01, 30, 300)
    single = profiles.rd_single(r, sa, ssp, 0.0, 1.3)
    curves = {model: profiles.rd(model, r, sa, ssp, 1.3) + single for model in profiles.MODELS}
    curves["qd + near-source"] = profiles.rd("qd", r, sa, ssp, 1.3, near_source=True) + single
    for c, (ax, name) in enumerate(zip(axes, "RGB")):
        case = cases[name]
        e = case["edges"] / stp[c]                                # mfp -> mm
        mid = np.sqrt(e[:-1] * e[1:])
        mc = (case["rd_single"] + case["rd_multiple"]) * stp[c] ** 2
        sel = (mid > 0.01) & (mid < 30) & (mc > 0)
        ax.loglog(mid[sel], (mid * mc)[sel], "k.", ms=4, label="Monte Carlo")
        for label, v in curves.items():
            ax.loglog(r, r * v[:, c], lw=1.2, label=label)
        ax.set_title(f"skin1, {name} (1/σt' = {1 / stp[c]:.2f} mm)")
        ax.set_xlabel("r [mm]")
        ax.set_ylim(1e-5, None)
    axes[0].set_ylabel("r · Rd(r)  [1/mm], multiple + single scattering")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    path = os.path.join(out_dir, "profiles_skin.png")
    fig.savefig(path, dpi=120)
    with open(os.path.join(out_dir, "profiles_skin.csv"), "w") as f:
        f.write("r_mm," + ",".join(f"{k.replace(' ', '_')}_{ch}" for k in curves for ch in "RGB") + "\n")
        for i, x in enumerate(r):
            f.write(f"{x:.6g}," + ",".join(f"{curves[k][i, c]:.6g}" for k in curves for c in range(3)) + "\n")
    return path


def build_scene(bpy, size, samples):
    bpy.ops.wm.read_homefile(use_factory_startup=True)
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    scene.unit_settings.scale_length = 1.0
    bpy.ops.mesh.primitive_monkey_add(size=0.2, location=(0.0, 0.0, 0.0))
    head = bpy.context.active_object
    head.name = "Head"
    head.rotation_euler = (0.0, 0.0, 0.0)
    sub = head.modifiers.new("Subdivision", 'SUBSURF')
    sub.levels = sub.render_levels = 2
    bpy.ops.object.shade_smooth()
    bpy.ops.object.camera_add(location=(0.0, -0.5, 0.03), rotation=(1.5, 0.0, 0.0))
    scene.camera = bpy.context.active_object
    bpy.ops.object.light_add(type='AREA', location=(0.35, -0.45, 0.35))
    key = bpy.context.active_object
    key.name = "Key"
    key.data.energy = 8.0
    key.data.size = 0.3
    key.rotation_euler = (0.9, 0.0, 0.6)
    bpy.ops.object.light_add(type='SPOT', location=(0.0, 0.45, 0.15))
    rim = bpy.context.active_object
    rim.name = "Rim"
    rim.data.energy = 15.0
    rim.rotation_euler = (-1.35, 0.0, 3.14159)
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    scene.cycles.samples = samples
    scene.cycles.seed = 1
    scene.cycles.use_denoising = False
    scene.render.resolution_x = scene.render.resolution_y = size
    return scene, head


def enable_extension(bpy):
    import addon_utils
    repo_dir = tempfile.mkdtemp(prefix="swiss_demo_repo_")
    os.symlink(ROOT, os.path.join(repo_dir, "swiss_sss"), target_is_directory=True)
    bpy.context.preferences.extensions.repos.new(name="swiss_demo", module="swiss_demo",
                                                 custom_directory=repo_dir, source='USER')
    module = addon_utils.enable("bl_ext.swiss_demo.swiss_sss", default_set=True)
    if module is None:
        raise RuntimeError("could not enable the S(wi)SS extension from " + ROOT)
    return "bl_ext.swiss_demo.swiss_sss"


def main(argv=None):
    ap = argparse.ArgumentParser(description="S(wi)SS demo scene")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "demo"))
    ap.add_argument("--size", type=int, default=192, help="render resolution in pixels (square)")
    ap.add_argument("--samples", type=int, default=32, help="Cycles samples per pixel")
    ap.add_argument("--prepass-samples", type=int, default=8, help="Cycles samples of the irradiance bake")
    ap.add_argument("--max-samples", type=int, default=None, help="cap on surface samples per object")
    ap.add_argument("--no-prepass", action="store_true", help="render the live preview only")
    args = ap.parse_args(argv)
    if args.size < 8 or args.samples < 1 or args.prepass_samples < 1:
        ap.error("--size must be >= 8, --samples and --prepass-samples >= 1")
    os.makedirs(args.out, exist_ok=True)
    timings = {}

    t = time.perf_counter()
    plot_profiles(args.out)
    timings["profiles chart"] = time.perf_counter() - t

    import bpy
    import importlib
    module = enable_extension(bpy)
    api = importlib.import_module(module + ".swiss_sss_addon.api")
    try:
        scene, head = build_scene(bpy, args.size, args.samples)
        t = time.perf_counter()
        material = api.setup_material(head, preset="skin", settings={"live_preview": True})
        timings["setup_material"] = time.perf_counter() - t
        t = time.perf_counter()
        baked = api.bake_profiles(material)
        timings["bake_profiles"] = time.perf_counter() - t
        scene.render.image_settings.file_format = 'PNG'
        t = time.perf_counter()
        scene.render.filepath = os.path.join(args.out, "beauty_preview.png")
        bpy.ops.render.render(write_still=True)
        timings["render (live preview)"] = time.perf_counter() - t
        prepass_report = None
        if not args.no_prepass:
            prepass = importlib.import_module(module + ".swiss_sss_addon.prepass")
            options = {"samples": args.prepass_samples}
            if args.max_samples:
                options["max_samples"] = args.max_samples
            t = time.perf_counter()
            prepass_report = prepass.bake_prepass(bpy.context, objects=[head], **options)
            timings["bake_prepass"] = time.perf_counter() - t
            material.swiss_sss.live_preview = False
            t = time.perf_counter()
            scene.render.filepath = os.path.join(args.out, "beauty.png")
            bpy.ops.render.render(write_still=True)
            timings["render (prepass)"] = time.perf_counter() - t
        else:
            import shutil
            shutil.copy(os.path.join(args.out, "beauty_preview.png"), os.path.join(args.out, "beauty.png"))
        bpy.ops.wm.save_as_mainfile(filepath=os.path.join(args.out, "demo.blend"), compress=True)
        luts = [img for img in bpy.data.images if img.name.startswith("SwissSSS LUT")]
        with open(os.path.join(args.out, "summary.md"), "w") as f:
            f.write("# S(wi)SS demo\n\n")
            f.write(f"Blender {bpy.app.version_string}, {args.size}x{args.size} px, {args.samples} samples, "
                    f"Cycles CPU; prepass bake {args.prepass_samples} samples"
                    f"{' (skipped: --no-prepass)' if args.no_prepass else ''}.\n\n")
            f.write("| step | seconds |\n|---|---|\n")
            for k, v in timings.items():
                f.write(f"| {k} | {v:.2f} |\n")
            f.write("\n| lookup texture | size | properties |\n|---|---|---|\n")
            for img in luts:
                props = {k: img[k] for k in img.keys() if isinstance(img[k], (int, float, str))}
                f.write(f"| {img.name} | {img.size[0]}x{img.size[1]} | {json.dumps(props)[:200]} |\n")
            f.write(f"\nbake_profiles returned: {baked!r}\n")
            if prepass_report is not None:
                f.write(f"\nbake_prepass report: {json.dumps(prepass_report, default=str)[:2000]}\n")
        print("demo written to", args.out)
        for k, v in timings.items():
            print(f"  {k:16s} {v:6.2f} s")
    finally:
        import addon_utils
        addon_utils.disable(module, default_set=True)      # removes our handlers (bpy 4.5 exit hang, P1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
