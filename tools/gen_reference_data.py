#!/usr/bin/env python3
"""Regenerate the Monte Carlo reference dataset tests/data/mc_profiles.{npz,json}.

Runs ``tests.reference.montecarlo.simulate`` (MCML-style random walk, Wang, Jacques & Zheng 1995;
see PHYSICS.md section 8b) for
  1. the Jensen et al. 2001 materials (PHYSICS.md section 7) per RGB channel, g = 0,
     albedo = alpha' = sigma_s'/(sigma_s' + sigma_a), eta = 1.3 (Marble: 1.5, PHYSICS.md section 10);
  2. stress cases alpha in {0.3, 0.5, 0.7, 0.9, 0.99, 0.999} x eta in {1.0, 1.3, 1.5}, g = 0;
  3. a few anisotropic (g != 0) cases at eta = 1.3;
  4. the anisotropic grid (kind "aniso_grid"): reduced albedo alpha' in STRESS_ALPHA x eta in STRESS_ETA x
     g in GRID_G, the data the near-source fit (profiles/near_source_fit.py, tools/gen_near_source_fit.py)
     is chosen on;
  5. hold-out cases (kind "holdout") between those grid points (alpha', eta and g none of the grid's),
     used only to check that fit, never to make it.
All runs are in sigma_t = 1 units (radii in mfp).

Deterministic: each case's seed is fixed from its name (crc32), and its photon count comes from a
seeded pilot run (steps per photon and relative spread of the per-photon total), rounded to two
significant digits.  The result is bit-identical for a given numba thread count -- in fact for
any thread count, because batches own their RNG streams.

Usage:  NUMBA_NUM_THREADS=2 .venv/bpy45/bin/python tools/gen_reference_data.py [--out DIR]
        [--budget-scale X]   (X scales the per-case step budget; 1 = the committed dataset)
"""
import argparse
import json
import os
import platform
import sys
import time
import zlib

if __name__ == "__main__":  # started as written (tools/gen_reference_data.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("numpy")

import numpy as np  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from tests.reference import montecarlo as mc  # noqa: E402

# Jensen et al. 2001 table (as transcribed in pbrt-v3 medium.cpp), mm^-1, (R, G, B)
JENSEN = {
    "Apple": ((2.29, 2.39, 1.97), (0.0030, 0.0034, 0.046)),
    "Chicken1": ((0.15, 0.21, 0.38), (0.015, 0.077, 0.19)),
    "Chicken2": ((0.19, 0.25, 0.32), (0.018, 0.088, 0.20)),
    "Cream": ((7.38, 5.47, 3.15), (0.0002, 0.0028, 0.0163)),
    "Ketchup": ((0.18, 0.07, 0.03), (0.061, 0.97, 1.45)),
    "Marble": ((2.19, 2.62, 3.00), (0.0021, 0.0041, 0.0071)),
    "Potato": ((0.68, 0.70, 0.55), (0.0024, 0.0090, 0.12)),
    "Skimmilk": ((0.70, 1.22, 1.90), (0.0014, 0.0025, 0.0142)),
    "Skin1": ((0.74, 0.88, 1.01), (0.032, 0.17, 0.48)),
    "Skin2": ((1.09, 1.59, 1.79), (0.013, 0.070, 0.145)),
    "Wholemilk": ((2.55, 3.21, 3.77), (0.0011, 0.0024, 0.014)),
}
JENSEN_ETA = {"Marble": 1.5}
STRESS_ALPHA = (0.3, 0.5, 0.7, 0.9, 0.99, 0.999)
STRESS_ETA = (1.0, 1.3, 1.5)
ANISO = ((0.9, 1.3, 0.8), (0.99, 1.3, 0.8), (0.95, 1.3, 0.5))  # (alpha, eta, g)
GRID_G = (0.5, 0.8, 0.9)
HOLDOUT_ALPHA = (0.4, 0.6, 0.8, 0.95, 0.995)      # reduced albedo alpha'
HOLDOUT_ETA = (1.2, 1.4)
HOLDOUT_G = (0.0, 0.65, 0.85)

STEPS_PER_CASE = 1.5e8      # free paths traced per case (about 5 s at 2 threads)
N_MIN = 50_000
N_MAX = 2_000_000
TARGET_REL_SE = 0.0025      # relative standard error of the total
N_PILOT = 4000
N_BATCHES = 64


def cases():
    out = []
    for mat, (ssp, sa) in JENSEN.items():
        for k, ch in enumerate("RGB"):
            out.append(dict(name=f"jensen_{mat}_{ch}", kind="jensen", material=mat, channel=ch,
                            sigma_s_prime=ssp[k], sigma_a=sa[k],
                            albedo=ssp[k] / (ssp[k] + sa[k]), eta=JENSEN_ETA.get(mat, 1.3), g=0.0))
    for eta in STRESS_ETA:
        for a in STRESS_ALPHA:
            out.append(dict(name=f"stress_a{a:g}_eta{eta:g}", kind="stress", material="", channel="",
                            sigma_s_prime=float("nan"), sigma_a=float("nan"),
                            albedo=a, eta=eta, g=0.0))
    for a, eta, g in ANISO:
        out.append(dict(name=f"aniso_a{a:g}_eta{eta:g}_g{g:g}", kind="aniso", material="", channel="",
                        sigma_s_prime=float("nan"), sigma_a=float("nan"),
                        albedo=a, eta=eta, g=g))
    grid = [("aniso_grid", ap, eta, g) for g in GRID_G for eta in STRESS_ETA for ap in STRESS_ALPHA]
    grid += [("holdout", ap, eta, g) for g in HOLDOUT_G for eta in HOLDOUT_ETA for ap in HOLDOUT_ALPHA]
    for kind, ap, eta, g in grid:
        # named by the reduced albedo; the walk takes the single-scattering albedo alpha (sigma_t = 1)
        out.append(dict(name=f"{kind}_ap{ap:g}_eta{eta:g}_g{g:g}", kind=kind, material="", channel="",
                        sigma_s_prime=float("nan"), sigma_a=float("nan"),
                        albedo=reduced_to_single(ap, g), eta=eta, g=g))
    return out


def reduced_to_single(alpha_prime, g):
    """alpha = sigma_s / sigma_t from alpha' = sigma_s (1 - g) / (sigma_a + sigma_s (1 - g))."""
    return alpha_prime / (1.0 - g + g * alpha_prime)


def budget(case):
    """Step budget factor: the grid and hold-out cases of forward-scattering media take 1/(1 - g) more
    free paths per reduced free path, so they get that many more steps (at most 8x), for a profile
    resolved like the isotropic cases' (mid-field annuli ~1-2 %) where the near-source fit reads it."""
    if case["kind"] in ("aniso_grid", "holdout"):
        return min(8.0, 1.0 / (1.0 - case["g"]))
    return 1.0


def round2(n):
    """Round up to two significant digits (robust against last-bit differences in the pilot)."""
    n = int(np.ceil(n))
    p = 10 ** max(int(np.floor(np.log10(max(n, 1)))) - 1, 0)
    return int(-(-n // p) * p)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(ROOT, "tests", "data"))
    ap.add_argument("--budget-scale", type=float, default=1.0)
    args = ap.parse_args()

    t_all = time.time()
    print(f"numba {mc.numba.__version__}, numpy {np.__version__}, python {platform.python_version()}, "
          f"threads {mc.numba.get_num_threads()}")
    t0 = time.time()
    mc.simulate(0.5, 1.3, n_photons=100, seed=0)  # compile (or load the numba cache)
    print(f"compile/load: {time.time() - t0:.1f} s")

    edges = mc.default_edges()
    cs = cases()
    results = []
    for i, c in enumerate(cs):
        seed = zlib.crc32(c["name"].encode()) & 0x7FFFFFFF
        t0 = time.time()
        pilot = mc.simulate(c["albedo"], c["eta"], c["g"], n_photons=N_PILOT, seed=seed ^ 0x5EED,
                            n_batches=N_BATCHES)
        spp = pilot["n_steps"] / N_PILOT
        cv = pilot["se_total"] * np.sqrt(N_PILOT) / pilot["total"]
        n_se = (cv / TARGET_REL_SE) ** 2
        n = round2(min(N_MAX, max(N_MIN, n_se, STEPS_PER_CASE * budget(c) * args.budget_scale / spp)))
        r = mc.simulate(c["albedo"], c["eta"], c["g"], n_photons=n, seed=seed, n_batches=N_BATCHES)
        dt = time.time() - t0
        r.update(c)
        r["seed"] = seed
        r["time_s"] = dt
        results.append(r)
        print(f"[{i + 1:2d}/{len(cs)}] {c['name']:28s} alpha={c['albedo']:.6f} eta={c['eta']:.1f} g={c['g']:.2f} "
              f"N={n:8d} steps/photon={spp:7.1f}  SS={r['total_single']:.5f}  MS={r['total_multiple']:.5f} "
              f"total={r['total']:.5f}+-{r['se_total']:.5f} ({100 * r['se_total'] / r['total']:.2f}%)  {dt:5.1f} s",
              flush=True)

    os.makedirs(args.out, exist_ok=True)
    arr = {"edges": edges}
    for k in ("rd_single", "rd_multiple", "se_single", "se_multiple"):
        arr[k] = np.array([r[k] for r in results])
    for k in ("total_single", "total_multiple", "total", "se_total_single", "se_total_multiple",
              "se_total", "overflow_single", "overflow_multiple", "se_overflow_single",
              "se_overflow_multiple", "albedo", "eta", "g", "sigma_s_prime", "sigma_a"):
        arr[k] = np.array([float(r[k]) for r in results])
    for k in ("n_photons", "seed", "n_batches"):
        arr[k] = np.array([int(r[k]) for r in results], dtype=np.int64)
    for k in ("name", "material", "channel", "kind"):
        arr[k] = np.array([r[k] for r in results], dtype="U32")
    npz = os.path.join(args.out, "mc_profiles.npz")
    np.savez_compressed(npz, **arr)

    total_time = time.time() - t_all
    meta = {
        "description": (
            "MCML-style Monte Carlo (Wang, Jacques & Zheng 1995) diffuse reflectance of a pencil beam "
            "normally incident on a semi-infinite homogeneous medium with a smooth dielectric boundary "
            "(eta = n_medium/n_outside, exact unpolarised Fresnel, partial reflection), per unit power "
            "entering the medium. sigma_t = 1: radii in mean free paths, Rd in 1/mfp^2. Henyey-Greenstein "
            "phase function, implicit capture, Russian roulette at 1e-4 with survival 0.1. rd_* are exact "
            "annulus averages W_i/(N pi (r_{i+1}^2 - r_i^2)) over [edges[i], edges[i+1]); single = "
            "scattering order 1, multiple = order >= 2; totals include the overflow beyond edges[-1]; "
            "se_* are standard errors from per-photon second moments. For Jensen materials albedo = "
            "alpha' = sigma_s'/(sigma_s'+sigma_a) (sigma values in mm^-1, g = 0), so r_mm = r_mfp / "
            "(sigma_s'+sigma_a) and Rd_mm = (sigma_s'+sigma_a)^2 Rd_mfp."),
        "generator": "tools/gen_reference_data.py (engine tests/reference/montecarlo.py)",
        "generation_time_s": round(total_time, 1),
        "numba_threads": mc.numba.get_num_threads(),
        "versions": {"python": platform.python_version(), "numpy": np.__version__,
                     "numba": mc.numba.__version__},
        "settings": {"steps_per_case": STEPS_PER_CASE * args.budget_scale, "n_min": N_MIN,
                     "n_max": N_MAX, "target_rel_se_total": TARGET_REL_SE, "n_pilot": N_PILOT,
                     "n_batches": N_BATCHES, "seed_rule": "crc32(name) & 0x7fffffff; pilot seed ^ 0x5eed"},
        "edges_mfp": edges.tolist(),
        "cases": [{k: (None if isinstance(r[k], float) and np.isnan(r[k]) else r[k])
                   for k in ("name", "kind", "material", "channel", "sigma_s_prime", "sigma_a",
                             "albedo", "eta", "g", "n_photons", "seed", "n_batches", "n_steps",
                             "total_single", "se_total_single", "total_multiple",
                             "se_total_multiple", "total", "se_total", "overflow_multiple")}
                  | {"time_s": round(r["time_s"], 2)}
                  for r in results],
    }
    with open(os.path.join(args.out, "mc_profiles.json"), "w") as f:
        json.dump(meta, f, indent=1)
    print(f"wrote {npz} ({os.path.getsize(npz) / 1024:.0f} KiB) and mc_profiles.json; "
          f"{len(results)} cases in {total_time:.1f} s")


if __name__ == "__main__":
    main()
