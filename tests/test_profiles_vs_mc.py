"""The models against the project's own Monte Carlo reference (tests/data, tools/gen_reference_data.py).

Profiles are compared as annulus averages over 0.05-30 mfp with the energy-weighted shape error of
PHYSICS.md §10 (unit-energy-normalised, multiple + exact single scattering). Diffusion theory itself
limits how close a model can get: QD 1-8 %, better dipole 6-18 %, classical dipole 10-63 % were
measured independently (PHYSICS §10); the issue asks QD + single scattering to reach 10 %.
"""
import warnings

import numpy as np
import pytest

import profiles
from reference import metrics as MT
from reference.montecarlo import load_dataset

CASES = load_dataset()
JENSEN = [c for c in CASES if c["kind"] == "jensen" and c["g"] == 0.0]


def _errors(model, case):
    mc, _ = MT.mc_annulus_energy(case)
    me = MT.model_annulus_energy(profiles, model, case)
    return MT.shape_error(me, mc, case["edges"]), MT.absolute_error(me, mc, case["edges"])


def _mc_noise(case):
    """Energy-weighted relative MC standard error over the compared annuli (the noise floor)."""
    e = case["edges"]
    area = np.pi * (e[1:] ** 2 - e[:-1] ** 2)
    inside = (e[:-1] >= 0.05 * 0.999) & (e[1:] <= 30 * 1.001)
    energy = (case["rd_single"] + case["rd_multiple"]) * area
    se = np.hypot(case["se_single"], case["se_multiple"]) * area
    return float(np.sum(se[inside]) / energy[inside].sum())


def test_dataset_covers_the_jensen_materials():
    names = {c["material"] for c in JENSEN}
    assert len(names) >= 11 and len(JENSEN) >= 33
    assert all(_mc_noise(c) < 0.03 for c in JENSEN)       # MC noise stays well below the 10 % asked of QD


@pytest.mark.parametrize("case", JENSEN, ids=lambda c: c["name"])
def test_qd_plus_single_scattering_within_ten_percent(case):
    shape, _ = _errors("qd", case)
    assert shape <= 0.10


def test_model_ranking_matches_the_physics():
    """QD beats the better dipole, which beats the classical dipole, on the Jensen materials."""
    med = {m: np.median([_errors(m, c)[0] for c in JENSEN]) for m in profiles.MODELS}
    assert med["qd"] < med["better_dipole"] < med["dipole"]
    assert med["qd"] < 0.08 and med["better_dipole"] < 0.18


@pytest.mark.parametrize("case", [c for c in CASES if c["kind"] == "stress" and c["albedo"] >= 0.9],
                         ids=lambda c: c["name"])
def test_high_albedo_stress_cases(case):
    """Where diffusion is valid (alpha' >= 0.9, eta 1-1.5) QD + SS stays within 10 % in shape."""
    assert _errors("qd", case)[0] <= 0.10


def test_single_scattering_matches_mc_order_one():
    """Exact single scattering against the MC's order-1 tally (an independent check of single.py)."""
    for c in CASES:
        if c["albedo"] < 0.05:
            continue
        sigma_s, sa = c["albedo"], max(0.0, 1.0 - c["albedo"])    # sigma_t = 1 units, g != 0 included
        total = float(profiles.rd_single_total(sa, sigma_s, c["g"], c["eta"]))
        assert total == pytest.approx(c["total_single"], abs=4 * c["se_total_single"] + 1e-4)
        e = c["edges"]
        area = np.pi * (e[1:] ** 2 - e[:-1] ** 2)
        model = np.diff(profiles.single_cumulative(e, sa, sigma_s, c["g"], c["eta"])) / area
        sel = (e[:-1] >= 0.05) & (e[1:] <= 5) & (c["rd_single"] > 0)
        z = (model[sel] - c["rd_single"][sel]) / np.maximum(c["se_single"][sel], 1e-12)
        assert np.sqrt(np.mean(z ** 2)) < 2.0             # consistent with MC noise, annulus by annulus


def test_diffusion_overestimates_multiple_scattering():
    """Known physics (PHYSICS §8d): every diffusion MS total is above the MC's MS total at alpha 0.9."""
    c = next(c for c in CASES if c["name"] == "stress_a0.9_eta1.3")
    for model in ("better_dipole", "qd"):
        total = float(profiles.rd_total(model, 0.1, 0.9, 1.3))
        assert total > c["total_multiple"]
