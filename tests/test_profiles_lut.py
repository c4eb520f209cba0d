"""Baked LUTs: range and resolution meet the tolerance, lookups are cheap and numba-callable."""
import math
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

import profiles
from profiles import MEASURED

MATERIALS = ["skin1", "marble", "ketchup", "wholemilk", "apple"]


def _exact(model, r, sa, ssp, eta):
    if model == "single":
        return profiles.rd_single(r, sa, ssp, 0.0, eta)
    return profiles.rd(model, r, sa, ssp, eta)


@pytest.mark.parametrize("model", profiles.MODELS + ("single",))
@pytest.mark.parametrize("name", MATERIALS)
@pytest.mark.parametrize("tolerance", [1e-2, 1e-3])
def test_lut_meets_its_tolerance(model, name, tolerance):
    m = MEASURED[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", profiles.ValidityWarning)
        lut = profiles.bake_lut(model, m["sigma_a"], m["sigma_s_prime"], m["eta"], tolerance=tolerance)
    total = lut.total
    lit = total > 1e-12
    # energy outside r_max is within the tolerance and is what the LUT reports
    assert np.all(lut.energy_left_out[lit] <= tolerance * total[lit] * (1 + 1e-6))
    # ... and r_max is not wastefully large: 10 % less radius leaves more than the tolerance out
    cum = lut.energy_within(np.array([0.9 * lut.r_max]))[0]
    assert np.any((total - cum)[lit] > tolerance * total[lit])
    # interpolation error, measured independently on a random fine set of radii (Monte Carlo in r)
    rng = np.random.default_rng(1)
    u = np.sort(rng.random(20000))
    r = lut.r_max * u * u
    err = 2 * math.pi * r[:, None] * np.abs(lut(r) - _exact(model, r, m["sigma_a"], m["sigma_s_prime"], m["eta"]))
    # ∫ 2 pi r |e| dr with r = r_max u^2, dr = 2 r_max u du, u ~ U(0, 1)
    l1 = np.mean(err * (2 * lut.r_max * u)[:, None], axis=0)
    assert np.all(l1[lit] <= 1.5 * tolerance * total[lit])
    assert lut.n <= profiles.lut.N_MAX


def test_lut_energy_within_matches_the_closed_form():
    m = MEASURED["skin1"]
    for model in profiles.MODELS:
        lut = profiles.bake_lut(model, m["sigma_a"], m["sigma_s_prime"], 1.3, tolerance=1e-3)
        r = np.array([0.0, 0.01, 0.1, 0.5, 2.0, 8.0])
        exact = profiles.rd_cumulative(model, r, m["sigma_a"], m["sigma_s_prime"], 1.3)
        np.testing.assert_allclose(lut.energy_within(r), exact, atol=1e-3 * lut.total.max())
        # beyond the table the whole energy
        np.testing.assert_allclose(lut.energy_within(np.array([10 * lut.r_max]))[0], lut.total)


def test_lookup_beyond_range_is_zero_and_nonnegative():
    lut = profiles.bake_lut("qd", [0.01, 0.1], [1.0, 1.0], 1.3)
    v = lut(np.array([0.0, lut.r_max * 0.999, lut.r_max * 1.001, 1e9]))
    assert np.all(v >= 0) and np.all(v[2:] == 0)
    assert lut(np.linspace(0, lut.r_max, 1000)).shape == (1000, 2)


def test_numba_and_numpy_lookups_agree():
    lut = profiles.bake_lut("better_dipole", [0.01, 0.1, 0.4], [1.0, 1.0, 1.0], 1.3)
    r = np.random.default_rng(0).random(5000) * lut.r_max * 1.1
    fast = lut(r)
    slow = profiles.lut._eval_numpy(lut.values, lut.r_max, r)
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-300)


@pytest.mark.skipif(not profiles.HAVE_NUMBA, reason="numba not importable here")
def test_lookup_is_callable_from_numba():
    import numba

    lut = profiles.bake_lut("dipole", [0.05], [1.0], 1.3)

    @numba.njit
    def total_over(values, scale, radii):
        acc = 0.0
        for r in radii:
            acc += profiles.lut_lookup(values, scale, r, 0)
        return acc

    radii = np.linspace(0, lut.r_max, 777)
    scale = (lut.n - 1) / math.sqrt(lut.r_max)
    assert total_over(lut.values, scale, radii) == pytest.approx(float(lut(radii)[:, 0].sum()), rel=1e-12)


def test_numpy_fallback_gives_the_same_lut():
    """Without numba (SWISS_SSS_NO_NUMBA=1) every LUT is the same to rounding."""
    code = ("import json, numpy as np, profiles; m = profiles.MEASURED['skin2'];"
            "out = {k: profiles.bake_lut(k, m['sigma_a'], m['sigma_s_prime'], 1.3).values.tolist()"
            " for k in ('qd', 'single', 'better_dipole')};"
            "print(json.dumps([profiles.HAVE_NUMBA, out]))")
    env = dict(os.environ, SWISS_SSS_NO_NUMBA="1", PYTHONPATH=os.path.dirname(os.path.dirname(__file__)))
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    import json
    have, values = json.loads(proc.stdout)
    assert have is False
    m = MEASURED["skin2"]
    for model, vals in values.items():
        here = profiles.bake_lut(model, m["sigma_a"], m["sigma_s_prime"], 1.3).values
        np.testing.assert_allclose(np.array(vals), here, rtol=1e-10, atol=1e-14)


def test_lut_image_rows_and_repr():
    lut = profiles.bake_lut("qd", [0.03, 0.2, 0.5], [0.7, 0.9, 1.0], 1.3)
    rows = lut.as_image_rows()
    assert rows.shape == (2, lut.n, 3) and rows.dtype == np.float32
    assert "qd" in repr(lut)
    assert lut.r[0] == 0 and lut.r[-1] == pytest.approx(lut.r_max)


def test_r_limit_caps_the_range_and_reports_the_energy():
    lut = profiles.bake_lut("qd", [0.001], [1.0], 1.3, r_limit=5.0)
    assert lut.r_max == 5.0
    assert lut.energy_left_out[0] > 1e-3 * lut.total[0]
    assert lut.energy_left_out[0] == pytest.approx(lut.total[0] - float(profiles.rd_cumulative(
        "qd", np.array([5.0]), 0.001, 1.0, 1.3)[0]), rel=1e-3)
