#!/usr/bin/env python3
"""Choose the near-source correction's (scale, weight) per (alpha', eta, g) against the Monte Carlo.

The correction is the family kappa = 1 - w exp(-2 s sigma_t' (d_r + z)) of profiles/near_source.py
(pbrt-v3: s = w = 1). For every fit case of the MC dataset (tests/data: kind "stress", g = 0, and
kind "aniso_grid", g > 0; never the "holdout" or Jensen cases) it evaluates QD + the correction +
exact single scattering on a grid of s (1/8 ... 4, steps of 2^(1/3)) x w (0 ... 1, steps of 0.01)
against the MC with the metrics of tests/reference/metrics.py, for two fits:

  shape  the energy-weighted shape error (unit-energy profiles): for input whose total is set by
         the albedo inversion (artist input), where only the shape is left to get right;
  total  the smallest shape + absolute error (the total included), for physical input, where the
         coefficients fix the total: diffusion overestimates it at g = 0 (PHYSICS.md §8d), which
         the correction lowers, and underestimates it at g > 0 (the similarity relation), which a
         correction that only removes light cannot mend: where the corrected multiple scattering
         is short of the MC's the node's energy factor (ENERGY, at the node's (scale, weight),
         never below 1) brings it to the MC's energy.

One scale per g (the one whose best weights give the smallest summed objective over that g's
nodes), one weight per node: s and w trade against each other (a weaker correction reaching
further looks like a stronger one closer), and a free (s, w) per node let noise pick points along
that valley that interpolate badly (hold-out worst shape error 7.3 % against 5.8 % with a scale per
g, a development comparison on the same data). Then the total fit's radial residual per node
(RESIDUAL, residual_node: log c on near_source_fit.RESIDUAL_KNOTS by a weighted, penalised least
squares of log(MC / model) per annulus out to 200 mfp). Prints the tables (LOG2_SCALE, WEIGHT,
ENERGY, RESIDUAL) as the literals of profiles/near_source_fit.py;
tests/test_profiles_near_source.py checks that the committed tables are what this prints.

--report then lists every case's errors with QD alone, pbrt's kappa and both fits (the fits through
the profiles themselves, profiles.models.qd_cumulative), hold-out cases included, and the medians
and worst cases per kind.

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


def errors(case, qd, single, mc, k, energy=1.0):
    """(shape error, absolute error) of (QD - k) * energy + single scattering against the MC."""
    total = np.maximum(qd - k, 0.0) * energy + single
    return MT.shape_error(total, mc, case["edges"]), MT.absolute_error(total, mc, case["edges"])


def energy_factor(case, qd, single, mc, k):
    """The factor on the corrected multiple scattering that gives the MC's energy over the compared
    range (metrics.R_RANGE), at least 1 (where diffusion has too much, the correction removes it):
    the "total" fit's ENERGY at a node."""
    e = case["edges"]
    inside = (e[:-1] >= MT.R_RANGE[0] * 0.999) & (e[1:] <= MT.R_RANGE[1] * 1.001)
    multiple = np.maximum(qd - k, 0.0)[inside].sum()
    return max(float((mc[inside].sum() - single[inside].sum()) / multiple), 1.0) if multiple > 0 else 1.0


def objective_grid(case, fit):
    """(the fit's objective over SCALES x WEIGHTS, the energy factor there: 1 for "shape")."""
    qd, single, mc = parts(case)
    grid = np.empty((SCALES.size, WEIGHTS.size))
    energy = np.ones_like(grid)
    for i, s in enumerate(SCALES):
        k = removed(case, float(s), 1.0)
        for j, w in enumerate(WEIGHTS):
            if fit == "shape":
                grid[i, j] = errors(case, qd, single, mc, w * k)[0]
            else:   # with the energy factor where diffusion is short of the MC
                energy[i, j] = round(energy_factor(case, qd, single, mc, w * k), 4)
                grid[i, j] = sum(errors(case, qd, single, mc, w * k, energy[i, j]))
    return grid, energy


def key(case):
    return round(reduced(case)[4], 6), round(case["eta"], 6), round(case["g"], 6)


def table(cases=None):
    """{fit: (LOG2_SCALE per g, WEIGHT per g, eta, alpha', ENERGY likewise)}: per fit one scale per
    g, the one whose best weights give the smallest summed objective over that g's nodes; then each
    node's best weight at that scale, and its energy factor there (1 for "shape")."""
    cases = [c for c in (cases or load_dataset()) if c["kind"] in FIT_KINDS]
    by_key = {key(c): c for c in cases}
    out = {}
    for fit in FIT.FITS:
        log2_scale, weight, energy = [], [], []
        for g in FIT.GS:
            grids = [[objective_grid(by_key[(a, eta, g)], fit) for a in FIT.ALBEDOS] for eta in FIT.ETAS]
            i = int(np.argmin(sum(gr.min(axis=1) for row in grids for gr, _ in row)))
            log2_scale.append(round(float(np.log2(SCALES[i])), 4))
            best = [[int(np.argmin(gr[i])) for gr, _ in row] for row in grids]
            weight.append(tuple(tuple(float(WEIGHTS[j]) for j in js) for js in best))
            energy.append(tuple(tuple(float(en[i, j]) for (_, en), j in zip(row, js))
                                for row, js in zip(grids, best)))
        out[fit] = (tuple(log2_scale), tuple(weight), tuple(energy))
    return out


RIDGE = 1e-3            # the residual's fit: pull towards c = 1 where the data say little
SMOOTH = 1e-2           # ... and its second differences over the knots (curvature)
NOISE_SCALE = 0.02      # an annulus whose MC relative error is 2 % counts half
FIT_R_MAX = 200.0       # mfp: the residual is fitted out to the MC's last annulus (the compared range
                        # ends at 30), so that the tail's light, and the total, are the MC's too


def residual_node(case, scale, weight, energy):
    """log c at near_source_fit.RESIDUAL_KNOTS for one fit node: the smooth radial factor that takes
    the total fit's multiple scattering (QD minus the node's correction, times its energy factor) to
    the Monte Carlo's (the MC's single scattering taken out, the model's is exact). A weighted least
    squares of log(MC / model) per annulus of the compared range (weights: the annulus's share of
    the light, lowered where the MC is noisy) on hat functions of log10(sigma_t' r), with a small
    ridge and curvature penalty; knots beyond the data (more than one knot outside the annuli's
    radii) are 0 (c = 1: diffusion's own tail, and its energy, where nothing was measured)."""
    qd, single, mc = parts(case)
    e = case["edges"]
    inside = (e[:-1] >= MT.R_RANGE[0] * 0.999) & (e[1:] <= FIT_R_MAX * 1.001)
    model = np.maximum(qd - removed(case, scale, weight), 0.0) * energy
    se = np.hypot(case["se_single"], case["se_multiple"]) * np.pi * np.diff(e ** 2)
    target = (mc - single)[inside]
    m = model[inside]
    ok = (target > 0) & (m > 0)
    u = np.log10(np.sqrt(e[:-1] * e[1:])[inside][ok] * reduced(case)[3])
    knots = np.array(FIT.RESIDUAL_KNOTS)
    free = np.flatnonzero((knots >= u.min() - 0.2501) & (knots <= u.max() + 0.2501))
    basis = np.zeros((u.size, knots.size))
    i = np.clip(np.searchsorted(knots, u, side="right") - 1, 0, knots.size - 2)
    f = np.clip((u - knots[i]) / (knots[i + 1] - knots[i]), 0.0, 1.0)
    basis[np.arange(u.size), i] = 1.0 - f
    basis[np.arange(u.size), i + 1] = f
    basis = basis[:, free]
    w = m[ok] / m[ok].sum() / (1.0 + (se[inside][ok] / target[ok] / NOISE_SCALE) ** 2)
    d2 = np.diff(np.eye(free.size), 2, axis=0)
    a = np.linalg.solve(basis.T @ (basis * w[:, None]) + RIDGE * np.eye(free.size) + SMOOTH * d2.T @ d2,
                        basis.T @ (w * np.log(target[ok] / m[ok])))
    log_c = np.zeros(knots.size)                                 # c = 1 beyond the fitted knots
    log_c[free] = a
    return tuple(round(float(v), 4) for v in log_c)


def residual_table(tables, cases=None):
    """RESIDUAL[g][eta][alpha']: residual_node at every fit node with the total fit's (scale, weight,
    energy) of ``tables`` (table())."""
    by_key = {key(c): c for c in (cases or load_dataset()) if c["kind"] in FIT_KINDS}
    log2_scale, weight, energy = tables["total"]
    return tuple(tuple(tuple(residual_node(by_key[(a, eta, g)], 2.0 ** log2_scale[ig], weight[ig][ie][ia],
                                           energy[ig][ie][ia])
                             for ia, a in enumerate(FIT.ALBEDOS))
                       for ie, eta in enumerate(FIT.ETAS))
                 for ig, g in enumerate(FIT.GS))


def model_errors(case, fit):
    """(shape, absolute) error against the MC of the profile as the profiles evaluate it (QD with the
    fit's correction, energy factor and, for "total", radial residual; exact single scattering)."""
    energy = MT.model_annulus_energy(profiles, "qd", case, near_source=fit)
    mc = MT.mc_annulus_energy(case)[0]
    return MT.shape_error(energy, mc, case["edges"]), MT.absolute_error(energy, mc, case["edges"])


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
        e += [model_errors(c, fit) for fit in FIT.FITS]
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
    print("ENERGY = (")
    for rows in tables["total"][2]:
        print("    (" + ",\n     ".join(repr(r) for r in rows) + "),")
    print(")")
    print("RESIDUAL = (")
    for rows in residual_table(tables, cases):
        print("    (" + ",\n     ".join("(" + ",\n      ".join(repr(r) for r in row) + ")" for row in rows) + "),")
    print(")")
    if args.report:
        report(cases)


if __name__ == "__main__":
    main()
