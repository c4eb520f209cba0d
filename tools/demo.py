#!/usr/bin/env python3
"""The built-in demo: a skin-like head (subdivided Suzanne) with a three-layer S(wi)SS skin material,
a key light in front and a rim light behind, rendered with Cycles on the CPU, and the paper's
figures and Table 1 reproduced from those renders.

Every figure is made from the renders' multilayer EXR files read back (linear radiance, one
exposure for all, sRGB; see tools/demo_figures.py). Into --out (default out/demo) it writes:
  passes.exr            every Cycles pass and S(wi)SS AOV of the skin render (multilayer EXR)
  components.exr        the compositor's "S(wi)SS Recombine" outputs (every component, Image, Check)
  beauty.png            the skin head from the illumination-map prepass (the exact profiles)
  beauty_preview.png    the same through the live preview (Cycles Random Walk fitted per layer)
  fig04_components.png  every component pass (paper Figure 4) and the beauty (Figure 6)
  fig10_front_back.png  layer 1 alone (QD): front, back and their sum (Figure 10)
  fig11_layers.png      one / two / three layers: QD; QD + better dipole; + classical dipole (Figure 11)
  fig08_models.png      layer 1 alone with the classical dipole / better dipole / QD (Figure 8)
  fig09_details.png     close-ups of fig08 (Figure 9)
  fig12_sss_models.png  the SSS component alone for the three models (Figure 12)
  fig07_materials.png   skin / marble / ketchup (Figure 7)
  fig01_regrade.png     the three SSS layers, the beauty and a regraded composite (Figure 1)
  regraded.exr, regrade.json   that composite and its grade (tools/swiss_regrade.py reproduces it)
  table1_timings.md/.csv       time per frame per model (Table 1)
  panel_radius.png, panel_specular.png, panel_back_single.png   what the panel's main controls do
  profiles_skin.png/.csv       the three models against the project's Monte Carlo for Jensen's skin1
  orbit_strip.png       the key light orbiting the head, the prepass per frame (--orbit-frames, 8)
  renders/<config>/            the EXRs of every configuration rendered (renders/orbit/: the strip's)
  demo.blend, summary.md
Usage: python tools/demo.py [--out DIR] [--size PX] [--samples N] [--prepass-samples N]
                            [--max-samples N] [--orbit-frames N] [--no-prepass] [--docs]
"""
import argparse
import json
import os
import shutil
import sys
import tempfile
import time

if __name__ == "__main__":  # started as written (tools/demo.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
USER_RESOURCES = tempfile.mkdtemp(prefix="swiss_demo_user_")
os.environ.setdefault("BLENDER_USER_RESOURCES", USER_RESOURCES)   # before bpy: keep the user's config clean

import numpy as np                                    # noqa: E402

sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tests"))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import _extension                                     # noqa: E402
import demo_figures as figures                       # noqa: E402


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


def aim(obj, target):
    """Point a light's (or camera's) -Z axis at target, up along +Y."""
    from mathutils import Vector
    direction = Vector(target) - obj.location
    obj.rotation_euler = direction.to_track_quat('-Z', 'Y').to_euler()


def orbit_key(bpy, frames):
    """Keyframe the Key light a quarter turn around the head (its height kept, aimed at the head)
    over frames 1..frames: the orbit sequence of the demo and tools/bench_temporal.py."""
    import math
    key = bpy.data.objects["Key"]
    x, y, z = key.location
    radius, start = math.hypot(x, y), math.atan2(y, x)
    for frame in range(1, frames + 1):
        angle = start + 0.5 * math.pi * (frame - 1) / max(frames - 1, 1)
        key.location = (radius * math.cos(angle), radius * math.sin(angle), z)
        aim(key, (0.0, 0.0, 0.0))
        key.keyframe_insert("location", frame=frame)
        key.keyframe_insert("rotation_euler", frame=frame)


SWELL = 0.002          # m: swell_key's largest displacement along the normal


def swell_key(head):
    """A shape key "Swell" on the head (its Basis first) that moves the surface along its normals by
    up to SWELL, varying over the head: a deforming object (tools/bench_temporal.py's deform sequence,
    tools/bench_prepass.py --deform). Returns the key; its value sets how much."""
    import math
    head.shape_key_add(name="Basis")
    swell = head.shape_key_add(name="Swell")
    for vertex, point in zip(head.data.vertices, swell.data):
        p = vertex.co
        point.co = p + vertex.normal * SWELL * (0.5 + 0.5 * math.sin(40.0 * p.x + 25.0 * p.z))
    return swell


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
    rim.data.energy = 40.0
    aim(rim, (0.0, 0.0, 0.02))
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    scene.cycles.samples = samples
    scene.cycles.seed = 1
    scene.cycles.use_denoising = False
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = 'Standard'      # PNGs from the scene match the figures' sRGB
    return scene, head


def enable_extension(bpy):
    """The working tree enabled as ``bl_ext.swiss_demo.swiss_sss`` in a fixed folder (numba's cache)."""
    return _extension.enable(bpy, "swiss_demo", _extension.stable_repo_dir("swiss_sss_demo"))


def extension_modules(enabled, *names):
    """The enabled extension's modules by their path in it ("swiss_sss_addon.api", "core.exr")."""
    import importlib
    return [importlib.import_module(enabled.package + "." + name) for name in names]


def disable_extension(bpy, enabled):
    _extension.disable(bpy, enabled)


# -- the configurations rendered --------------------------------------------------------------------
# Each is a preset plus changes (validation's nested-dict form). They run in this order; a
# configuration whose profile tables match the previous prepass (only weights changed) renders
# without a new prepass (api.prepass_state says so).

PAPER_SKIN_MODELS = {"sss1": {"model": "QD"}, "sss2": {"model": "BETTER_DIPOLE"},
                     "sss3": {"model": "BETTER_DIPOLE"}}            # the paper's Figure 7 skin
DEMO_SKIN = {"sss1": {"model": "QD", "back_weight": 0.3}, "sss2": {"model": "BETTER_DIPOLE"},
             "sss3": {"model": "BETTER_DIPOLE"}, "diffuse_weight": 0.05,
             "diffuse_color": (0.8, 0.55, 0.45)}                   # every component present once
LAYER1_ONLY = {"sss1": {"weight": 1.0, "back_weight": 1.0, "single_weight": 1.0},
               "sss2": {"enabled": False}, "sss3": {"enabled": False}}
PAPER_TIMES_S = {"DIPOLE": 43.0, "BETTER_DIPOLE": 62.0, "QD": 362.0}   # the paper's Table 1 (V-Ray, 2013)
MODEL_LABELS = {"DIPOLE": "classical dipole", "BETTER_DIPOLE": "better dipole", "QD": "quantized diffusion"}


def _deep(base, changes):
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for key, value in changes.items():
        out[key] = dict(out.get(key, {}), **value) if isinstance(value, dict) else value
    return out


def _layer1(model):
    return _deep(LAYER1_ONLY, {"sss1": {"model": model}})


def configurations():
    """[(name, preset, changes, layer-1 radius factor)] in render order."""
    skin = DEMO_SKIN
    return [
        ("skin", "skin", skin, 1.0),
        ("skin_specular_off", "skin", _deep(skin, {"specular1": {"weight": 0.0}, "specular2": {"weight": 0.0}}), 1.0),
        ("skin_specular1", "skin", _deep(skin, {"specular2": {"weight": 0.0}}), 1.0),
        ("skin_radius_half", "skin", skin, 0.5),
        ("skin_radius_double", "skin", skin, 2.0),
        ("dipole", "skin", _layer1("DIPOLE"), 1.0),
        ("better_dipole", "skin", _layer1("BETTER_DIPOLE"), 1.0),
        ("qd", "skin", _layer1("QD"), 1.0),
        ("qd_back_off", "skin", _deep(_layer1("QD"), {"sss1": {"back_weight": 0.0}}), 1.0),
        ("qd_single_off", "skin", _deep(_layer1("QD"), {"sss1": {"single_weight": 0.0}}), 1.0),
        ("layers1", "skin", _deep(PAPER_SKIN_MODELS, {"sss2": {"enabled": False}, "sss3": {"enabled": False}}), 1.0),
        ("layers2", "skin", _deep(PAPER_SKIN_MODELS, {"sss3": {"enabled": False}}), 1.0),
        ("layers3", "skin", _deep(PAPER_SKIN_MODELS, {"sss3": {"model": "DIPOLE"}}), 1.0),
        ("marble", "marble", {"sss1": {"model": "QD"}}, 1.0),
        ("ketchup", "ketchup", {"sss1": {"model": "QD"}}, 1.0),
    ]


class Demo:
    def __init__(self, bpy, api, prepass, batch, regrade, exr, args):
        self.bpy, self.api, self.prepass, self.batch, self.regrade, self.exr = bpy, api, prepass, batch, regrade, exr
        self.args = args
        self.results = {}
        self.timings = {}
        self.prepass_reports = {}

    def quiet(self, message):
        if "FAILED" in message or "error" in message.lower():
            print(message)

    def render(self, name, scene, material, preset, changes, radius_factor=1.0, prepass=True, live_preview=False):
        api = self.api
        if radius_factor != 1.0:            # relative to the preset's own layer-1 scale (scene units)
            scale = api.preset_settings(preset, scene)["sss1"]["radius_scale"]
            changes = _deep(changes, {"sss1": {"radius_scale": scale * radius_factor}})
        api.apply_preset(material, preset, scene)
        api.configure(material, _deep(changes, {"live_preview": live_preview}))
        times = {}
        t = time.perf_counter()
        api.bake_profiles(material)
        times["profiles_s"] = time.perf_counter() - t
        times["prepass_s"] = 0.0
        if prepass and api.prepass_state(material) != "DONE":
            options = {"samples": self.args.prepass_samples, "write_cache_files": False}
            if self.args.max_samples:
                options["max_samples"] = self.args.max_samples
            t = time.perf_counter()
            report = self.prepass.bake_prepass(self.bpy.context, objects=[scene.objects["Head"]], **options)
            times["prepass_s"] = time.perf_counter() - t
            info = report["objects"].get("Head", {})
            for key in ("sample_s", "bake_s", "gather_s", "energy_s", "samples"):
                if key in info:
                    times[key] = info[key]
            self.prepass_reports[name] = report
        folder = os.path.join(self.args.out, "renders", name)
        report = self.batch.render_frames(scene, [1], folder, name=name, overwrite=True, prepass=False,
                                          samples=self.args.samples, log=self.quiet)
        if report["failed"]:
            raise RuntimeError("render of {} failed: {}".format(name, report["failed"]))
        times["render_s"] = report["seconds"][1][1]
        paths = report["files"][1]
        _, passes = self.exr.read_passes(paths["passes"])
        bad = figures.all_finite(passes)
        if bad:
            raise RuntimeError("{}: NaN or Inf in the passes {}".format(paths["passes"], ", ".join(bad)))
        out = self.regrade.regrade(passes)                       # unit weights: the beauty's components
        self.results[name] = {"components": out, "passes": passes, "times": times, "files": paths,
                              "settings": api.read_settings(material)}
        self.timings[name] = times
        print("  {:20s} profiles {:5.2f} s  prepass {:6.2f} s  render {:5.2f} s".format(
            name, times["profiles_s"], times["prepass_s"], times["render_s"]))
        return self.results[name]

    def image(self, name, component="Combined"):
        return self.results[name]["components"][component][..., :3]


def make_figures(demo, out, exposure):
    img = demo.image
    written = []

    def grid(file_name, tiles, **kw):
        figures.grid(os.path.join(out, file_name), tiles, exposure, **kw)
        written.append(file_name)

    skin = demo.results["skin"]["components"]
    grid("fig04_components.png",
         [(label, skin[key][..., :3]) for key, label in (
             ("sss1_front", "SSS1 front"), ("sss1_back", "SSS1 back"), ("sss1_single", "SSS1 single"),
             ("sss2_front", "SSS2 (front)"), ("sss3_back", "SSS3 back-scatter"), ("sss_combined", "SSS combined"),
             ("diffuse", "diffuse"), ("specular1", "specular 1"), ("specular2", "specular 2"),
             ("rest", "rest (world, other light)"), ("Combined", "beauty (Figure 6)"))],
         columns=6, auto_gain=True, title="S(wi)SS components of the skin head (paper Figure 4)")
    qd = demo.results["qd"]["components"]
    grid("fig10_front_back.png",
         [("front", qd["sss1_front"]), ("back", qd["sss1_back"]),
          ("front + back", qd["sss1_front"] + qd["sss1_back"]), ("beauty", img("qd"))],
         auto_gain=True, title="Layer 1 alone, quantized diffusion: front and back scattering (Figure 10)")
    grid("fig11_layers.png", [("one layer (QD)", img("layers1")), ("two layers (QD + BD)", img("layers2")),
                              ("three layers (QD + BD + dipole)", img("layers3"))],
         title="One, two and three SSS layers (Figure 11)")
    models = ("dipole", "better_dipole", "qd")
    labels = ("classical dipole", "better dipole", "quantized diffusion")
    grid("fig08_models.png", [(l, img(m)) for m, l in zip(models, labels)],
         title="Layer 1 alone with each model (Figure 8)")
    box = (0.08, 0.22, 0.48, 0.62)       # the left ear and brow of the head
    details = [(l, figures.crop(img(m), box)) for m, l in zip(models, labels)]
    details += [("|{} − QD|".format(l), np.abs(figures.crop(img(m), box) - figures.crop(img("qd"), box)))
                for m, l in zip(models[:2], ("dipole", "better dipole"))]
    grid("fig09_details.png", details, auto_gain=True,
         title="Close-ups of Figure 8 (Figure 9) and each dipole's difference from QD")
    grid("fig12_sss_models.png", [(l, img(m, "sss_combined")) for m, l in zip(models, labels)],
         title="The SSS component alone (Figure 12)")
    grid("fig07_materials.png", [("skin", img("skin")), ("marble", img("marble")), ("ketchup", img("ketchup"))],
         title="Skin, marble and ketchup (Figure 7)")
    grid("panel_radius.png", [("layer-1 radius ×0.5", img("skin_radius_half")), ("×1 (preset)", img("skin")),
                              ("×2", img("skin_radius_double"))], title="Scatter radius of the basic layer")
    grid("panel_specular.png", [("specular off", img("skin_specular_off")), ("specular 1", img("skin_specular1")),
                                ("specular 1 + 2", img("skin"))], title="The two specular layers")
    grid("panel_back_single.png", [("back weight 0", img("qd_back_off")), ("back 1, single 1", img("qd")),
                                   ("single weight 0", img("qd_single_off"))],
         title="Layer 1 back-scatter and single-scatter weights")
    return written


REGRADE = {"sss1_back": {"weight": 2.0}, "sss2_front": {"weight": 1.2, "tint": [1.0, 0.9, 0.85]},
           "sss3_back": {"weight": 2.5, "tint": [1.0, 0.8, 0.7]}, "sss1_single": {"weight": 1.5},
           "specular": {"weight": 0.7}}


def make_regrade(demo, out, exposure):
    grade = demo.regrade.parse_grade(REGRADE)
    graded = demo.regrade.regrade(demo.results["skin"]["passes"], grade)
    with open(os.path.join(out, "regrade.json"), "w") as f:
        json.dump(REGRADE, f, indent=1)
    demo.exr.write_layers(os.path.join(out, "regraded.exr"), {"Image": graded["Image"]})
    skin = demo.results["skin"]["components"]
    layer1 = skin["sss1_front"] + skin["sss1_back"] + skin["sss1_single"]
    figures.grid(os.path.join(out, "fig01_regrade.png"),
                 [("SSS layer 1", layer1), ("SSS layer 2", skin["sss2_front"]), ("SSS layer 3", skin["sss3_back"]),
                  ("beauty (unit weights)", skin["Combined"]), ("regraded composite", graded["Image"][..., :3])],
                 exposure, auto_gain=False,
                 title="Three SSS layers, the beauty and a composite regraded from the passes (Figure 1)")
    return float(np.max(np.abs(skin["Check"]))), float(np.max(np.abs(skin["Combined"])))


def make_orbit(demo, scene, material, out, frames):
    """orbit_strip.png: the demo skin with the Key light orbiting (orbit_key), the prepass run per
    frame by the batch render as on a farm; the light is put back afterwards. Flicker measured:
    tools/bench_temporal.py (docs/prepass.md §8)."""
    bpy, api = demo.bpy, demo.api
    key = bpy.data.objects["Key"]
    kept = (tuple(key.location), tuple(key.rotation_euler), scene.frame_start, scene.frame_end, scene.frame_current)
    api.apply_preset(material, "skin", scene)
    api.configure(material, _deep(DEMO_SKIN, {"live_preview": False}))
    orbit_key(bpy, frames)
    options = {"samples": demo.args.prepass_samples}
    if demo.args.max_samples:
        options["max_samples"] = demo.args.max_samples
    try:
        report = demo.batch.render_frames(scene, list(range(1, frames + 1)), os.path.join(out, "renders", "orbit"),
                                          name="orbit", overwrite=True, prepass=True, prepass_options=options,
                                          samples=demo.args.samples, log=demo.quiet)
        if report["failed"]:
            raise RuntimeError("orbit: frames failed: {}".format(report["failed"]))
        tiles = []
        for frame in range(1, frames + 1):
            _, passes = demo.exr.read_passes(report["files"][frame]["passes"])
            tiles.append(("frame {}".format(frame), passes["Combined"][..., :3]))
    finally:
        key.animation_data_clear()
        key.location, key.rotation_euler = kept[0], kept[1]
        scene.frame_start, scene.frame_end = kept[2], kept[3]
        scene.frame_set(kept[4])
    figures.grid(os.path.join(out, "orbit_strip.png"), tiles, figures.exposure_for(tiles[0][1]),
                 columns=min(8, frames), title="the key light a quarter turn around the head, the prepass per frame")
    print("  orbit strip: {} frames, {:.1f} s".format(frames, sum(sum(v) for v in report["seconds"].values())))
    return "orbit_strip.png"


def make_table(demo, out):
    import profiles
    rows = []
    for name in ("dipole", "better_dipole", "qd"):
        t = demo.timings[name]
        settings = demo.results[name]["settings"]
        model = settings["sss1"]["model"]
        physics_model, sigma_a, sigma_s_prime, eta, near = demo.api.layer_medium(settings, "sss1")
        error = float(np.max(profiles.auto.predicted_error(physics_model, sigma_a, sigma_s_prime, eta, near)))
        rows.append({"model": MODEL_LABELS[model], "profiles_s": t["profiles_s"], "prepass_s": t["prepass_s"],
                     "shape_error_pct": 100.0 * error, "near_source": "yes" if near else "no",
                     "irradiance_bake_s": t.get("bake_s", 0.0), "gather_s": t.get("gather_s", 0.0),
                     "render_s": t["render_s"], "frame_s": t["profiles_s"] + t["prepass_s"] + t["render_s"],
                     "surface_samples": t.get("samples", 0), "paper_s": PAPER_TIMES_S[model]})
    args = demo.args
    columns = [("model", "model (layer 1 only)"), ("profiles_s", "profile tables [s]"),
               ("prepass_s", "prepass [s]"), ("irradiance_bake_s", "of which irradiance bake [s]"),
               ("gather_s", "of which gather [s]"), ("render_s", "render [s]"), ("frame_s", "per frame [s]"),
               ("surface_samples", "surface samples"),
               ("shape_error_pct", "profile shape error vs Monte Carlo [%] (predicted, worst channel)"),
               ("near_source", "near-source correction"), ("paper_s", "paper, V-Ray [s]")]
    notes = ["Measured by `tools/demo.sh --size {0} --samples {1} --prepass-samples {2}` (Blender {3}, Cycles "
             "CPU, {4}x{4} px, {1} samples per pixel, {5} CPU cores; single runs on a machine that may be shared, "
             "so differences under ~20 % are noise).".format(args.size, args.samples, args.prepass_samples,
                                                            demo.bpy.app.version_string, args.size, os.cpu_count()),
             "The profiles are baked into lookup tables, so the prepass gather and the render cost the same "
             "for every model: only the table bake (milliseconds) depends on the model. The paper's times "
             "(last column, its Table 1: V-Ray on 2013 hardware at production resolution) grow with the "
             "model because it evaluates the profile (36 Gaussians for QD) at every shading point.",
             "Shape error: the energy-weighted profile shape error (multiple + exact single scattering) against "
             "the project's Monte Carlo, interpolated from the table measured by tools/gen_auto_table.py "
             "(profiles.auto.predicted_error) at each model's own medium (the artist colour is inverted per "
             "model); docs/physics.md has the measurements."]
    figures.write_table(os.path.join(out, "table1_timings.md"), os.path.join(out, "table1_timings.csv"), columns,
                        rows, title="Time per frame per model (paper Table 1)", notes=notes)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description="S(wi)SS demo scene: the paper's figures and Table 1")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "demo"))
    ap.add_argument("--size", type=int, default=192, help="render resolution in pixels (square)")
    ap.add_argument("--samples", type=int, default=32, help="Cycles samples per pixel")
    ap.add_argument("--prepass-samples", type=int, default=8, help="Cycles samples of the irradiance bake")
    ap.add_argument("--max-samples", type=int, default=None, help="cap on surface samples per object")
    ap.add_argument("--no-prepass", action="store_true",
                    help="only the live preview (beauty.png = beauty_preview.png), no figures")
    ap.add_argument("--orbit-frames", type=int, default=8,
                    help="frames of the orbiting-light contact strip orbit_strip.png (0: none)")
    ap.add_argument("--docs", action="store_true", help="also copy the PNG figures into docs/figures/demo/")
    args = ap.parse_args(argv)
    if args.size < 8 or args.samples < 1 or args.prepass_samples < 1:
        ap.error("--size must be >= 8, --samples and --prepass-samples >= 1")
    if args.orbit_frames < 0 or args.orbit_frames == 1:
        ap.error("--orbit-frames must be 0 (no strip) or >= 2")
    if args.max_samples is not None and args.max_samples < 100:
        ap.error("--max-samples must be >= 100")
    args.out = os.path.abspath(args.out)
    os.makedirs(args.out, exist_ok=True)
    started = time.perf_counter()
    steps = {}

    t = time.perf_counter()
    plot_profiles(args.out)
    steps["profiles chart"] = time.perf_counter() - t

    import bpy
    import importlib
    enabled = enable_extension(bpy)
    load = lambda name: importlib.import_module(enabled.package + "." + name)  # noqa: E731
    api, exr = load("swiss_sss_addon.api"), load("core.exr")
    demo = Demo(bpy, api, load("swiss_sss_addon.prepass"), load("swiss_sss_addon.batch"),
                load("core.regrade"), exr, args)
    try:
        scene, head = build_scene(bpy, args.size, args.samples)
        material = api.setup_material(head, preset="skin")
        print("rendering (config, then seconds per step):")
        demo.render("preview", scene, material, "skin", DEMO_SKIN, prepass=False, live_preview=True)
        if not args.no_prepass:
            for name, preset, changes, radius_factor in configurations():
                demo.render(name, scene, material, preset, changes, radius_factor)
                if name == "skin":          # the demo file: the skin material as in beauty.png, with its prepass
                    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(args.out, "demo.blend"), compress=True,
                                                copy=True)
        main_config = "preview" if args.no_prepass else "skin"
        exposure = figures.exposure_for(demo.image(main_config))
        figures.save_png(os.path.join(args.out, "beauty_preview.png"), demo.image("preview"), exposure)
        figures.save_png(os.path.join(args.out, "beauty.png"), demo.image(main_config), exposure)
        files = demo.results[main_config]["files"]
        shutil.copy(files["passes"], os.path.join(args.out, "passes.exr"))
        if os.path.isfile(files.get("components", "")):
            shutil.copy(files["components"], os.path.join(args.out, "components.exr"))
        written = ["beauty.png", "beauty_preview.png", "profiles_skin.png"]
        check = rows = None
        if not args.no_prepass:
            t = time.perf_counter()
            written += make_figures(demo, args.out, exposure)
            check = make_regrade(demo, args.out, exposure)
            written.append("fig01_regrade.png")
            rows = make_table(demo, args.out)
            steps["figures"] = time.perf_counter() - t
            if args.orbit_frames:
                t = time.perf_counter()
                written.append(make_orbit(demo, scene, material, args.out, args.orbit_frames))
                steps["orbit strip"] = time.perf_counter() - t
        else:
            bpy.ops.wm.save_as_mainfile(filepath=os.path.join(args.out, "demo.blend"), compress=True, copy=True)
        steps["total"] = time.perf_counter() - started
        write_summary(demo, args, steps, check, rows)
        if args.docs:
            docs = os.path.join(ROOT, "docs", "figures", "demo")
            copied = figures.copy_figures(args.out, docs, written + ["table1_timings.md"])
            print("copied {} figures to {}".format(len(copied), docs))
        print("demo written to {} in {:.0f} s".format(args.out, steps["total"]))
    finally:
        _extension.disable(bpy, enabled)
    return 0


def write_summary(demo, args, steps, check, rows):
    bpy = demo.bpy
    with open(os.path.join(args.out, "summary.md"), "w") as f:
        f.write("# S(wi)SS demo\n\n")
        f.write("Blender {}, {}x{} px, {} samples, Cycles CPU; prepass bake {} samples{}.\n\n".format(
            bpy.app.version_string, args.size, args.size, args.samples, args.prepass_samples,
            " (skipped: --no-prepass)" if args.no_prepass else ""))
        f.write("| configuration | profile tables [s] | prepass [s] | render [s] |\n|---|---|---|---|\n")
        for name, t in demo.timings.items():
            f.write("| {} | {:.3f} | {:.2f} | {:.2f} |\n".format(name, t["profiles_s"], t["prepass_s"], t["render_s"]))
        f.write("\n| step | seconds |\n|---|---|\n")
        for k, v in steps.items():
            f.write("| {} | {:.2f} |\n".format(k, v))
        if check is not None:
            f.write("\nRecombined components at unit weights against Combined: max |Image − Combined| = {:.3g} "
                    "(Combined peaks at {:.3g}).\n".format(*check))
        luts = [img for img in bpy.data.images if img.name.startswith("SwissSSS LUT")]
        f.write("\n| lookup texture | size | properties |\n|---|---|---|\n")
        for img in luts:
            props = {k: img[k] for k in img.keys() if isinstance(img[k], (int, float, str))}
            f.write("| {} | {}x{} | {} |\n".format(img.name, img.size[0], img.size[1], json.dumps(props)[:200]))
        for name, report in demo.prepass_reports.items():
            f.write("\nbake_prepass report ({}): {}\n".format(name, json.dumps(report, default=str)[:1500]))


if __name__ == "__main__":
    sys.exit(main())
