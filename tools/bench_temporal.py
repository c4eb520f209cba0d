#!/usr/bin/env python3
"""Temporal stability of the prepass: how much its SSS changes from frame to frame that the light
does not explain (flicker), on three sequences of the demo head (tools/demo.py, skin preset).

  static   nothing moves: every frame's results must be bit-identical
  orbit    the key light orbits the head (a quarter turn over the sequence)
  deform   a shape key swells the head's surface along its normals (up to 2 mm) and back

Per frame the prepass runs twice: at the settings under test (--prepass-samples bake samples, Auto
density) and as a reference (--ref-samples, four times as many by default). Values V (tested) and
R (reference) are the SSS components per evaluated vertex of the head, as they render. Per frame
f >= 2 and component, relative to the RMS of R_f:
  change   = rms(V_f - V_f-1)                  what the sequence changes
  flicker  = rms((V_f - V_f-1) - (R_f - R_f-1)) the change the reference does not make
  error    = rms(V_f - R_f)                    the tested results against the reference
Render noise: the relative RMS difference per pixel of two renders of frame 1 with other seeds at
the demo's samples, / sqrt(2) (one render's noise), over the head's pixels. Target: flicker below
that noise; the static sequence bit-identical. The orbit frames are also written as a contact strip.

Writes out/bench/temporal.csv (per frame and component), temporal_summary.json,
temporal_orbit_strip.png (--docs copies the strip and a flicker chart into docs/figures/).
Usage: bench_temporal.py [--frames 24] [--size 96] [--samples 32] [--prepass-samples 16] [--ref-samples 64]
"""
import argparse
import csv
import importlib
import json
import math
import os
import shutil
import sys
import tempfile
import time

if __name__ == "__main__":  # started as written (tools/bench_temporal.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

import numpy as np  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="swiss_bench_user_"))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import demo  # noqa: E402  (build_scene, enable_extension, aim)
import demo_figures  # noqa: E402  (grid, exposure_for)

SEQUENCES = ("static", "orbit", "deform")


def animate(bpy, scene, head, kind, frames):
    """Keyframes for one sequence on a fresh demo scene."""
    if kind == "orbit":
        demo.orbit_key(bpy, frames)
    elif kind == "deform":
        swell = demo.swell_key(head)
        for frame in range(1, frames + 1):
            swell.value = 0.5 - 0.5 * math.cos(2.0 * math.pi * (frame - 1) / max(frames - 1, 1))
            swell.keyframe_insert("value", frame=frame)


def evaluated_results(bpy, head, components):
    """{component: (n, 3)} of the evaluated head (through the transfer modifier: what renders)."""
    evaluated = head.evaluated_get(bpy.context.evaluated_depsgraph_get())
    out = {}
    for name in components:
        data = evaluated.data.attributes[name].data
        values = np.empty(len(data) * 4, np.float32)
        data.foreach_get("color", values)
        out[name] = values.reshape(-1, 4)[:, :3].astype(np.float64)
    return out


def rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


def render(bpy, scene, path, seed):
    kept, scene.cycles.seed = scene.cycles.seed, seed
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    scene.cycles.seed = kept


def run_sequence(bpy, api, exr, kind, args, folder, log):
    scene, head = demo.build_scene(bpy, args.size, args.samples)
    material = api.setup_material(head, preset="skin")
    api.bake_profiles(material)
    scene.swiss_sss.plain_renders = 'OFF'          # the bench runs its own prepass per frame
    settings = scene.render.image_settings
    settings.file_format = 'OPEN_EXR'
    settings.color_depth = '32'
    animate(bpy, scene, head, kind, args.frames)
    tested, reference, frames_rgb, seconds = [], [], [], []
    components = None
    for frame in range(1, args.frames + 1):
        scene.frame_set(frame)
        start = time.perf_counter()
        report = api.bake_prepass(samples=args.prepass_samples, write_cache_files=False)
        seconds.append(time.perf_counter() - start)
        components = components or report["objects"][head.name]["components"]
        tested.append(evaluated_results(bpy, head, components))
        if kind == "orbit" or frame == 1:
            path = os.path.join(folder, "{}_{:03d}.exr".format(kind, frame))
            render(bpy, scene, path, seed=1)
            frames_rgb.append(path)
            if frame == 1:
                render(bpy, scene, os.path.join(folder, "{}_seed2.exr".format(kind)), seed=2)
        api.bake_prepass(samples=args.ref_samples, write_cache_files=False)
        reference.append(evaluated_results(bpy, head, components))
        log("{} frame {}/{}: prepass {:.2f} s".format(kind, frame, args.frames, seconds[-1]))
    rows = []
    for f in range(1, args.frames):
        for name in components:
            scale = rms(reference[f][name]) or 1.0
            dv = tested[f][name] - tested[f - 1][name]
            dr = reference[f][name] - reference[f - 1][name]
            rows.append({"sequence": kind, "frame": f + 1, "component": name,
                         "change": rms(dv) / scale, "reference_change": rms(dr) / scale,
                         "flicker": rms(dv - dr) / scale,
                         "error": rms(tested[f][name] - reference[f][name]) / scale})
    identical = all(np.array_equal(t[name], tested[0][name]) for t in tested for name in components)
    a, b = _rgb(exr, frames_rgb[0]), _rgb(exr, os.path.join(folder, "{}_seed2.exr".format(kind)))
    mask = a.sum(-1) > 0.02 * a.sum(-1).max()
    noise = rms((a - b)[mask]) / math.sqrt(2.0) / float(np.mean(a[mask]))
    return rows, {"bit_identical": identical, "render_noise": noise, "components": components,
                  "prepass_s_median": float(np.median(seconds))}, frames_rgb


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--size", type=int, default=96, help="render size in pixels (the Auto density follows it)")
    parser.add_argument("--samples", type=int, default=32, help="render samples (the demo's)")
    parser.add_argument("--prepass-samples", type=int, default=16, help="bake samples under test (the demo's)")
    parser.add_argument("--ref-samples", type=int, default=64, help="bake samples of the reference")
    parser.add_argument("--sequences", default=",".join(SEQUENCES))
    parser.add_argument("--out", default=os.path.join(ROOT, "out", "bench"))
    parser.add_argument("--docs", action="store_true", help="copy the strip and the chart into docs/figures/")
    args = parser.parse_args(argv)
    import bpy
    os.makedirs(args.out, exist_ok=True)
    folder = tempfile.mkdtemp(prefix="swiss_temporal_")
    enabled = demo.enable_extension(bpy)
    rows, summary, strip = [], {}, []
    try:
        api = importlib.import_module(enabled.package + ".swiss_sss_addon.api")
        exr = importlib.import_module(enabled.package + ".core.exr")
        for kind in args.sequences.split(","):
            found, info, frames_rgb = run_sequence(bpy, api, exr, kind, args, folder, print)
            rows += found
            info["flicker_max"] = max((r["flicker"] for r in found), default=0.0)
            info["flicker_median"] = float(np.median([r["flicker"] for r in found])) if found else 0.0
            info["change_median"] = float(np.median([r["change"] for r in found])) if found else 0.0
            info["error_median"] = float(np.median([r["error"] for r in found])) if found else 0.0
            summary[kind] = info
            if kind == "orbit":
                strip = [(str(i + 1), _rgb(exr, p)) for i, p in enumerate(frames_rgb)]
    finally:
        demo.disable_extension(bpy, enabled)
    path = os.path.join(args.out, "temporal.csv")
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    figures = []
    if strip:
        strip_path = os.path.join(args.out, "temporal_orbit_strip.png")
        demo_figures.grid(strip_path, strip, demo_figures.exposure_for(strip[0][1]), columns=min(8, len(strip)),
                          title="orbit: the key light a quarter turn around the head, prepass per frame",
                          tile_inches=1.2)
        figures.append(strip_path)
    figures.append(_chart(rows, summary, os.path.join(args.out, "temporal_flicker.png")))
    with open(os.path.join(args.out, "temporal_summary.json"), "w") as handle:
        json.dump({"args": vars(args), "bpy": bpy.app.version_string, "sequences": summary}, handle, indent=1)
    print("{:>8} {:>14} {:>13} {:>13} {:>13} {:>13}".format("sequence", "bit-identical", "flicker med",
                                                             "flicker max", "change med", "render noise"))
    for kind, info in summary.items():
        print("{:>8} {:>14} {:>13.2e} {:>13.2e} {:>13.2e} {:>13.2e}".format(
            kind, str(info["bit_identical"]), info["flicker_median"], info["flicker_max"], info["change_median"],
            info["render_noise"]))
    print("wrote " + path)
    if args.docs:
        for figure in figures:
            shutil.copy(figure, os.path.join(ROOT, "docs", "figures", os.path.basename(figure)))
    print(json.dumps({"bpy": bpy.app.version_string, "sequences": summary}))
    return 0


def _rgb(exr, path):
    """(H, W, 3) linear RGB of a single-layer EXR, whatever its channels' prefix."""
    channels = exr.read_channels(path)
    by_suffix = {name.rpartition(".")[2]: values for name, values in channels.items()}
    return np.stack([by_suffix[c] for c in "RGB"], -1)


def _chart(rows, summary, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(summary), figsize=(4.2 * len(summary), 3.2), squeeze=False)
    for ax, (kind, info) in zip(axes.flat, summary.items()):
        for name in info["components"]:
            found = [r for r in rows if r["sequence"] == kind and r["component"] == name]
            ax.semilogy([r["frame"] for r in found], [max(r["flicker"], 1e-9) for r in found], label=name)
        ax.axhline(info["render_noise"], color="k", linestyle="--", label="render noise")
        ax.set_title(kind + (" (bit-identical)" if info["bit_identical"] else ""), fontsize=9)
        ax.set_xlabel("frame")
        ax.set_ylabel("flicker (relative RMS)")
    axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


if __name__ == "__main__":
    sys.exit(main())
