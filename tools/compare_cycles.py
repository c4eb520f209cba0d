#!/usr/bin/env python3
"""S(wi)SS against Cycles' own subsurface scattering on the demo scene, at equal render time.

Three methods on the demo head (tools/demo.py: subdivided Suzanne 0.2 m, key + rim light, Cycles
CPU) with the "skin" preset of S(wi)SS:

  swiss        the S(wi)SS material: illumination-map prepass, then the render (live preview off);
  random_walk  Principled BSDF, Subsurface Method Random Walk;
  burley       Principled BSDF, Subsurface Method Christensen-Burley;

the Principled materials matched to the preset (per S(wi)SS layer one Principled BSDF with the
layer's scatter colour as Base Color and its mean free path as Radius, in each method's radius
convention; the layers mixed by their weights; both specular layers matched, see docs/comparison.md).

For each method: a long reference render (its own converged image; S(wi)SS's with a high prepass
sample count too), two short renders that give the time per sample, and an equal-time render whose
sample count fills a common time budget. Noise = RMSE of the linear radiance (OpenEXR read back)
against the method's own reference, over the pixels the head covers. Writes into --out:
comparison.csv (one row per render), comparison.md (the table), compare_side_by_side.png and
compare_noise_vs_time.png; --docs copies the figures to docs/figures/compare/.
Usage: python tools/compare_cycles.py [--size PX] [--ref-samples N] [--budget S] [--out DIR] [--docs]
"""
import argparse
import csv
import importlib
import math
import os
import shutil
import sys
import tempfile
import time

if __name__ == "__main__":  # started as written (tools/compare_cycles.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="swiss_compare_user_"))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import numpy as np  # noqa: E402

import demo  # noqa: E402  (build_scene, enable_extension)

METHODS = ("swiss", "random_walk", "burley")
LABELS = {"swiss": "S(wi)SS", "random_walk": "Random Walk", "burley": "Christensen–Burley"}
REFERENCE_SEED = 7919        # references use another seed than the short renders: no shared samples
TEST_SEED = 1                # the demo's seed
CSV_FIELDS = ("method", "kind", "samples", "prepass_samples", "render_s", "prepass_s", "total_s",
              "rmse", "rel_rmse", "mean", "exr")


# -- the matched Principled material ---------------------------------------------------------------

def burley_shape_factor(albedo):
    """Burley 2015 eq. 6 (diffuse surface transmission): s(A) = 1.9 − A + 3.5 (A − 0.8)²."""
    a = np.asarray(albedo, float)
    return 1.9 - a + 3.5 * (a - 0.8) ** 2


def principled_layers(settings, method, rw_radius_per_mfp):
    """Per enabled S(wi)SS layer: (name, base colour, Radius input, mix weight), scene units.

    Radius conventions (docs/comparison.md §2, Cycles kernel/closure/bssrdf.h):
      Random Walk: Radius × Scale = mfp × rw_radius_per_mfp (4π up to Blender 5.2, 1 on 5.3);
      Christensen-Burley: Cycles uses d = Radius × Scale / (4π) as the profile's d on every
      version, and Burley's mean-free-path parameterisation is d = ℓ / s(A), so Radius = 4π ℓ / s(A).
    Weights: the layers' weights normalised to sum 1 (a mix, not a sum)."""
    layers = []
    for key in ("sss1", "sss2", "sss3"):
        layer = settings[key]
        if not layer["enabled"] or layer["weight"] <= 0.0:
            continue
        if layer["input_mode"] != "ARTIST":
            raise ValueError("{}: only artist input (scatter colour + radius) is matched".format(key))
        color = np.array(layer["scatter_color"], float)
        mfp = np.array(layer["scatter_radius"], float) * float(layer["radius_scale"])
        if method == "random_walk":
            radius = mfp * rw_radius_per_mfp
        elif method == "burley":
            radius = 4.0 * math.pi * mfp / burley_shape_factor(color)
        else:
            raise ValueError("unknown Principled method {!r}".format(method))
        layers.append([key, tuple(color), tuple(float(r) for r in radius), float(layer["weight"])])
    total = sum(layer[3] for layer in layers)
    for layer in layers:
        layer[3] /= total
    return [tuple(layer) for layer in layers]


def build_principled(bpy, compat, api, settings, method):
    """A new material: one Principled BSDF per S(wi)SS layer, mixed by the normalised weights.

    Specular: S(wi)SS puts Specular 2 over the SSS and Specular 1 over that, each a GGX lobe mixed
    by Fresnel(IOR) × weight; the Principled's Coat (top) gets Specular 1 (weight, IOR, roughness)
    and its main specular Specular 2 (IOR; Specular IOR Level = weight / 2, so F0 × weight;
    roughness), both GGX."""
    material = bpy.data.materials.new("Compare " + LABELS[method])
    tree = compat.ensure_node_tree(material)
    tree.nodes.clear()
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    spec1, spec2 = settings["specular1"], settings["specular2"]
    rw_radius = compat.RANDOM_WALK_RADIUS_PER_MFP
    layers = principled_layers(settings, method, rw_radius)
    shaders = []
    for i, (key, color, radius, _weight) in enumerate(layers):
        node = tree.nodes.new("ShaderNodeBsdfPrincipled")
        node.name = node.label = "{} {}".format(LABELS[method], key)
        node.location = (-600, 400 - 450 * i)
        values = {
            "Base Color": tuple(color) + (1.0,), "Subsurface Weight": 1.0,
            "Subsurface Radius": radius, "Subsurface Scale": 1.0, "Subsurface Anisotropy": 0.0,
            "Metallic": 0.0, "IOR": float(spec2["ior"]),
            "Roughness": float(api.roughness_of(spec2["glossiness"])),
            "Specular IOR Level": 0.5 * float(spec2["weight"]), "Specular Tint": tuple(spec2["color"]) + (1.0,),
            "Coat Weight": float(spec1["weight"]), "Coat IOR": float(spec1["ior"]),
            "Coat Roughness": float(api.roughness_of(spec1["glossiness"])),
            "Coat Tint": tuple(spec1["color"]) + (1.0,)}
        for name, value in values.items():          # before the method: 4.5 hides Burley's anisotropy
            node.inputs[name].default_value = value
        node.subsurface_method = 'RANDOM_WALK' if method == "random_walk" else 'BURLEY'
        node.distribution = 'GGX'
        shaders.append((node.outputs[0], _weight))
    # Mix left to right: mix(prev, next, w_next / (w_prev_sum + w_next)), so the weights are exact.
    current, acc = shaders[0]
    for j, (socket, weight) in enumerate(shaders[1:]):
        mix = tree.nodes.new("ShaderNodeMixShader")
        mix.location = (-200, 300 - 300 * j)
        acc += weight
        compat.socket(mix.inputs, "Fac").default_value = weight / acc
        tree.links.new(current, mix.inputs[1])
        tree.links.new(socket, mix.inputs[2])
        current = mix.outputs[0]
    tree.links.new(current, output.inputs["Surface"])
    return material, layers


# -- rendering and measuring -------------------------------------------------------------------------

def set_material(head, material):
    if head.material_slots:
        head.material_slots[0].material = material
    else:
        head.data.materials.append(material)


def render(bpy, scene, path, samples, seed):
    """Render to a single-layer float EXR; returns the wall-clock seconds of the render call."""
    scene.cycles.samples = int(samples)
    scene.cycles.seed = int(seed)
    scene.render.filepath = path
    start = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    return time.perf_counter() - start


def read_rgba(exr, path):
    channels = exr.read_channels(path)
    names = {name.rpartition(".")[2]: name for name in channels}
    return np.stack([channels[names[c]] for c in "RGBA"], axis=-1).astype(np.float64)


def noise(image, reference, mask):
    """(RMSE, RMSE / mean) of the linear RGB over the masked pixels."""
    diff = (image[..., :3] - reference[..., :3])[mask]
    rmse = float(np.sqrt(np.mean(diff ** 2)))
    mean = float(np.mean(reference[..., :3][mask]))
    return rmse, rmse / mean if mean > 0 else float("nan")


def samples_for(budget, calibration):
    """Sample count whose render time fits the budget, from (samples, seconds) of two renders:
    t = overhead + N × per_sample (least squares through the points)."""
    n = np.array([c[0] for c in calibration], float)
    t = np.array([c[1] for c in calibration], float)
    per_sample, overhead = np.polyfit(n, t, 1)
    if not (per_sample > 0):                       # timer noise on a shared machine: proportional
        per_sample, overhead = float(np.sum(t) / np.sum(n)), 0.0
    count = int(round((budget - overhead) / per_sample))
    return max(1, count), float(per_sample), float(overhead)


# -- radius check: does the matched Radius give each method the wanted scatter width? -------------

def radius_check(bpy, compat, exr, out_dir, size=192, samples=64, mfp=0.02, albedos=(0.2, 0.5, 0.8)):
    """A narrow spot on a thick slab seen from above (as tests/blender/test_material_preview.py):
    the exitance's mean distance from the spot, Σ r E / Σ E, per method and albedo, against Burley's
    2.5 d with d = ℓ / s(A) (the mean of his profile); specular off, one Principled per render."""
    bpy.ops.wm.read_homefile(use_factory_startup=True)
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    width = 0.6
    bpy.ops.mesh.primitive_cube_add(size=2.0, location=(0.0, 0.0, -1.0))
    slab = bpy.context.active_object
    slab.scale = (50.0, 50.0, 1.0)
    bpy.ops.object.camera_add(location=(0.0, 0.0, 5.0))
    scene.camera = bpy.context.active_object
    scene.camera.data.type = 'ORTHO'
    scene.camera.data.ortho_scale = width
    bpy.ops.object.light_add(type='SPOT', location=(0.0, 0.0, 1.0))
    spot = bpy.context.active_object
    spot.data.spot_size, spot.data.spot_blend, spot.data.shadow_soft_size = 0.004, 0.0, 0.0
    spot.data.energy = 1000.0
    compat.ensure_node_tree(scene.world)
    background = next(n for n in scene.world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    background.inputs["Strength"].default_value = 0.0
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    scene.render.resolution_x = scene.render.resolution_y = size
    compat.set_single_exr(scene.render.image_settings)
    x = (np.arange(size) + 0.5) / size * width - width / 2
    radius_map = np.hypot(x[None, :], x[:, None])
    rows = []
    for albedo in albedos:
        settings = {"sss1": {"enabled": True, "weight": 1.0, "input_mode": "ARTIST",
                             "scatter_color": (albedo,) * 3, "scatter_radius": (1.0, 1.0, 1.0), "radius_scale": mfp},
                    "sss2": {"enabled": False}, "sss3": {"enabled": False},
                    "specular1": {"color": (1.0, 1.0, 1.0), "weight": 0.0, "glossiness": 0.5, "ior": 1.4},
                    "specular2": {"color": (1.0, 1.0, 1.0), "weight": 0.0, "glossiness": 0.5, "ior": 1.4}}
        expected = 2.5 * mfp / float(burley_shape_factor(albedo))
        for method in ("random_walk", "burley"):
            material, _ = build_principled(bpy, compat, _NoRoughness, settings, method)
            slab.data.materials.clear()
            slab.data.materials.append(material)
            path = os.path.join(out_dir, "radius_{}_{:.1f}.exr".format(method, albedo))
            render(bpy, scene, path, samples, TEST_SEED)
            exitance = read_rgba(exr, path)[..., :3].mean(axis=-1)
            measured = float((radius_map * exitance).sum() / exitance.sum())
            rows.append({"method": method, "albedo": albedo, "mfp": mfp, "expected": expected, "measured": measured})
    lines = ["| method | A | ℓ | Radius | mean distance 2.5 ℓ/s(A) | rendered | error |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        layer = principled_layers({"sss1": {"enabled": True, "weight": 1.0, "input_mode": "ARTIST",
                                            "scatter_color": (r["albedo"],) * 3, "scatter_radius": (1, 1, 1),
                                            "radius_scale": mfp},
                                   "sss2": {"enabled": False, "weight": 0}, "sss3": {"enabled": False, "weight": 0}},
                                  r["method"], compat.RANDOM_WALK_RADIUS_PER_MFP)[0]
        lines.append("| {} | {:.1f} | {:.3g} | {:.4g} | {:.4g} | {:.4g} | {:+.1%} |".format(
            LABELS[r["method"]], r["albedo"], mfp, layer[2][0], r["expected"], r["measured"],
            r["measured"] / r["expected"] - 1.0))
    text = "Radius check, Blender {}: {} px over {} m, {} spp, spot on a slab (scene units m)\n\n".format(
        bpy.app.version_string, size, width, samples) + "\n".join(lines)
    with open(os.path.join(out_dir, "radius_check.md"), "w") as f:
        f.write(text + "\n")
    return text


class _NoRoughness:
    """api stand-in for the radius check: its speculars have weight 0, any roughness will do."""
    @staticmethod
    def roughness_of(glossiness):
        return 0.5


# -- figures -----------------------------------------------------------------------------------------

def to_srgb(linear, exposure, background):
    """Premultiplied linear RGBA over the world colour, × exposure, clipped, sRGB transfer curve."""
    rgb = linear[..., :3] + (1.0 - linear[..., 3:4]) * np.asarray(background)[None, None, :]
    x = np.clip(rgb * exposure, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def plot_side_by_side(path, images, labels, exposure, background, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows, cols = len(images), len(images[0])
    fig, axes = plt.subplots(rows, cols, figsize=(3.3 * cols, 3.55 * rows), squeeze=False)
    for r in range(rows):
        for c in range(cols):
            ax = axes[r][c]
            ax.imshow(to_srgb(images[r][c], exposure, background), interpolation="nearest")
            ax.set_title(labels[r][c], fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_noise_vs_time(path, rows, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    colors = {"swiss": "C0", "random_walk": "C1", "burley": "C2"}
    for method in METHODS:
        pts = sorted((r["render_s"], r["rmse"], r["samples"], r["prepass_s"]) for r in rows
                     if r["method"] == method and r["kind"] in ("calibration", "equal_time"))
        if not pts:
            continue
        t = [p[0] for p in pts]
        e = [p[1] for p in pts]
        ax.loglog(t, e, "o-", color=colors[method], label=LABELS[method] + " (render)")
        floor = [r["rmse"] for r in rows if r["method"] == method and r["kind"] == "prepass_noise"]
        if floor:
            ax.axhline(floor[0], color=colors[method], lw=0.8, ls=":",
                       label=LABELS[method] + " prepass noise (its prepass at reference spp)")
        for p in pts:
            ax.annotate("{} spp".format(p[2]), (p[0], p[1]), fontsize=7, xytext=(3, 3), textcoords="offset points")
        if method == "swiss" and pts[0][3] > 0:
            ax.loglog([p[0] + p[3] for p in pts], e, "o--", color=colors[method], mfc="none",
                      label=LABELS[method] + " (render + prepass)")
    from matplotlib.ticker import NullFormatter
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("seconds (wall clock)")
    ax.set_ylabel("RMSE vs own reference (linear radiance)")
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- main --------------------------------------------------------------------------------------------

def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "compare"))
    ap.add_argument("--size", type=int, default=64, help="render resolution in pixels (square)")
    ap.add_argument("--ref-samples", type=int, default=4096, help="samples of each method's reference render")
    ap.add_argument("--budget", type=float, default=4.0, help="equal render-time budget in seconds")
    ap.add_argument("--prepass-samples", type=int, default=16,
                    help="Cycles samples of the S(wi)SS irradiance bake for the equal-time renders")
    ap.add_argument("--ref-prepass-samples", type=int, default=256,
                    help="Cycles samples of the S(wi)SS irradiance bake for its reference")
    ap.add_argument("--calibration", default=None,
                    help="two sample counts 'A,B' of the timing renders (default ref/256, ref/32)")
    ap.add_argument("--repeat", type=int, default=2,
                    help="renders of each calibration and equal-time image; the fastest time is kept")
    ap.add_argument("--radius-check", action="store_true",
                    help="only check the radius conventions: mean scatter distance of a spot on a slab")
    ap.add_argument("--docs", action="store_true", help="copy the figures to docs/figures/compare/")
    args = ap.parse_args(argv)
    if args.size < 8:
        ap.error("--size must be >= 8 (got {})".format(args.size))
    if args.ref_samples < 8:
        ap.error("--ref-samples must be >= 8 (got {})".format(args.ref_samples))
    if not (args.budget > 0 and math.isfinite(args.budget)):
        ap.error("--budget must be a positive number of seconds (got {})".format(args.budget))
    if args.repeat < 1:
        ap.error("--repeat must be >= 1 (got {})".format(args.repeat))
    if args.prepass_samples < 1 or args.ref_prepass_samples < 1:
        ap.error("--prepass-samples and --ref-prepass-samples must be >= 1")
    if args.calibration is None:
        low = max(1, args.ref_samples // 256)
        args.calibration = (low, max(4 * low, args.ref_samples // 32))
    else:
        try:
            args.calibration = tuple(int(v) for v in args.calibration.split(","))
        except ValueError:
            ap.error("--calibration must be two integers 'A,B' (got {!r})".format(args.calibration))
        if len(args.calibration) != 2 or not (1 <= args.calibration[0] < args.calibration[1]):
            ap.error("--calibration must be two sample counts 1 <= A < B (got {!r})".format(args.calibration))
    if args.calibration[1] * 4 > args.ref_samples:
        ap.error("--ref-samples must be at least 4x the larger --calibration count (got {} and {})".format(
            args.ref_samples, args.calibration[1]))
    return args


class Bench:
    """The head, its three materials and the renders; interleaves the methods so that the load of a
    shared machine hits them alike (calibration and equal-time renders repeated, fastest kept)."""

    def __init__(self, bpy, scene, head, exr, args, exr_dir, materials):
        self.bpy, self.scene, self.head, self.exr, self.args = bpy, scene, head, exr, args
        self.exr_dir, self.materials = exr_dir, materials
        self.current = None

    def use(self, method):
        """Assign the method's material; the prepass's transfer modifier only renders for S(wi)SS.
        One discarded 1-sample render after the change (the depsgraph re-evaluates once), so the
        timed renders all see a warm scene."""
        if self.current == method:
            return
        set_material(self.head, self.materials[method])
        for modifier in self.head.modifiers:
            if modifier.type == 'NODES' and modifier.name.startswith("S(wi)SS"):
                modifier.show_render = method == "swiss"
        self.current = method
        render(self.bpy, self.scene, os.path.join(self.exr_dir, "warmup.exr"), 1, TEST_SEED)

    def shoot(self, method, name, samples, seed=TEST_SEED, repeat=1):
        """(min seconds over `repeat` renders, image); same seed, so the same image each time."""
        self.use(method)
        path = os.path.join(self.exr_dir, "{}_{}.exr".format(method, name))
        seconds = min(render(self.bpy, self.scene, path, samples, seed) for _ in range(repeat))
        return seconds, read_rgba(self.exr, path), path


def measure(bench, args, run_prepass):
    """Every render of the comparison; rows for the CSV (images included)."""
    rows, refs = [], {}
    for method in ("random_walk", "burley", "swiss"):
        prepass_s = 0.0
        if method == "swiss":
            print("S(wi)SS: reference prepass {} bake samples ...".format(args.ref_prepass_samples), flush=True)
            prepass_s = run_prepass(args.ref_prepass_samples, REFERENCE_SEED)
            bench.current = None                               # new data: warm up again
        print("{}: reference {} spp ...".format(LABELS[method], args.ref_samples), flush=True)
        seconds, image, path = bench.shoot(method, "reference", args.ref_samples, REFERENCE_SEED)
        refs[method] = image
        rows.append({"method": method, "kind": "reference", "samples": args.ref_samples, "render_s": seconds,
                     "prepass_s": prepass_s, "prepass_samples": args.ref_prepass_samples if method == "swiss" else "",
                     "exr": path, "image": image})
    print("S(wi)SS: prepass {} bake samples ...".format(args.prepass_samples), flush=True)
    prepass_s = run_prepass(args.prepass_samples, TEST_SEED)
    bench.current = None
    seconds, image, path = bench.shoot("swiss", "prepass_noise", args.ref_samples)
    rows.append({"method": "swiss", "kind": "prepass_noise", "samples": args.ref_samples, "render_s": seconds,
                 "exr": path, "image": image})
    print("calibration renders {} spp ...".format(args.calibration), flush=True)
    timings = {m: {} for m in METHODS}
    images = {}
    for _ in range(args.repeat):
        for method in METHODS:
            for count in args.calibration:
                seconds, image, path = bench.shoot(method, "{}spp".format(count), count)
                timings[method][count] = min(seconds, timings[method].get(count, float("inf")))
                images[method, count] = (image, path)
    plans = []
    for method in METHODS:
        points = [(c, timings[method][c]) for c in args.calibration]
        for count, _ in points:
            rows.append({"method": method, "kind": "calibration", "samples": count,
                         "render_s": timings[method][count], "exr": images[method, count][1],
                         "image": images[method, count][0]})
        count, per_sample, overhead = samples_for(args.budget, points)
        plans.append((method, "equal_time", count, per_sample, overhead))
        if method == "swiss":
            # S(wi)SS with its prepass inside the same budget, when the prepass leaves room for it.
            left = args.budget - prepass_s
            if left > overhead + per_sample:
                plans.append((method, "equal_time_incl_prepass", max(1, int(round((left - overhead) / per_sample))),
                              per_sample, overhead))
        print("  {:12s} per sample {:.4f} s, overhead {:.3f} s -> {} spp for {:.2f} s".format(
            method, per_sample, overhead, count, args.budget), flush=True)
    print("equal-time renders ...", flush=True)
    results = {}
    for _ in range(args.repeat):
        for method, kind, count, per_sample, overhead in plans:
            seconds, image, path = bench.shoot(method, kind, count)
            best = results.get((method, kind))
            results[method, kind] = (min(seconds, best[0]) if best else seconds, image, path)
    for method, kind, count, per_sample, overhead in plans:
        seconds, image, path = results[method, kind]
        rows.append({"method": method, "kind": kind, "samples": count, "render_s": seconds, "exr": path,
                     "image": image, "per_sample_s": per_sample, "overhead_s": overhead})
    for row in rows:
        swiss = row["method"] == "swiss"
        row.setdefault("prepass_samples", args.prepass_samples if swiss else "")
        row.setdefault("prepass_s", prepass_s if swiss else 0.0)
        row["total_s"] = row["render_s"] + row["prepass_s"]
        mask = refs[row["method"]][..., 3] > 0.5
        row["mean"] = float(np.mean(row["image"][..., :3][mask]))
        row["rmse"], row["rel_rmse"] = ("", "") if row["kind"] == "reference" else noise(
            row["image"], refs[row["method"]], mask)
    order = {m: i for i, m in enumerate(("random_walk", "burley", "swiss"))}
    kinds = {k: i for i, k in enumerate(("reference", "prepass_noise", "calibration", "equal_time",
                                         "equal_time_incl_prepass"))}
    rows.sort(key=lambda r: (order[r["method"]], kinds[r["kind"]], r["samples"]))
    return rows


def reference_differences(references, mask):
    """Look differences between the references: relative mean and mean absolute difference."""
    out = []
    for a, b in (("swiss", "random_walk"), ("swiss", "burley"), ("random_walk", "burley")):
        ia, ib = references[a][..., :3][mask], references[b][..., :3][mask]
        out.append({"pair": "{} vs {}".format(LABELS[a], LABELS[b]),
                    "mean_ratio": float(ia.mean() / ib.mean() - 1.0),
                    "mean_abs": float(np.abs(ia - ib).mean() / ib.mean()),
                    "channel_ratio": [float(ia[:, c].mean() / ib[:, c].mean() - 1.0) for c in range(3)]})
    return out


def break_even(rows, ref_samples):
    """Seconds Random Walk / Burley would need for S(wi)SS's equal-time RMSE (prepass included when
    it fitted the budget), extrapolated from their equal-time render with RMSE ∝ 1/√N after
    removing their reference's share (RMSE² = σ²(1/N + 1/N_ref))."""
    swiss = {r["kind"]: r for r in rows if r["method"] == "swiss"}
    target = swiss.get("equal_time_incl_prepass", swiss.get("equal_time"))
    if target is None or not target["rmse"] > 0:
        return []
    out = []
    for method in ("random_walk", "burley"):
        eq = [r for r in rows if r["method"] == method and r["kind"] == "equal_time"]
        if not eq:
            continue
        r = eq[0]
        sigma2 = r["rmse"] ** 2 / (1.0 / r["samples"] + 1.0 / ref_samples)   # per-sample variance
        needed = sigma2 / target["rmse"] ** 2
        seconds = max(r["overhead_s"], 0.0) + r["per_sample_s"] * needed
        out.append("{} would need about {:,.0f} samples, {:.0f} s of rendering, for S(wi)SS's RMSE {:.3g} "
                   "({} spp + prepass: {:.2f} s in all) — extrapolated with RMSE ∝ 1/√N from its {} spp render.".format(
                       LABELS[method], needed, seconds, target["rmse"], target["samples"], target["total_s"], r["samples"]))
    return out


def write_outputs(args, rows, layers, diffs, info):
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "comparison.csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            values = {k: ("{:.6g}".format(v) if isinstance(v, float) else v) for k, v in row.items()}
            values["exr"] = os.path.relpath(row["exr"], args.out)
            writer.writerow(values)
    lines = ["# S(wi)SS vs Cycles subsurface scattering: equal render time", "",
             "Blender {blender}, {size}×{size} px, Cycles CPU ({threads} threads, adaptive sampling off), demo head, skin preset; "
             "budget {budget:.2f} s; references {ref} spp (seed {rseed}), S(wi)SS reference prepass {rpp} "
             "bake samples; equal-time prepass {pp} bake samples; noise over the {pixels} pixels the head "
             "covers. {machine}".format(**info), "",
             "| method | samples | render s | prepass s | render + prepass s | RMSE vs own reference | relative RMSE |",
             "|---|---|---|---|---|---|---|"]
    for row in rows:
        if row["kind"] not in ("equal_time", "equal_time_incl_prepass"):
            continue
        name = LABELS[row["method"]] + (" (prepass inside the budget)" if row["kind"] == "equal_time_incl_prepass" else "")
        lines.append("| {} | {} | {:.2f} | {} | {:.2f} | {:.4g} | {:.2%} |".format(
            name, row["samples"], row["render_s"],
            "{:.2f}".format(row["prepass_s"]) if row["method"] == "swiss" else "–",
            row["total_s"], row["rmse"], row["rel_rmse"]))
    lines += ["", "Every render (calibration renders give the time per sample):", "",
              "| method | kind | samples | render s | prepass s | RMSE | relative RMSE | mean radiance |",
              "|---|---|---|---|---|---|---|---|"]
    for row in rows:
        lines.append("| {} | {} | {} | {:.2f} | {} | {} | {} | {:.4g} |".format(
            LABELS[row["method"]], row["kind"], row["samples"], row["render_s"],
            "{:.2f}".format(row["prepass_s"]) if row["method"] == "swiss" else "–",
            "{:.4g}".format(row["rmse"]) if row["rmse"] != "" else "–",
            "{:.2%}".format(row["rel_rmse"]) if row["rel_rmse"] != "" else "–", row["mean"]))
    lines += ["", "Reference noise inflates each RMSE by at most √(1 + N/N_ref) (independent seeds, "
              "variance ∝ 1/N): " + ", ".join("{} ×{:.3f}".format(LABELS[r["method"]], math.sqrt(
                  1 + r["samples"] / args.ref_samples)) for r in rows if r["kind"] == "equal_time") + "."]
    for line in break_even(rows, args.ref_samples):
        lines += ["", line]
    lines += ["", "Look difference between the references (different models, not an error):", "",
              "| pair | mean radiance difference (R, G, B) | mean absolute difference / mean |", "|---|---|---|"]
    for d in diffs:
        lines.append("| {} | {:+.1%} ({}) | {:.1%} |".format(
            d["pair"], d["mean_ratio"], ", ".join("{:+.1%}".format(v) for v in d["channel_ratio"]), d["mean_abs"]))
    lines += ["", "Matched Principled layers (Radius in scene units = Radius × Subsurface Scale 1; mix weight):", "",
              "| method | layer | Base Color | Radius | mix weight |", "|---|---|---|---|---|"]
    for method, entries in layers.items():
        for key, color, radius, weight in entries:
            lines.append("| {} | {} | {} | {} | {:.3f} |".format(
                LABELS[method], key, ", ".join("{:.3g}".format(c) for c in color),
                ", ".join("{:.4g}".format(r) for r in radius), weight))
    with open(os.path.join(args.out, "comparison.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    return "\n".join(lines)


def main(argv=None):
    args = parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    exr_dir = os.path.join(args.out, "exr")
    os.makedirs(exr_dir, exist_ok=True)

    import bpy
    enabled = demo.enable_extension(bpy)
    module = enabled.package
    api = importlib.import_module(module + ".swiss_sss_addon.api")
    prepass = importlib.import_module(module + ".swiss_sss_addon.prepass")
    compat = importlib.import_module(module + ".swiss_sss_addon.compat")
    exr = importlib.import_module(module + ".core.exr")
    rows = []
    try:
        if args.radius_check:
            print(radius_check(bpy, compat, exr, args.out))
            return 0
        scene, head = demo.build_scene(bpy, args.size, 1)
        scene.render.film_transparent = True          # alpha = the head's coverage (metrics mask); the
        compat.set_single_exr(scene.render.image_settings)   # world still lights the scene
        # Fixed sample counts: with adaptive sampling (Cycles' default, kept by the demo) the count is
        # only a maximum and converged pixels stop early, so samples would not set the render time.
        scene.cycles.use_adaptive_sampling = False
        background = tuple(scene.world.node_tree.nodes["Background"].inputs[0].default_value[:3])
        swiss = api.setup_material(head, preset="skin")
        api.bake_profiles(swiss)
        settings = api.read_settings(swiss)
        swiss.swiss_sss.live_preview = False
        principled, layers = {}, {}
        for method in ("random_walk", "burley"):
            principled[method], layers[method] = build_principled(bpy, compat, api, settings, method)

        t0 = time.perf_counter()
        materials = dict(principled, swiss=swiss)
        bench = Bench(bpy, scene, head, exr, args, exr_dir, materials)

        def run_prepass(samples, seed):
            bench.use("swiss")
            scene.cycles.seed = seed
            start = time.perf_counter()
            prepass.bake_prepass(bpy.context, objects=[head], samples=samples)
            return time.perf_counter() - start

        rows = measure(bench, args, run_prepass)
        elapsed = time.perf_counter() - t0

        references = {r["method"]: r["image"] for r in rows if r["kind"] == "reference"}
        mask = references["swiss"][..., 3] > 0.5
        diffs = reference_differences(references, mask)
        info = {"blender": bpy.app.version_string, "size": args.size, "budget": args.budget,
                "ref": args.ref_samples, "rseed": REFERENCE_SEED, "rpp": args.ref_prepass_samples,
                "pp": args.prepass_samples, "pixels": int(mask.sum()),
                "threads": scene.render.threads,
                "machine": "Wall-clock times on this machine ({} CPUs visible, shared); measuring took {:.0f} s.".format(
                    os.cpu_count(), elapsed)}
        table = write_outputs(args, rows, layers, diffs, info)
        print("\n" + table)

        # Figures: equal-time renders (top) and references (bottom), one exposure for all.
        head_pixels = references["swiss"][..., :3][mask]
        exposure = 0.8 / max(float(np.percentile(head_pixels, 99.5)), 1e-6)
        eq = {r["method"]: r for r in rows if r["kind"] == "equal_time"}
        for r in rows:     # S(wi)SS: show the render whose prepass fitted in the budget, when there is one
            if r["kind"] == "equal_time_incl_prepass":
                eq["swiss"] = r
        ref_rows = {r["method"]: r for r in rows if r["kind"] == "reference"}
        images = [[eq[m]["image"] for m in METHODS], [ref_rows[m]["image"] for m in METHODS]]
        labels = [["{}: {} spp, {:.2f} s{}\nRMSE {:.3g} ({:.1%})".format(
            LABELS[m], eq[m]["samples"], eq[m]["render_s"],
            " (+ prepass {:.2f} s)".format(eq[m]["prepass_s"]) if m == "swiss" else "",
            eq[m]["rmse"], eq[m]["rel_rmse"]) for m in METHODS],
            ["{} reference: {} spp, {:.1f} s{}".format(
                LABELS[m], ref_rows[m]["samples"], ref_rows[m]["render_s"],
                "\n(+ prepass {} bake spp, {:.1f} s)".format(args.ref_prepass_samples, ref_rows[m]["prepass_s"])
                if m == "swiss" else "") for m in METHODS]]
        title = "Blender {}, {} px, equal time {:.2f} s{} (top) and references (bottom); sRGB, ×{:.2f}".format(
            bpy.app.version_string, args.size, args.budget,
            " (S(wi)SS: prepass + render)" if eq["swiss"]["kind"] == "equal_time_incl_prepass" else " of rendering",
            exposure)
        figures = [os.path.join(args.out, "compare_side_by_side.png"), os.path.join(args.out, "compare_noise_vs_time.png")]
        plot_side_by_side(figures[0], images, labels, exposure, background, title)
        plot_noise_vs_time(figures[1], rows, "Noise vs time, Blender {}, {} px (references {} spp)".format(
            bpy.app.version_string, args.size, args.ref_samples))
        if args.docs:
            target = os.path.join(ROOT, "docs", "figures", "compare")
            os.makedirs(target, exist_ok=True)
            for path in figures:
                shutil.copy(path, target)
        os.remove(os.path.join(exr_dir, "warmup.exr"))
        print("comparison written to", args.out)
    finally:
        demo.disable_extension(bpy, enabled)
    return 0


if __name__ == "__main__":
    sys.exit(main())
