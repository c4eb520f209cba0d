#!/usr/bin/env python3
"""Speed of the whole illumination-map prepass on the demo scene (tools/demo.py builds it), and its
speed against accuracy.

Phases per run: sampling (temporary mesh from the evaluated object, refinement, areas, front/back),
the Cycles bake of the irradiance, the gather (energy cap + outputs) and writing the results (with
the OpenEXR cache). Prints a table and one JSON line (the last line of the output).

--thin-parts off,on,slab,auto runs the prepass with each Thin Parts option in turn within every repeat
(the ratios between options come from neighbouring runs of one machine) and prints the median per
option and its ratio to the first; --render-samples SPP renders the frame after each prepass (Cycles
F12 at that many samples per pixel, nothing written) so that the figure is the time per frame,
prepass + render. --see-through off,on does the same with the material's See-Through (each with
every --thin-parts option). A prepass keeps what it computed from the geometry and the tables alone
(core.prepass_gather.GatherCache), so a repeat of a static head reuses it, as a static object's next
frame does; --deform swells the head by another amount before every prepass (a shape key), so that
each computes everything again, as a deforming character's frames do.

--chart (or --docs) runs the speed/accuracy sweep instead: the prepass with Manual density (set so
high that the sample budget decides) at several sample budgets (--budgets: 8000 / 32000 / 128000
give 0 / 1 / 2 edge-halving refinements of the evaluated head, 8k / 32k / 127k samples) and Cycles
bake samples (--bake-samples), plus the demo's own setting (Auto density, 16 bake samples), against
a dense reference run (--ref-budget 520000: 3 refinements, 504k samples; --ref-samples 16: the
bake costs in proportion to samples x bake samples, 504k x 64 took 5 minutes on 2 cores). The
query points (the evaluated head's vertices) are the same in every run, so
    error = relative RMS = sqrt( sum (V - V_ref)^2 / sum V_ref^2 )
over every query point, component and channel of the prepass results (what the node group
renders, before its weights), per component in the CSV. It contains both the discretisation error
of the sample lattice and the noise of the irradiance bake; "bias" is the relative error of the
mean (sum V / sum V_ref - 1), which noise hardly moves. The reference has its own (smaller)
error: the figures are differences from the dense run, not absolute errors.
Writes out/bench/prepass.csv and out/bench/prepass.png (--docs also copies the PNG to
docs/figures/prepass_speed_accuracy.png).

Usage: python tools/bench_prepass.py [--samples N] [--method auto|tree|brute] [--max-samples N]
                                     [--density SAMPLES_PER_MFP] [--repeat K] [--thin-parts off,on,slab,auto]
                                     [--render-samples SPP] [--deform]
                                     [--oblique-light on|off] [--see-through off,on]
       python tools/bench_prepass.py --chart|--docs [--budgets 8000,32000,128000]
                                     [--bake-samples 4,16] [--ref-budget 520000] [--ref-samples 16]
"""
import argparse
import csv
import importlib
import json
import os
import shutil
import sys
import tempfile
import time

if __name__ == "__main__":  # started as written (tools/bench_prepass.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="swiss_bench_user_"))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import demo  # noqa: E402  (build_scene, enable_extension)

SWEEP_DENSITY = 1000.0      # Manual samples per mean free path: finer than any budget reaches


def _mean_attribute(obj, name):
    import numpy as np
    data = obj.data.color_attributes[name].data
    values = np.empty(len(data) * 4, np.float32)
    data.foreach_get("color", values)
    return values.reshape(-1, 4)[:, :3].mean(axis=0)


def _attribute(mesh, name):
    import numpy as np
    data = mesh.color_attributes[name].data
    values = np.empty(len(data) * 4, np.float32)
    data.foreach_get("color", values)
    return values.reshape(-1, 4)[:, :3].astype(np.float64)


def _results(obj, transfer, components):
    """The prepass results at the query points: the carrier's (one value per evaluated vertex) when
    the route was the geometry nodes transfer, else the object's own point attributes."""
    carrier = transfer.carrier_for(obj, create=False)
    mesh = carrier.data if carrier is not None and obj.modifiers.get(transfer.MODIFIER_NAME) else obj.data
    return {c: _attribute(mesh, c) for c in components}


def _setup(args):
    import bpy
    enabled = demo.enable_extension(bpy)
    module = enabled.package
    api = importlib.import_module(module + ".swiss_sss_addon.api")
    prepass = importlib.import_module(module + ".swiss_sss_addon.prepass")
    transfer = importlib.import_module(module + ".swiss_sss_addon.prepass_transfer")
    profiles = importlib.import_module(module + ".profiles")
    return bpy, enabled, api, prepass, transfer, profiles


def _row(run, wall, report, head):
    info = report["objects"][head.name]
    return {"run": run, "wall_s": wall, "sample_s": info["sample_s"], "bake_s": info["bake_s"],
            "gather_s": info["gather_s"], "energy_s": info.get("energy_s", 0.0), "commit_s": report["commit_s"],
            "samples": info["samples"], "queries": info["queries"], "refinements": info["refinements"],
            "spacing": info["spacing"], "mfp_min": info["mfp_min"], "footprint": info["footprint"],
            "components": info["components"], "back_fraction": info["back_fraction"],
            "entering": info["entering"], "thin_samples": info.get("thin_samples"),
            "thin_fraction": info.get("thin_fraction"),
            # the gather's parts (absent when not run): the energy cap's kernel weights, Thin Parts'
            # normal weights, Slab Shapes' weights, the thin samples' own gathers; Thin Parts' rays
            **{key: info[key] for key in ("energy_weights_s", "normal_weights_s", "shape_weights_s",
                                          "thin_gather_s", "thickness_s") if key in info}}


def _render_seconds(bpy, scene, samples):
    """One Cycles F12 render of the scene at ``samples`` per pixel, nothing written: its wall time."""
    scene.cycles.samples = samples
    start = time.perf_counter()
    bpy.ops.render.render(write_still=False)
    return time.perf_counter() - start


def _median(values):
    values = sorted(values)
    middle = len(values) // 2
    return values[middle] if len(values) % 2 else 0.5 * (values[middle - 1] + values[middle])


def _label(thin, see):
    """The row's option: the Thin Parts option (or "preset"), with " see-through on/off" when set."""
    return (thin or "preset") + ("" if see is None else " see-through " + see)


def single(args):
    bpy, enabled, api, prepass, transfer, profiles = _setup(args)
    rows = []
    thin_list = args.thin_parts.split(",") if args.thin_parts else [None]
    see_list = args.see_through.split(",") if args.see_through else [None]
    # each Thin Parts option with each See-Through setting: "auto", "auto see-through on", ...
    options_list = [(t, v) for t in thin_list for v in see_list]
    try:
        scene, head = demo.build_scene(bpy, args.size, 4)
        material = api.setup_material(head, preset="skin")
        if args.density:
            api.configure(material, {"illumination_source": "MANUAL", "illumination_density": args.density})
        if args.oblique_light:
            api.configure(material, {"oblique_light": args.oblique_light == "on"})
        options = {"samples": args.samples, "method": args.method, "albedo": args.albedo,
                   "cache_dir": tempfile.mkdtemp(prefix="swiss_bench_")}
        if args.max_samples:
            options["max_samples"] = args.max_samples
        api.bake_profiles(material)
        # --deform: each prepass sees the head swollen by another amount (a deforming character's
        # frames: nothing computed from the geometry alone carries over from the previous prepass)
        swell = demo.swell_key(head) if args.deform else None
        # The options one after the other within each repeat: the ratios between them come from runs
        # minutes apart on the same machine, not from runs at different times of a noisy one.
        for run in range(args.repeat):
            for option, see in options_list:
                if option is not None:      # a prepass setting: the profile tables stay as baked
                    # auto: Auto Thin Parts (per object, at most Slab Shapes); the others set by hand
                    api.configure(material, {"thin_parts": option != "off", "slab_shapes": option in ("slab", "auto"),
                                             "thin_auto": option == "auto"})
                if see is not None:
                    api.configure(material, {"see_through": see == "on"})
                if swell is not None:
                    swell.value = (len(rows) + 1) / (args.repeat * len(options_list) + 1)
                start = time.perf_counter()
                report = prepass.bake_prepass(objects=[head], **options)
                wall = time.perf_counter() - start
                row = _row(run, wall, report, head)
                row["thin_parts"] = _label(option, see)
                row["mean_result"] = {c: [float(v) for v in _mean_attribute(head, c)] for c in row["components"]}
                if args.render_samples:
                    row["render_s"] = _render_seconds(bpy, scene, args.render_samples)
                    row["frame_s"] = wall + row["render_s"]
                rows.append(row)
    finally:
        demo.disable_extension(bpy, enabled)
    print("\nS(wi)SS prepass on the demo scene (Blender {}, {} bake samples, gather {}, numba {}, {} px{})".format(
        bpy.app.version_string, args.samples, args.method, profiles.HAVE_NUMBA, args.size,
        ", render {} spp".format(args.render_samples) if args.render_samples else ""))
    render = bool(args.render_samples)
    print("| run | thin parts | samples | queries | sampling s | bake s | gather s (of it energy cap) | write s | "
          "prepass s |" + (" render s | frame s |" if render else ""))
    print("|---|---|---|---|---|---|---|---|---|" + ("---|---|" if render else ""))
    for r in rows:
        print("| {run} | {thin_parts} | {samples} | {queries} | {sample_s:.2f} | {bake_s:.2f} | {gather_s:.2f} ({energy_s:.2f}) | "
              "{commit_s:.2f} | {wall_s:.2f} |".format(**r) +
              (" {render_s:.2f} | {frame_s:.2f} |".format(**r) if render else ""))
    if len(options_list) > 1:
        key = "frame_s" if render else "wall_s"
        base = _label(*options_list[0])
        labels = [_label(*o) for o in options_list]
        medians = {o: _median([r[key] for r in rows if r["thin_parts"] == o]) for o in labels}
        print("\nmedian {} per option (ratio to {}): {}".format(
            "time per frame (prepass + render)" if render else "prepass time", base,
            ", ".join("{} {:.2f} s ({:.2f}x)".format(o, medians[o], medians[o] / medians[base]) for o in labels)))
    summary = {}
    for option in (_label(*o) for o in options_list):
        mine = [r for r in rows if r["thin_parts"] == option]
        best = dict(min(mine, key=lambda r: r["wall_s"]))
        best["prepass_median_s"] = _median([r["wall_s"] for r in mine])
        if render:
            best["render_median_s"] = _median([r["render_s"] for r in mine])
            best["frame_median_s"] = _median([r["frame_s"] for r in mine])
        summary[option] = best
    line = {"bench": "prepass", "blender": bpy.app.version_string, "bake_samples": args.samples,
            "method": args.method, "numba": bool(profiles.HAVE_NUMBA), "render_samples": args.render_samples}
    if len(summary) == 1:
        line.update(next(iter(summary.values())))
    else:
        line["options"] = summary
    print(json.dumps(line))
    return 0


def _errors(values, reference):
    import numpy as np
    num = sum(float(((values[c] - reference[c]) ** 2).sum()) for c in reference)
    den = sum(float((reference[c] ** 2).sum()) for c in reference)
    per = {c: float(np.sqrt(((values[c] - reference[c]) ** 2).sum() / max((reference[c] ** 2).sum(), 1e-300)))
           for c in reference}
    bias = sum(float(values[c].sum()) for c in reference) / max(sum(float(reference[c].sum()) for c in reference),
                                                                1e-300) - 1.0
    return float(np.sqrt(num / max(den, 1e-300))), per, float(bias)


def sweep(args):
    """Prepass time against the error of its results relative to a dense reference run."""
    bpy, enabled, api, prepass, transfer, profiles = _setup(args)
    budgets = [int(b) for b in args.budgets.split(",")]
    bake_samples = [int(s) for s in args.bake_samples.split(",")]
    runs = []                 # (label, mode, budget or None, bake samples)
    for s in bake_samples:
        for b in budgets:
            runs.append(("budget", "MANUAL", b, s))
    runs.append(("demo default", "AUTO", None, 16))
    rows = []
    t_all = time.perf_counter()
    try:
        scene, head = demo.build_scene(bpy, args.size, 4)
        material = api.setup_material(head, preset="skin")
        api.bake_profiles(material)
        cache = tempfile.mkdtemp(prefix="swiss_bench_")

        def run(mode, budget, samples):
            api.configure(material, {"illumination_source": mode, "illumination_density": SWEEP_DENSITY}
                          if mode == "MANUAL" else {"illumination_source": mode})
            options = {"samples": samples, "method": args.method, "albedo": args.albedo, "cache_dir": cache,
                       "write_cache_files": False}
            if budget:
                options["max_samples"] = budget
            best = None
            for _ in range(args.repeat):
                start = time.perf_counter()
                report = prepass.bake_prepass(objects=[head], **options)
                wall = time.perf_counter() - start
                row = _row(0, wall, report, head)
                if best is None or wall < best["wall_s"]:
                    best = row
            return best, _results(head, transfer, best["components"])

        print("warm-up run (not recorded) ...", flush=True)
        run("MANUAL", budgets[0], bake_samples[0])
        print("reference run: budget {}, {} bake samples ...".format(args.ref_budget, args.ref_samples), flush=True)
        ref_row, reference = run("MANUAL", args.ref_budget, args.ref_samples)
        for label, mode, budget, samples in runs:
            print("run: {} {} {} bake samples ...".format(label, budget or "", samples), flush=True)
            row, values = run(mode, budget, samples)
            err, per, bias = _errors(values, reference)
            row.update({"label": label, "mode": mode, "budget": budget or "", "bake_samples": samples,
                        "rel_rms": err, "bias": bias, **{"rel_rms_" + c: e for c, e in per.items()}})
            rows.append(row)
        ref_row.update({"label": "reference", "mode": "MANUAL", "budget": args.ref_budget,
                        "bake_samples": args.ref_samples, "rel_rms": 0.0, "bias": 0.0})
        rows.append(ref_row)
    finally:
        demo.disable_extension(bpy, enabled)
    total = time.perf_counter() - t_all
    load = os.getloadavg()[0]
    print("\nS(wi)SS prepass speed against accuracy on the demo scene (Blender {}, {} px, gather {}, numba {}; "
          "{} cores, load average {:.2f}; sweep {:.0f} s)".format(bpy.app.version_string, args.size, args.method,
                                                               profiles.HAVE_NUMBA, os.cpu_count(), load, total))
    print("reference: {} samples ({} refinements), {} bake samples, {:.1f} s".format(
        ref_row["samples"], ref_row["refinements"], ref_row["bake_samples"], ref_row["wall_s"]))
    comps = rows[0]["components"]
    print("| setting | bake samples | samples | refinements | sampling s | bake s | gather s | total s | "
          "rel. RMS | bias | worst component |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if r["label"] == "reference":
            continue
        worst = max(comps, key=lambda c: r["rel_rms_" + c])
        setting = "budget {}".format(r["budget"]) if r["label"] == "budget" else r["label"] + " (Auto)"
        print("| {} | {} | {} | {} | {:.2f} | {:.2f} | {:.2f} | {:.2f} | {:.2f} % | {:+.2f} % | {} {:.2f} % |".format(
            setting, r["bake_samples"], r["samples"], r["refinements"], r["sample_s"], r["bake_s"], r["gather_s"],
            r["wall_s"], 100 * r["rel_rms"], 100 * r["bias"], worst, 100 * r["rel_rms_" + worst]))
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "prepass.csv")
    fields = ["label", "mode", "budget", "bake_samples", "samples", "refinements", "queries", "wall_s", "sample_s",
              "bake_s", "gather_s", "energy_s", "commit_s", "rel_rms", "bias"] + ["rel_rms_" + c for c in comps]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in fields})
    png = chart(rows, ref_row, args.out, bpy.app.version_string, load)
    print("csv:   " + path)
    print("chart: " + png)
    if args.docs:
        dst = os.path.join(ROOT, "docs", "figures", "prepass_speed_accuracy.png")
        shutil.copy(png, dst)
        print("docs:  " + dst)
    print(json.dumps({"bench": "prepass_sweep", "blender": bpy.app.version_string, "load_average": load,
                      "cores": os.cpu_count(), "sweep_s": total,
                      "reference": {k: ref_row[k] for k in ("samples", "refinements", "bake_samples", "wall_s")},
                      "rows": [{k: r.get(k) for k in fields} for r in rows if r["label"] != "reference"]}))
    return 0


def chart(rows, ref_row, out_dir, version, load):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    budget_rows = [r for r in rows if r["label"] == "budget"]
    for s in sorted({r["bake_samples"] for r in budget_rows}):
        sr = sorted((r for r in budget_rows if r["bake_samples"] == s), key=lambda r: r["samples"])
        x = [r["wall_s"] for r in sr]
        y = [100 * r["rel_rms"] for r in sr]
        ax[0].plot(x, y, "o-", label="{} bake samples".format(s))
        for r, xi, yi in zip(sr, x, y):
            ax[0].annotate("{:.0f}k".format(r["samples"] / 1000), (xi, yi), fontsize=7, xytext=(3, 3),
                           textcoords="offset points")
    for r in rows:
        if r["label"] == "demo default":
            ax[0].plot([r["wall_s"]], [100 * r["rel_rms"]], "k*", ms=11,
                       label="demo default (Auto, 16 bake samples, {:.0f}k)".format(r["samples"] / 1000))
    ax[0].set_xscale("log")
    ax[0].set_yscale("log")
    for axis in (ax[0].xaxis, ax[0].yaxis):
        axis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
        axis.set_minor_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    ax[0].set_xlabel("prepass wall time (s)")
    ax[0].set_ylabel("relative RMS error of the results (%)")
    ax[0].set_title("against {:.0f}k samples, {} bake samples ({:.0f} s)".format(
        ref_row["samples"] / 1000, ref_row["bake_samples"], ref_row["wall_s"]), fontsize=10)
    ax[0].legend(fontsize=7)
    ax[0].grid(True, which="both", lw=0.3, alpha=0.5)
    shown = budget_rows + [ref_row]
    labels = ["{:.0f}k/{}".format(r["samples"] / 1000, r["bake_samples"]) for r in shown]
    bottom = [0.0] * len(shown)
    for key, name in (("sample_s", "sampling"), ("bake_s", "Cycles bake"), ("gather_s", "gather"),
                      ("commit_s", "write"), (None, "other (set-up, restoring the scene)")):
        if key is None:
            h = [max(0.0, 100 - b) for b in bottom]
        else:
            h = [100 * r[key] / r["wall_s"] for r in shown]
        ax[1].bar(range(len(shown)), h, bottom=bottom, label=name)
        bottom = [b + v for b, v in zip(bottom, h)]
    for i, r in enumerate(shown):
        ax[1].annotate("{:.1f} s".format(r["wall_s"]), (i, 100), ha="center", fontsize=7, xytext=(0, 2),
                       textcoords="offset points")
    ax[1].set_xticks(range(len(shown)))
    ax[1].set_xticklabels(labels, rotation=45, fontsize=7)
    ax[1].set_xlabel("samples / bake samples (last: the reference)")
    ax[1].set_ylabel("share of the prepass wall time (%)")
    ax[1].set_ylim(0, 132)
    ax[1].set_yticks(range(0, 101, 20))
    ax[1].set_title("where the time goes (labels: total)", fontsize=10)
    ax[1].legend(fontsize=7, loc="upper center", ncol=3)
    fig.suptitle("S(wi)SS prepass on the demo head (skin preset; Blender {}, load average {:.1f})".format(version, load),
                 fontsize=10)
    fig.tight_layout()
    path = os.path.join(out_dir, "prepass.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=16, help="Cycles samples of the irradiance bake")
    ap.add_argument("--method", default="auto", help="gather method (profiles.gather)")
    ap.add_argument("--max-samples", type=int, default=None, help="sample budget per object")
    ap.add_argument("--density", type=float, default=None,
                    help="manual density (samples per mean free path); default Auto")
    ap.add_argument("--size", type=int, default=192, help="render resolution (sets the pixel footprint)")
    ap.add_argument("--repeat", type=int, default=1, help="runs per setting (the fastest counts)")
    ap.add_argument("--oblique-light", choices=("on", "off"), default=None,
                    help="the material's Oblique Light setting (default: the preset's)")
    ap.add_argument("--thin-parts", default=None,
                    help="the material's Thin Parts setting, or several comma-separated, run one after the "
                         "other in each repeat: off, on, slab (on, with Slab Shapes), auto (Auto Thin Parts); "
                         "default: the preset's")
    ap.add_argument("--see-through", default=None,
                    help="See-Through settings to run in turn within every repeat (off, on, or off,on), "
                         "with each --thin-parts option")
    ap.add_argument("--deform", action="store_true",
                    help="a shape key swells the head by another amount before every prepass (a deforming "
                         "object: the prepass keeps nothing of the previous one's geometry work)")
    ap.add_argument("--render-samples", type=int, default=None,
                    help="after each prepass, render the frame (F12, nothing written) at this many samples "
                         "per pixel and report the time per frame (prepass + render)")
    ap.add_argument("--albedo", default="material", choices=("material", "white"),
                    help="colour of the stand-in Lambert during the irradiance bake")
    ap.add_argument("--chart", action="store_true", help="speed/accuracy sweep: out/bench/prepass.{csv,png}")
    ap.add_argument("--docs", action="store_true", help="--chart and copy the PNG into docs/figures/")
    ap.add_argument("--budgets", default="8000,32000,128000", help="sweep: sample budgets (max_samples)")
    ap.add_argument("--bake-samples", default="4,16", help="sweep: Cycles bake samples")
    ap.add_argument("--ref-budget", type=int, default=520000, help="sweep: the reference's sample budget")
    ap.add_argument("--ref-samples", type=int, default=16, help="sweep: the reference's bake samples")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "bench"))
    args = ap.parse_args(argv)
    if args.thin_parts and not set(args.thin_parts.split(",")) <= {"off", "on", "slab", "auto"}:
        ap.error("--thin-parts: a comma-separated list of off, on, slab, auto (got {!r})".format(args.thin_parts))
    if args.see_through and not set(args.see_through.split(",")) <= {"off", "on"}:
        ap.error("--see-through: off, on or off,on (got {!r})".format(args.see_through))
    if args.render_samples is not None and args.render_samples < 1:
        ap.error("--render-samples must be >= 1")
    if args.chart or args.docs:
        return sweep(args)
    return single(args)


if __name__ == "__main__":
    sys.exit(main())
