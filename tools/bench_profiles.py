#!/usr/bin/env python3
"""Speed versus accuracy of the profile models and their LUTs (issue 2's benchmark; not a test).

For every model and setting (tolerance -> QD time bins and LUT size) it measures, on this machine:
  * bake_ms:    time to bake the LUTs of a three-layer material (3 layers x RGB; median of repeats),
  * single_ms:  time to bake layer 1's single-scattering LUT,
  * lookup_ns:  time per LUT lookup (one radius -> RGB) on one core with numba (median),
  * shape_err:  energy-weighted shape error of LUT profile + exact single scattering against the
                project's Monte Carlo, median and max over the g = 0 Jensen materials (and per case in
                the CSV); also the absolute (not normalised) error.
QD with the near-source correction comes in its two measured fits (profiles/near_source_fit.py):
qd_near_source (True = "shape", for inverted artist input) and qd_near_source_total ("total", for
physical input; its shape error is higher, its absolute error lower). Reference rows: the
paper-style QD (mid-point bin weights, golden-ratio bins) and QD with pbrt's near-source correction
kappa (extended source integrated numerically; no LUT speed measured).

Writes out/bench/profiles.csv, out/bench/profiles_cases.csv and out/bench/profiles.png (copy the
PNG into docs/figures with --docs). Usage: python tools/bench_profiles.py [--quick] [--docs]
"""
import argparse
import csv
import math
import os
import sys
import time
import warnings

if __name__ == "__main__":  # started as written (tools/bench_profiles.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("numpy")

import numpy as np  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tests"))

import profiles                                   # noqa: E402
from profiles import qd as Q                      # noqa: E402
from profiles import near_source as NS            # noqa: E402
from reference import metrics as MT               # noqa: E402
from reference.montecarlo import load_dataset     # noqa: E402

warnings.simplefilter("ignore", profiles.ValidityWarning)

# A three-layer skin-like material (mm): layer 1 skin1, layer 2 skin2, layer 3 a deeper, redder layer.
LAYERS = [
    (profiles.MEASURED["skin1"]["sigma_a"], profiles.MEASURED["skin1"]["sigma_s_prime"]),
    (profiles.MEASURED["skin2"]["sigma_a"], profiles.MEASURED["skin2"]["sigma_s_prime"]),
    ((0.01, 0.09, 0.2), (0.5, 0.6, 0.7)),
]
ETA = 1.3


def median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


VARIANTS = (("dipole", "dipole", False), ("better_dipole", "better_dipole", False), ("qd", "qd", False),
            ("qd_near_source", "qd", True), ("qd_near_source_total", "qd", "total"))


def bake_material(model, tolerance, near_source=False):
    for sa, ssp in LAYERS:
        profiles.bake_lut(model, sa, ssp, ETA, tolerance=tolerance, near_source=near_source)


def lookup_ns(lut, n=2_000_000):
    r = np.random.default_rng(0).random(n) * lut.r_max
    out = np.empty((n, lut.channels))
    profiles.lut_eval_into(lut.values, lut.r_max, r, out)     # warm-up / JIT
    return median_time(lambda: profiles.lut_eval_into(lut.values, lut.r_max, r, out), 7) / n * 1e9


def lut_errors(model, tolerance, cases, near_source=False):
    """Shape and absolute errors of LUT (+ exact single scattering) against MC for each case."""
    rows = []
    for c in cases:
        sa, ssp = 1.0 - c["albedo"], c["albedo"]
        lut = profiles.bake_lut(model, sa, ssp, c["eta"], tolerance=tolerance, near_source=near_source)
        e = c["edges"]
        cum = lut.energy_within(e)[:, 0] + profiles.single_cumulative(e, sa, ssp, 0.0, c["eta"])
        me = np.diff(cum)
        mc, _ = MT.mc_annulus_energy(c)
        rows.append((c["name"], MT.shape_error(me, mc, e), MT.absolute_error(me, mc, e), lut.n))
    return rows


def gaussian_errors(terms_fn, cases):
    rows = []
    for c in cases:
        v, w = terms_fn(c["albedo"], c["eta"])
        x = c["edges"]
        cum = np.sum(w[None] * -np.expm1(-x[:, None] ** 2 / (2 * v[None])), axis=1)
        cum = cum + profiles.single_cumulative(x, 1 - c["albedo"], c["albedo"], 0.0, c["eta"])
        me = np.diff(cum)
        mc, _ = MT.mc_annulus_energy(c)
        rows.append((c["name"], MT.shape_error(me, mc, x), MT.absolute_error(me, mc, x), len(v)))
    return rows


def paper_qd_terms(alpha, eta, ratio=1.618, first_edge=1e-4):
    """QD as published: one Gaussian per bin at the mid-point variance, weight from the mid-point."""
    c_phi, c_e, A = profiles.boundary_constants(eta)
    sa = 1 - alpha
    D = (2 * sa + alpha) / 3
    zb = 2 * A * D
    tau_max = 1e13 if sa <= 0 else min(1e13, 50 / sa)
    n = int(math.ceil(math.log(tau_max / first_edge) / math.log(ratio))) + 1
    edges = np.concatenate(([0.0], first_edge * ratio ** np.arange(n)))
    lo, hi = edges[:-1], edges[1:]
    v = D * (lo + hi)
    w_t = np.exp(-sa * lo) * -np.expm1(-sa * (hi - lo)) / sa if sa > 0 else hi - lo
    p0, e0 = Q._qd_depth_weights(v, alpha, D, 0.0)
    pb, eb = Q._qd_depth_weights(v, alpha, D, 2 * zb)
    return v, alpha * w_t * (c_phi * np.maximum(p0 - pb, 0) + c_e * (e0 + eb))


def kappa_cumulative(edges, alpha, eta, n_depth=200):
    """Extended-source better dipole with pbrt's near-source correction kappa = 1 - e^{-2(d_r + z)}.

    Depths z_i are the stratified quantiles of the source e^{-z} (as pbrt's BeamDiffusionMS), each a
    better-dipole pair; annulus energies by Gauss-Legendre within each annulus (sigma_t' = 1).
    """
    c_phi, c_e, A = profiles.boundary_constants(eta)
    D = (2 - alpha) / 3
    s = math.sqrt((1 - alpha) / D)
    zb = 2 * A * D
    z = -np.log(1 - (np.arange(n_depth) + 0.5) / n_depth)
    t, tw = np.polynomial.legendre.leggauss(24)
    energy = []
    for a, b in zip(edges[:-1], edges[1:]):
        r = a + (b - a) * 0.5 * (t + 1)
        d1 = np.sqrt(r[:, None] ** 2 + z[None] ** 2)
        zv = z + 2 * zb
        d2 = np.sqrt(r[:, None] ** 2 + zv[None] ** 2)
        phi = (np.exp(-s * d1) / d1 - np.exp(-s * d2) / d2) / (4 * math.pi * D)
        flux = (z * (1 + s * d1) * np.exp(-s * d1) / d1 ** 3 + zv * (1 + s * d2) * np.exp(-s * d2) / d2 ** 3) / (4 * math.pi)
        kappa = 1 - np.exp(-2 * (d1 + z))
        prof = alpha * alpha * np.mean(kappa * (c_phi * phi + c_e * flux), axis=1)
        energy.append(np.sum(2 * math.pi * r * prof * 0.5 * (b - a) * tw))
    return np.array(energy)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer settings and repeats")
    ap.add_argument("--docs", action="store_true", help="copy the PNG into docs/figures/")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "bench"))
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    cases = [c for c in load_dataset() if c["kind"] == "jensen" and c["g"] == 0.0]
    tolerances = [1e-1, 1e-2, 1e-3] if args.quick else [3e-1, 1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 1e-4]
    repeats = 3 if args.quick else 9
    try:
        import numba
        numba.set_num_threads(1)                         # per-core figures
    except ImportError:
        pass

    rows, case_rows = [], []
    for label, model, near in VARIANTS:
        for tol in tolerances:
            bake_material(model, tol, near)              # warm-up (JIT, caches)
            clear = NS._cumulative_table.cache_clear
            bake = median_time(lambda: (Q.qd_gaussians.cache_clear(), clear(), bake_material(model, tol, near)),
                               repeats)
            lut1 = profiles.bake_lut(model, *LAYERS[0], ETA, tolerance=tol, near_source=near)
            single = median_time(lambda: profiles.bake_lut("single", *LAYERS[0], ETA, tolerance=tol), repeats)
            errs = lut_errors(model, tol, cases, near)
            shape = np.array([e[1] for e in errs])
            absolute = np.array([e[2] for e in errs])
            k = len(Q.qd_gaussians(0.9, ETA, tol)[0]) if model == "qd" else 0
            row = dict(model=label, setting=f"tol={tol:g}", tolerance=tol, qd_gaussians_at_0p9=k,
                       lut_nodes_layer1=lut1.n, bake_ms=1e3 * bake, single_ms=1e3 * single,
                       lookup_ns=lookup_ns(lut1), shape_err_median=float(np.median(shape)),
                       shape_err_max=float(shape.max()), abs_err_median=float(np.median(absolute)))
            rows.append(row)
            case_rows += [dict(model=label, setting=row["setting"], case=n, shape_err=s_, abs_err=a, lut_nodes=nn)
                          for n, s_, a, nn in errs]
            print(f"{label:14s} {row['setting']:10s} bake {row['bake_ms']:7.2f} ms  single {row['single_ms']:6.2f} ms  "
                  f"lookup {row['lookup_ns']:5.2f} ns  nodes {lut1.n:5d}  shape err median {row['shape_err_median']:.3f} "
                  f"max {row['shape_err_max']:.3f}  abs {row['abs_err_median']:.3f}", flush=True)

    for label, fn in (("qd_paper_midpoint", lambda a, e: paper_qd_terms(a, e)),
                      ("qd_moment_matched_golden", lambda a, e: Q._qd_terms(a, e, 1.618))):
        errs = gaussian_errors(fn, cases)
        shape = np.array([e[1] for e in errs])
        rows.append(dict(model=label, setting="ratio=1.618", tolerance="", qd_gaussians_at_0p9=len(fn(0.9, ETA)[0]),
                         shape_err_median=float(np.median(shape)), shape_err_max=float(shape.max()),
                         abs_err_median=float(np.median([e[2] for e in errs]))))
        print(f"{label:26s} shape err median {np.median(shape):.3f} max {shape.max():.3f}")
    kappa_shape, kappa_abs = [], []
    for c in cases:
        me = kappa_cumulative(c["edges"], c["albedo"], c["eta"])
        me = me + np.diff(profiles.single_cumulative(c["edges"], 1 - c["albedo"], c["albedo"], 0.0, c["eta"]))
        mc, _ = MT.mc_annulus_energy(c)
        kappa_shape.append(MT.shape_error(me, mc, c["edges"]))
        kappa_abs.append(MT.absolute_error(me, mc, c["edges"]))
    rows.append(dict(model="extended_source_kappa", setting="pbrt kappa, 200 depths", tolerance="",
                     shape_err_median=float(np.median(kappa_shape)), shape_err_max=float(np.max(kappa_shape)),
                     abs_err_median=float(np.median(kappa_abs))))
    print(f"{'extended source + kappa':26s} shape err median {np.median(kappa_shape):.3f} max {np.max(kappa_shape):.3f}"
          f"  abs {np.median(kappa_abs):.3f}")

    fields = sorted({k for r in rows for k in r}, key=lambda k: list(rows[0]).index(k) if k in rows[0] else 99)
    with open(os.path.join(args.out, "profiles.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(args.out, "profiles_cases.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(case_rows[0]))
        w.writeheader()
        w.writerows(case_rows)
    write_markdown(case_rows, rows, os.path.join(args.out, "shape_errors.md"))
    png = plot(rows, args.out)
    if args.docs:
        import shutil
        shutil.copy(png, os.path.join(ROOT, "docs", "figures", "profiles_speed_accuracy.png"))
    print("wrote", os.path.join(args.out, "profiles.csv"), "and", png)


def write_markdown(case_rows, rows, path, setting="tol=0.001"):
    """Per material and model shape error (LUT at the default tolerance + exact SS) as a Markdown table."""
    models = [v[0] for v in VARIANTS]
    names = sorted({r["case"] for r in case_rows})
    lines = ["| case | " + " | ".join(models) + " |", "|---|" + "---|" * len(models)]
    for name in names:
        vals = []
        for m in models:
            hit = [r for r in case_rows if r["case"] == name and r["model"] == m and r["setting"] == setting]
            vals.append(f"{100 * hit[0]['shape_err']:.1f} %" if hit else "-")
        lines.append(f"| {name.replace('jensen_', '')} | " + " | ".join(vals) + " |")
    lines.append("")
    lines.append("| row | setting | bake 3 layers [ms] | single LUT [ms] | lookup [ns] | shape error median / max |")
    lines.append("|---|---|---|---|---|---|")
    for r in rows:
        bake = f"{r['bake_ms']:.1f}" if "bake_ms" in r else "-"
        single = f"{r['single_ms']:.1f}" if "single_ms" in r else "-"
        look = f"{r['lookup_ns']:.1f}" if "lookup_ns" in r else "-"
        lines.append(f"| {r['model']} | {r['setting']} | {bake} | {single} | {look} | "
                     f"{100 * r['shape_err_median']:.1f} % / {100 * r['shape_err_max']:.1f} % |")
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def plot(rows, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    colours = {"dipole": "tab:blue", "better_dipole": "tab:orange", "qd": "tab:green", "qd_near_source": "tab:red",
               "qd_near_source_total": "tab:purple"}
    for model, colour in colours.items():
        sel = [r for r in rows if r["model"] == model]
        for ax, key, label in ((axes[0], "bake_ms", "bake 3 layers x RGB [ms]"),
                               (axes[1], "lookup_ns", "1e6 LUT lookups, one radius -> RGB [ms, 1 core]")):
            x = [r[key] for r in sel]      # ns per lookup == ms per million lookups
            y = [100 * r["shape_err_median"] for r in sel]
            ax.plot(x, y, "o-", color=colour, label=model)
            for r, xi, yi in zip(sel, x, y):
                ax.annotate(r["setting"].replace("tol=", ""), (xi, yi), fontsize=6, xytext=(3, 3),
                            textcoords="offset points")
            ax.set_xlabel(label)
    for r in rows:
        if r["model"] in ("qd_paper_midpoint", "extended_source_kappa", "qd_moment_matched_golden"):
            axes[0].axhline(100 * r["shape_err_median"], ls=":", lw=1, color="grey")
            axes[0].annotate(r["model"], (axes[0].get_xlim()[0], 100 * r["shape_err_median"]), fontsize=6)
    axes[0].set_xscale("log")
    axes[0].set_ylabel("shape error vs MC, median of Jensen materials [%]", fontsize=8)
    axes[0].legend()
    axes[0].set_title("cost of baking (once per edit)")
    axes[1].set_title("cost at render time (per lookup)")
    fig.suptitle("S(wi)SS profiles: speed versus accuracy (LUT + exact single scattering)")
    fig.tight_layout()
    png = os.path.join(out, "profiles.png")
    fig.savefig(png, dpi=130)
    return png


if __name__ == "__main__":
    main()
