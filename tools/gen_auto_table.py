#!/usr/bin/env python3
"""Regenerate profiles/auto.py's error table from the Monte Carlo dataset (tests/data).

For every stress case (reduced albedo x eta, g = 0) it prints each model's energy-weighted shape
error against the MC (LUT-free closed forms + exact single scattering, 0.05-30 mfp), formatted as
the ``SHAPE_ERROR`` literal of profiles/auto.py. tests/test_profiles_auto.py checks they agree.
"""
import os
import sys
import warnings

if __name__ == "__main__":  # started as written (tools/gen_auto_table.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("numpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tests"))

import profiles                                   # noqa: E402
from reference import metrics as MT               # noqa: E402
from reference.montecarlo import load_dataset     # noqa: E402


def table():
    warnings.simplefilter("ignore", profiles.ValidityWarning)
    cases = [c for c in load_dataset() if c["kind"] == "stress" and c["g"] == 0.0]
    albedos = sorted({round(c["albedo"], 6) for c in cases})
    etas = sorted({round(c["eta"], 6) for c in cases})
    out = {}
    for key in profiles.MODELS + ("qd_near_source",):
        model, near = ("qd", True) if key == "qd_near_source" else (key, False)
        grid = []
        for eta in etas:
            row = []
            for a in albedos:
                c = next(c for c in cases if round(c["albedo"], 6) == a and round(c["eta"], 6) == eta)
                mc, _ = MT.mc_annulus_energy(c)
                energy = MT.model_annulus_energy(profiles, model, c, near_source=near)
                row.append(round(MT.shape_error(energy, mc, c["edges"]), 3))
            grid.append(row)
        out[key] = grid
    return albedos, etas, out


if __name__ == "__main__":
    albedos, etas, out = table()
    print(f"ALBEDOS = {tuple(albedos)}")
    print(f"ETAS = {tuple(etas)}")
    print("SHAPE_ERROR = {")
    for model, grid in out.items():
        print(f"    {model!r}: (")
        for row in grid:
            print(f"        {tuple(row)},")
        print("    ),")
    print("}")
