#!/usr/bin/env python3
"""Benchmark of the hierarchical gather (profiles.gather, method="tree") against the brute force.

Scene: a sphere of radius 100 mm (a head-sized closed surface) with N equal-area samples on a
Fibonacci lattice, lit by a key light with a sharp shadow edge and a rim light from behind; front/back
by the side facing a camera on +z; three layers (skin1 QD + its single scattering, a short and a
long layer from the artist inversion), RGB, outputs sss1 front/back, sss1_single front, sss2 front,
sss3 back; the queries are the samples themselves (as many shading points as samples).

Error: energy-weighted, per output and channel  sum_q |M_tree - M_brute| / sum_q M_brute  over a
fixed random subset of queries (the brute force there is exact: samples beyond every r_max and
outside their footprint contribute exactly zero, so they are left out); the table gives the worst
output/channel. Memory: peak bytes traced (tracemalloc) during the gather, per sample, without the
output array (which is the result) and the inputs.

Usage: bench_gather.py [--sizes 10000,100000,1000000] [--sweep] [--docs] [--repeat 3]
Prints a table and one JSON line; writes out/bench/gather.csv and out/bench/gather.png
(--docs copies the PNG to docs/figures/gather_speed_accuracy.png).
bench_gather.py --tables N [--repeat 3]: the prepass's final gather of the four tables on N samples,
one Gatherer per table against one traversal for all (field_of), medians and their ratio.
bench_gather.py --weights N [--repeat 3]: Thin Parts' kernel weights on N samples (the plain sums
and the normal-weighted ones at every sample): the fields 1, n_x, n_y, n_z gathered in three
colours and combined afterwards against the grey fields combined with each query's normal inside
the traversal (weights=), medians and their ratio.
"""
import argparse
import csv
import json
import os
import shutil
import sys
import time
import tracemalloc

if __name__ == "__main__":  # started as written (tools/bench_gather.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("numpy")

import numpy as np  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import profiles  # noqa: E402
from profiles import gather as G  # noqa: E402

RADIUS = 100.0          # mm
NEAR_FIELD = "disk"
N_CHECK = 300           # brute-force queries per size


def layers():
    m = profiles.MEASURED["skin1"]
    sa2, ssp2 = profiles.invert("qd", (0.85, 0.6, 0.5), (0.5, 0.3, 0.2), 1.3)
    sa3, ssp3 = profiles.invert("qd", (0.6, 0.3, 0.2), (3.0, 2.0, 1.0), 1.3)
    luts = {"sss1": profiles.bake_lut("qd", m["sigma_a"], m["sigma_s_prime"], 1.3),
            "sss1_single": profiles.bake_lut("single", m["sigma_a"], m["sigma_s_prime"], 1.3),
            "sss2": profiles.bake_lut("qd", sa2, ssp2, 1.3),
            "sss3": profiles.bake_lut("qd", sa3, ssp3, 1.3)}
    outputs = [("sss1", "front"), ("sss1", "back"), ("sss1_single", "front"), ("sss2", "front"),
               ("sss3", "back")]
    return luts, outputs


def scene(n):
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5 ** 0.5) * k
    s = np.sqrt(1.0 - z * z)
    nrm = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)
    pos = RADIUS * nrm
    areas = np.full(n, 4.0 * np.pi * RADIUS ** 2 / n)
    key = np.array([0.6, 0.3, 0.74])
    key /= np.linalg.norm(key)
    rim = np.array([-0.3, 0.2, -0.93])
    rim /= np.linalg.norm(rim)
    lit = np.maximum(nrm @ key, 0.0) * (pos[:, 1] < 30.0)           # sharp shadow edge at y = 30 mm
    irr = (lit[:, None] * np.array([1.0, 0.9, 0.8]) + 0.6 * np.maximum(nrm @ rim, 0.0)[:, None] * np.array([0.8, 0.9, 1.0])
           + 0.02)
    sides = (nrm[:, 2] < 0.0).astype(np.int8)                        # camera on +z
    return pos, areas, irr, sides


def brute_subset(pos, areas, irr, sides, qidx, luts, outputs):
    reach = max(l.r_max for l in luts.values()) + float(np.sqrt(areas.max() / np.pi))
    out = np.zeros((len(qidx), len(outputs), 3))
    for k, q in enumerate(qidx):
        d = np.sqrt(((pos - pos[q]) ** 2).sum(axis=1))
        near = d <= reach
        out[k] = G.gather(pos[near], areas[near], irr[near], sides[near], pos[q:q + 1], luts, outputs,
                          method="brute", near_field=NEAR_FIELD)[0]
    return out


def error(tree, ref):
    num = np.abs(tree - ref).sum(axis=0)
    den = ref.sum(axis=0)
    rel = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
    return float(rel.max()), float(num.sum() / den.sum())


LEAF_SIZE = None       # --leaf-size (None: the octree's default)


def run(pos, areas, irr, sides, luts, outputs, bound, repeat, use_numba=None, trace=False):
    times, cpu = [], []
    st = {}
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        res = G.gather(pos, areas, irr, sides, pos, luts, outputs, method="tree", error_bound=bound, leaf_size=LEAF_SIZE,
                       use_numba=use_numba, stats=st, near_field=NEAR_FIELD)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    st["cpu_s"] = float(np.median(cpu))
    peak = None
    if trace:
        tracemalloc.start()
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        G.gather(pos, areas, irr, sides, pos, luts, outputs, method="tree", error_bound=bound, leaf_size=LEAF_SIZE,
                 use_numba=use_numba,
                 near_field=NEAR_FIELD)
        peak = tracemalloc.get_traced_memory()[1] - base - res.nbytes
        tracemalloc.stop()
    return res, float(np.median(times)), st, peak


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="10000,100000,1000000")
    ap.add_argument("--bound", type=float, default=G.ERROR_BOUND)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sweep", action="store_true", help="error bound x density sweep and the chart")
    ap.add_argument("--docs", action="store_true", help="also copy the chart to docs/figures/")
    ap.add_argument("--numpy", action="store_true", help="also time the numpy fallback (smallest size)")
    ap.add_argument("--plane", action="store_true", help="near-field table on a uniformly lit plane")
    ap.add_argument("--near-field", default="disk", choices=G.NEAR_FIELDS)
    ap.add_argument("--leaf-size", type=int, default=None, help="samples per octree leaf (default: the octree's)")
    ap.add_argument("--prepass", type=int, default=0, metavar="N",
                    help="only: build a Gatherer on N samples, query 65536 of them in 2048-chunks and at once")
    ap.add_argument("--weights", type=int, default=0, metavar="N",
                    help="only: Thin Parts' kernel weights on N samples, coloured fields combined afterwards "
                         "against grey fields combined per query (weights=)")
    ap.add_argument("--tables", type=int, default=0, metavar="N",
                    help="only: the four tables on N samples, one Gatherer per table against one traversal "
                         "(field_of: each output its own table's irradiance), queried at every sample")
    a = ap.parse_args()
    global NEAR_FIELD, LEAF_SIZE
    NEAR_FIELD, LEAF_SIZE = a.near_field, a.leaf_size
    luts, outputs = layers()
    if a.prepass:
        prepass_use(a.prepass, luts, outputs)
        return
    if a.tables:
        tables_use(a.tables, luts, outputs, a.repeat)
        return
    if a.weights:
        weights_use(a.weights, luts, a.repeat)
        return
    rng = np.random.default_rng(7)
    G.gather(*scene(2000), scene(2000)[0], luts, outputs, method="tree", parallel=True)     # compile
    G.gather(*scene(2000), scene(2000)[0], luts, outputs, method="tree", parallel=False)
    print(f"cores: {os.cpu_count()}, load average: {os.getloadavg()[0]:.2f}; numba: {profiles.HAVE_NUMBA}; "
          f"near field: {NEAR_FIELD}")
    if a.plane:
        plane_table()
    rows = []
    sizes = [int(s) for s in a.sizes.split(",")]
    print(f"{'N = M':>9} {'bound':>6} {'time s':>8} {'cpu s':>7} {'us/query':>9} {'err max':>8} {'err all':>8} "
          f"{'B/sample':>9} {'nodes/q':>8} {'pairs/q':>8}")
    for n in sizes:
        pos, areas, irr, sides = scene(n)
        qidx = np.sort(rng.choice(n, size=min(N_CHECK, n), replace=False))
        ref = brute_subset(pos, areas, irr, sides, qidx, luts, outputs)
        repeat = a.repeat if n < 1_000_000 else max(1, min(a.repeat, 2))
        res, t, st, peak = run(pos, areas, irr, sides, luts, outputs, a.bound, repeat, trace=True)
        e_max, e_all = error(res[qidx], ref)
        row = {"n": n, "bound": a.bound, "time_s": t, "cpu_s": st["cpu_s"], "us_per_query": 1e6 * t / n,
               "err_max": e_max,
               "err_all": e_all, "bytes_per_sample": peak / n, "tree_bytes_per_sample": st["tree_bytes"] / n,
               "nodes_per_query": st["nodes_visited"] / n, "pairs_per_query": st["sample_pairs"] / n,
               "kind": "size"}
        rows.append(row)
        print(f"{n:>9} {a.bound:>6.3g} {t:>8.3f} {row['cpu_s']:>7.2f} {row['us_per_query']:>9.2f} {100 * e_max:>7.3f}% "
              f"{100 * e_all:>7.3f}% {row['bytes_per_sample']:>9.0f} {row['nodes_per_query']:>8.0f} "
              f"{row['pairs_per_query']:>8.0f}")
    if len(sizes) > 1:
        t0, t1 = rows[0]["time_s"], rows[-1]["time_s"]
        exponent = float(np.log(t1 / t0) / np.log(sizes[-1] / sizes[0]))
    else:
        exponent = None
    numpy_row = None
    if a.numpy:
        n = sizes[0]
        pos, areas, irr, sides = scene(n)
        r_nb, t_nb, _, _ = run(pos, areas, irr, sides, luts, outputs, a.bound, 1)
        r_np, t_np, _, _ = run(pos, areas, irr, sides, luts, outputs, a.bound, 1, use_numba=False)
        numpy_row = {"n": n, "numpy_s": t_np, "numba_s": t_nb,
                     "max_rel_diff": float(np.abs(r_np - r_nb).max() / np.abs(r_nb).max())}
        print(f"numpy fallback at N = {n}: {t_np:.2f} s against numba {t_nb:.3f} s "
              f"({t_np / t_nb:.0f}x), max difference {numpy_row['max_rel_diff']:.1e} of the peak")
    if a.sweep:
        sweep(rows, luts, outputs, rng, a.repeat)
    os.makedirs(os.path.join(ROOT, "out", "bench"), exist_ok=True)
    path = os.path.join(ROOT, "out", "bench", "gather.csv")
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)
    if a.sweep:
        png = chart(rows)
        if a.docs:
            dst = os.path.join(ROOT, "docs", "figures", "gather_speed_accuracy.png")
            shutil.copy(png, dst)
    size_rows = [r for r in rows if r["kind"] == "size"]
    print(json.dumps({"sizes": size_rows, "scaling_exponent": exponent, "numpy": numpy_row,
                      "load_average": os.getloadavg()[0], "cores": os.cpu_count()}))


def prepass_use(n, luts, outputs):
    """The prepass's pattern: one Gatherer, queries in chunks of 2048 (progress reports)."""
    pos, areas, irr, sides = scene(n)
    G.gather(pos[:5000], areas[:5000], irr[:5000], sides[:5000], pos[:5000], luts, outputs, method="tree",
             parallel=True)
    t0 = time.perf_counter()
    g = G.Gatherer(pos, areas, irr, sides, luts, outputs, method="tree", near_field=NEAR_FIELD)
    t_build = time.perf_counter() - t0
    q = pos[:65536]
    t0 = time.perf_counter()
    parts = np.concatenate([g(q[i:i + 2048]) for i in range(0, len(q), 2048)])
    t_chunks = time.perf_counter() - t0
    t0 = time.perf_counter()
    whole = g(q)
    t_one = time.perf_counter() - t0
    print(f"N = {n}: Gatherer build {t_build:.2f} s; 65536 queries in 2048-chunks (serial) {t_chunks:.2f} s, "
          f"in one call (parallel) {t_one:.2f} s; identical: {bool(np.array_equal(parts, whole))}; "
          f"load average {os.getloadavg()[0]:.2f}")


def interleaved(calls, repeat):
    """({name: median seconds}, [each call's last result]): the calls one after the other in each
    of ``repeat`` rounds (neighbouring runs of one machine)."""
    times, results = {name: [] for name in calls}, {}
    for _ in range(repeat):
        for name, call in calls.items():
            t0 = time.perf_counter()
            results[name] = call()
            times[name].append(time.perf_counter() - t0)
    return {k: float(np.median(v)) for k, v in times.items()}, [results[name] for name in calls]


def tables_use(n, luts, outputs, repeat):
    """The prepass's final gather: each table (layer) its own energy-scaled irradiance. One Gatherer
    per table (a tree and a traversal each) against one Gatherer reading each output's own table's
    field (field_of): build + query at every sample, the rounds interleaved, medians."""
    pos, areas, irr, sides = scene(n)
    keys = list(dict.fromkeys(k for k, _ in outputs))
    rng = np.random.default_rng(3)
    power = np.stack([irr * rng.uniform(0.8, 1.2, irr.shape) for _ in keys], axis=1)     # per-table scales
    field_of = [keys.index(k) for k, _ in outputs]

    def separate(p, q):
        return [G.Gatherer(p, areas[:len(p)], power[:len(p), t], sides[:len(p)], {k: luts[k]},
                           [o for o in outputs if o[0] == k], method="tree")(q) for t, k in enumerate(keys)]

    def together(p, q):
        return G.Gatherer(p, areas[:len(p)], power[:len(p)], sides[:len(p)], luts, outputs, method="tree",
                          field_of=field_of)(q)

    separate(pos[:3000], pos[:3000])              # compile
    together(pos[:3000], pos[:3000])
    med, (apart, one) = interleaved({"per table": lambda: separate(pos, pos),
                                     "one traversal": lambda: together(pos, pos)}, repeat)
    apart = np.concatenate(apart, axis=1)
    order = [o for k in keys for o in range(len(outputs)) if outputs[o][0] == k]
    diff = float(np.abs(one[:, order] - apart).max() / np.abs(apart).max())
    print(f"N = {n}, {len(keys)} tables, {len(outputs)} outputs, queries at every sample, {repeat} rounds:")
    for k, v in med.items():
        print(f"  {k}: median {v:.2f} s (build + query)")
    print(f"  ratio {med['per table'] / med['one traversal']:.2f}; largest difference {diff:.1e} of the "
          f"largest value (the trees' approximations differ); load average {os.getloadavg()[0]:.2f}")
    print(json.dumps({"bench": "gather_tables", "n": n, **{k.replace(" ", "_") + "_s": v for k, v in med.items()},
                      "max_rel_diff": diff}))


def weights_use(n, luts, repeat):
    """Thin Parts' kernel weights (core.prepass_gather: the plain sum and n_i . sum_j Rd A_j n_j at
    every sample i, every table, both sides): four coloured fields (N, 4, 3) combined with the
    query's normal afterwards, against the four grey fields (N, 4) combined inside the traversal
    (weights (N, 2, 4)); build + query at every sample, the rounds interleaved, medians."""
    pos, areas, _irr, _sides = scene(n)
    normals = pos / RADIUS
    sides = np.zeros(n, np.int8)
    outputs = [(k, "all") for k in luts]
    grey = np.concatenate([np.ones((n, 1)), normals], axis=1)

    def coloured(m):
        part = G.gather(pos[:m], areas[:m], np.repeat(grey[:m, :, None], 3, axis=2), sides[:m], pos[:m], luts,
                        outputs, method="tree")
        return np.stack([part[:, :, 0], np.einsum("mofc,mf->moc", part[:, :, 1:], normals[:m])], axis=2)

    def weighted(m):
        weights = np.zeros((m, 2, 4))
        weights[:, 0, 0] = 1.0
        weights[:, 1, 1:] = normals[:m]
        return G.gather(pos[:m], areas[:m], grey[:m], sides[:m], pos[:m], luts, outputs, method="tree",
                        weights=weights)

    coloured(3000)                 # compile
    weighted(3000)
    med, (a, b) = interleaved({"coloured fields": lambda: coloured(n), "weighted": lambda: weighted(n)}, repeat)
    diff = float(np.abs(a - b).max() / np.abs(a).max())
    print(f"N = {n}, {len(luts)} tables, the plain and the normal-weighted sums at every sample, {repeat} rounds:")
    for k, v in med.items():
        print(f"  {k}: median {v:.2f} s (build + query)")
    print(f"  ratio {med['coloured fields'] / med['weighted']:.2f}; largest difference {diff:.1e} of the "
          f"largest value; load average {os.getloadavg()[0]:.2f}")
    print(json.dumps({"bench": "gather_weights", "n": n, **{k.replace(" ", "_") + "_s": v for k, v in med.items()},
                      "max_rel_diff": diff}))


def plane_table():
    """Uniformly lit plane (exact answer: the LUT's energy within r_max): relative error of the brute
    force at a sample, half-way between two samples and at a cell corner, per near field and spacing."""
    sa, ssp = profiles.invert("qd", (0.8, 0.6, 0.4), (1.0, 1.0, 1.0), 1.3)       # mean free path 1 mm
    lut = profiles.bake_lut("qd", sa, ssp, 1.3)
    expected = lut.total - lut.energy_left_out
    print("uniform plane, albedo (0.8, 0.6, 0.4), mean free path 1: error % (R / G / B) of the brute force")
    print("| spacing (mfp) | near field | at a sample | between two samples | cell corner |")
    print("|---|---|---|---|---|")
    for spacing in (1.0, 0.5, 0.25):
        k = int(np.ceil((lut.r_max + 1.0) / spacing))
        g = np.arange(-k, k + 1) * spacing
        x, y = np.meshgrid(g, g, indexing="ij")
        pos = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
        n = pos.shape[0]
        q = np.array([[0.0, 0.0, 0.0], [spacing / 2, 0.0, 0.0], [spacing / 2, spacing / 2, 0.0]])
        for nf in G.NEAR_FIELDS:
            m = G.gather(pos, np.full(n, spacing ** 2), np.ones((n, 3)), np.zeros(n, np.int8), q, {"a": lut},
                         [("a", "front")], method="brute", near_field=nf)[:, 0] / expected - 1.0
            cells = [" / ".join(f"{100 * v:+.2f}" for v in row) for row in m]
            print(f"| {spacing:g} | {nf} | " + " | ".join(cells) + " |")


SWEEP_BOUNDS = (0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.4)
SWEEP_SIZES = (20000, 80000)


def sweep(rows, luts, outputs, rng, repeat):
    print("sweep: error bound x density")
    for n in SWEEP_SIZES:
        pos, areas, irr, sides = scene(n)
        qidx = np.sort(rng.choice(n, size=min(N_CHECK, n), replace=False))
        ref = brute_subset(pos, areas, irr, sides, qidx, luts, outputs)
        for b in SWEEP_BOUNDS:
            res, t, st, _ = run(pos, areas, irr, sides, luts, outputs, b, repeat)
            e_max, e_all = error(res[qidx], ref)
            rows.append({"n": n, "bound": b, "time_s": t, "cpu_s": st["cpu_s"], "us_per_query": 1e6 * t / n,
                         "err_max": e_max,
                         "err_all": e_all, "bytes_per_sample": None,
                         "tree_bytes_per_sample": st["tree_bytes"] / n,
                         "nodes_per_query": st["nodes_visited"] / n, "pairs_per_query": st["sample_pairs"] / n,
                         "kind": "sweep"})
            print(f"{n:>9} {b:>6.3g} {t:>8.3f} {st['cpu_s']:>7.2f} {1e6 * t / n:>9.2f} {100 * e_max:>7.3f}% "
                  f"{100 * e_all:>7.3f}% {'':>9} {st['nodes_visited'] / n:>8.0f} {st['sample_pairs'] / n:>8.0f}")


def chart(rows):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for n in SWEEP_SIZES:
        sr = [r for r in rows if r["kind"] == "sweep" and r["n"] == n]
        err = [max(r["err_max"], 1e-5) * 100 for r in sr]               # bound 0 is exact: drawn at the floor
        x = [1e6 * r["cpu_s"] / n for r in sr]
        ax[0].plot(x, err, "o-", label=f"N = M = {n:,} ({4 * np.pi * RADIUS ** 2 / n:.2f} mm2 per sample)")
        for r, xi, e in zip(sr, x, err):
            ax[0].annotate(f"{r['bound']:g}", (xi, e), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax[0].set_xscale("log")
    ax[0].set_yscale("log")
    ax[0].xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax[0].xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax[0].axhline(1.0, color="grey", lw=0.8, ls="--")
    ax[0].axvline(1e6 * 30 * 2 / 1e6, color="grey", lw=0.8, ls=":")
    ax[0].set_xlabel("CPU time per shading point (core-us; the 1M-in-30-s target is 60)")
    ax[0].set_ylabel("worst energy-weighted error vs brute force (%)")
    ax[0].set_title("error bound sweep (labels: bound; 0 = exact)")
    ax[0].legend(fontsize=8)
    sz = [r for r in rows if r["kind"] == "size"]
    if sz:
        ax[1].plot([r["n"] for r in sz], [r["time_s"] for r in sz], "o-", label=f"wall, bound {sz[0]['bound']:g}")
        ax[1].plot([r["n"] for r in sz], [r["cpu_s"] for r in sz], "s--", label="CPU (both cores)")
        ax[1].axhline(30.0, color="grey", lw=0.8, ls="--")
        n0, t0 = sz[0]["n"], sz[0]["time_s"]
        ns = np.array([r["n"] for r in sz], dtype=float)
        ax[1].plot(ns, t0 * ns / n0, "k:", lw=0.8, label="linear")
        ax[1].set_xscale("log")
        ax[1].set_yscale("log")
        ax[1].set_xlabel("samples = shading points")
        ax[1].set_ylabel("gather time (s)")
        ax[1].set_title("scaling (3 layers, RGB, front and back)")
        ax[1].legend(fontsize=8)
    fig.tight_layout()
    path = os.path.join(ROOT, "out", "bench", "gather.png")
    fig.savefig(path, dpi=110)
    return path


if __name__ == "__main__":
    main()
