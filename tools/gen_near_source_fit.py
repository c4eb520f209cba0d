#!/usr/bin/env python3
"""Choose the near-source correction's (scale, weight) per (alpha', eta, g) against the Monte Carlo.

The correction is the family kappa = 1 - w exp(-2 s sigma_t' (d_r + z)) of profiles/near_source.py
(pbrt-v3: s = w = 1). For every fit case of the MC dataset (tests/data: kind "stress", g = 0, and
kind "aniso_grid", g > 0; never the "holdout" or Jensen cases) it evaluates QD + the correction +
exact single scattering on a grid of s (1/8 ... 4, steps of 2^(1/3)) x w (0 ... 1, steps of 0.01)
against the MC with the metrics of tests/reference/metrics.py, for two fits:

  shape  the energy-weighted shape error (unit-energy profiles): for input whose total is set by
         the albedo inversion (artist input), where only the shape is left to get right;
  total  the shape error plus the absolute error (the total included): for physical input, where
         the coefficients fix the total and diffusion overestimates it (PHYSICS.md §8d).

One scale per g (the one whose best weights give the smallest summed objective over that g's
nodes), one weight per node: s and w trade against each other (a weaker correction reaching
further looks like a stronger one closer), and a free (s, w) per node let noise pick points along
that valley that interpolate badly (hold-out worst shape error 7.3 % against 5.8 % with a scale per
g, a development comparison on the same data). Prints the tables as the literals of profiles/near_source_fit.py;
tests/test_profiles_near_source.py checks that the committed tables are what this prints.

--report then lists every case's errors with QD alone, pbrt's kappa and both fits (interpolated
from the tables exactly as the profiles use them), hold-out cases included, and the medians and
worst cases per kind.

Usage: tools/gen_near_source_fit.py [--report]
"""
import argparse
import os
import sys
import warnings

if __name__ == "__main__":  # started as written (tools/gen_near_source_fit.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("numpy")

import numpy as np  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tests"))

import profiles                                   # noqa: E402
from profiles import models as M                  # noqa: E402
from profiles import near_source as NS            # noqa: E402
from profiles import near_source_fit as FIT       # noqa: E402
from reference import metrics as MT               # noqa: E402
from reference.montecarlo import load_dataset     # noqa: E402

SCALES = 0.125 * 2.0 ** (np.arange(16) / 3.0)
WEIGHTS = np.round(np.linspace(0.0, 1.0, 101), 2)
FIT_KINDS = ("stress", "aniso_grid")


def reduced(case):
    """(sigma_a, sigma_s, sigma_s', sigma_t', alpha') of a case in its sigma_t = 1 units."""
    a, g = case["albedo"], case["g"]
    sa, ss = 1.0 - a, a
    ssp = ss * (1.0 - g)
    return sa, ss, ssp, sa + ssp, ssp / (sa + ssp)


def parts(case):
    """Annulus energies: QD, single scattering, MC; all in the case's units."""
    sa, ss, ssp, _, _ = reduced(case)
    e = case["edges"]
    qd = np.diff(M.qd_cumulative(e, sa, ssp, case["eta"]).ravel())
    single = np.diff(profiles.single_cumulative(e, sa, ss, case["g"], case["eta"]))
    return qd, single, MT.mc_annulus_energy(case)[0]


def removed(case, scale, weight):
    _, _, _, stp, ap = reduced(case)
    return np.diff(NS.removed_cumulative(case["edges"] * stp, ap, case["eta"], 1e-3, scale, weight))


def errors(case, qd, single, mc, k):
    """(shape error, absolute error) of QD - k + single scattering against the MC."""
    energy = np.maximum(qd - k, 0.0) + single
    return MT.shape_error(energy, mc, case["edges"]), MT.absolute_error(energy, mc, case["edges"])


def objective_grid(case, fit):
    """The fit's objective over SCALES x WEIGHTS."""
    qd, single, mc = parts(case)
    grid = np.empty((SCALES.size, WEIGHTS.size))
    for i, s in enumerate(SCALES):
        k = removed(case, float(s), 1.0)
        for j, w in enumerate(WEIGHTS):
            shape, absolute = errors(case, qd, single, mc, w * k)
            grid[i, j] = shape if fit == "shape" else shape + absolute
    return grid


def key(case):
    return round(reduced(case)[4], 6), round(case["eta"], 6), round(case["g"], 6)


def table(cases=None):
    """{fit: (LOG2_SCALE per g, WEIGHT per g, eta, alpha')}: per fit one scale per g, the one whose
    best weights give the smallest summed objective over that g's nodes; then each node's best
    weight at that scale."""
    cases = [c for c in (cases or load_dataset()) if c["kind"] in FIT_KINDS]
    by_key = {key(c): c for c in cases}
    out = {}
    for fit in FIT.FITS:
        log2_scale, weight = [], []
        for g in FIT.GS:
            grids = [[objective_grid(by_key[(a, eta, g)], fit) for a in FIT.ALBEDOS] for eta in FIT.ETAS]
            i = int(np.argmin(sum(gr.min(axis=1) for row in grids for gr in row)))
            log2_scale.append(round(float(np.log2(SCALES[i])), 4))
            weight.append(tuple(tuple(float(WEIGHTS[int(np.argmin(gr[i]))]) for gr in row) for row in grids))
        out[fit] = (tuple(log2_scale), tuple(weight))
    return out


def report(cases):
    print(f"{'case':34s} {'alpha_p':>7s} {'eta':>4s} {'g':>4s}   shape / absolute error, %: "
          "QD, pbrt kappa, fit 'shape', fit 'total'")
    rows = []
    for c in cases:
        if c["kind"] not in FIT_KINDS + ("holdout", "aniso", "jensen"):
            continue
        qd, single, mc = parts(c)
        ap = reduced(c)[4]
        e = [errors(c, qd, single, mc, 0.0), errors(c, qd, single, mc, removed(c, 1.0, 1.0))]
        e += [errors(c, qd, single, mc, removed(c, *FIT.params(ap, c["eta"], c["g"], fit))) for fit in FIT.FITS]
        rows.append((c["kind"], c["g"] > 0, np.array(e)))
        print(f"{c['name']:34s} {ap:7.4f} {c['eta']:4.2f} {c['g']:4.2f}   "
              + "  ".join(f"{100 * a:4.1f}/{100 * b:4.1f}" for a, b in e))
    print("per kind (g = 0 / g > 0): median / worst, shape and absolute error, %")
    for kind in ("jensen", "stress", "aniso_grid", "aniso", "holdout"):
        for aniso in (False, True):
            e = np.array([r[2] for r in rows if r[0] == kind and r[1] == aniso])
            if not e.size:
                continue
            cells = [f"{label} {100 * np.median(e[:, k, 0]):.1f}/{100 * e[:, k, 0].max():.1f} "
                     f"abs {100 * np.median(e[:, k, 1]):.1f}/{100 * e[:, k, 1].max():.1f}"
                     for k, label in enumerate(("QD", "pbrt", "shape", "total"))]
            print(f"  {kind:10s} {'g > 0' if aniso else 'g = 0'} n={len(e):3d}: " + " | ".join(cells))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--report", action="store_true", help="also print every case's errors (QD, pbrt, both fits)")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore", profiles.ValidityWarning)
    cases = load_dataset()
    tables = table(cases)
    print("LOG2_SCALE = {")
    for fit in FIT.FITS:
        print(f"    {fit!r}: {tables[fit][0]!r},")
    print("}")
    print("WEIGHT = {")
    for fit in FIT.FITS:
        print(f"    {fit!r}: (")
        for rows in tables[fit][1]:
            print("        (" + ",\n         ".join(repr(r) for r in rows) + "),")
        print("    ),")
    print("}")
    if args.report:
        report(cases)


if __name__ == "__main__":
    main()
