"""Stability matrix (issue 2): every model, inversion and LUT stays finite and physical everywhere.

albedo x eta x sigma_t' over 12 decades x r from 0 to 1e4 mean free paths. Outside a model's
validity the values are still finite and non-negative, and the model says so.
"""
import math
import time
import warnings

import numpy as np
import pytest

import profiles

ALBEDOS = [0.0, 1e-6, 0.01, 0.3, 0.5, 0.9, 0.99, 0.9999, 1.0]
ETAS = [1.0, 1.0001, 1.3, 1.5, 2.0, 2.5]
SIGMA_T = 10.0 ** np.arange(-6, 7)               # 13 values, 12 decades, one per channel
R_OPTICAL = np.array([0.0, 1e-6, 1e-3, 0.05, 1.0, 10.0, 100.0, 1e3, 1e4])


@pytest.mark.parametrize("eta", ETAS)
@pytest.mark.parametrize("albedo", ALBEDOS)
@pytest.mark.parametrize("model", profiles.MODELS)
def test_profiles_finite_and_physical(model, albedo, eta):
    sa, ssp = (1 - albedo) * SIGMA_T, albedo * SIGMA_T
    r = np.unique(np.outer(R_OPTICAL, 1 / SIGMA_T))      # every optical radius for every channel
    values = profiles.rd(model, r, sa, ssp, eta)
    assert values.shape == (r.size, SIGMA_T.size)
    assert np.all(np.isfinite(values)) and np.all(values >= 0)
    total = profiles.rd_total(model, sa, ssp, eta)
    assert np.all(np.isfinite(total)) and np.all(total >= 0) and np.all(total <= 1 + 1e-12)
    # scale invariance: the total does not depend on sigma_t'
    np.testing.assert_allclose(total, total[6], rtol=1e-9, atol=1e-15)
    cum = profiles.rd_cumulative(model, r, sa, ssp, eta)
    assert np.all(np.isfinite(cum)) and np.all(cum >= 0) and np.all(cum <= total * (1 + 1e-9) + 1e-15)
    single = profiles.rd_single(r, sa, ssp, 0.0, eta)
    assert np.all(np.isfinite(single)) and np.all(single >= 0)
    s_total = profiles.rd_single_total(sa, ssp, 0.0, eta)
    assert np.all(s_total >= 0) and np.all(s_total <= 0.5 * albedo + 1e-12)
    # Diffusion overestimates multiple scattering, so near alpha' = 1 diffusion + exact single scattering
    # exceeds 1 by up to the single-scattering total (~0.08-0.15; PHYSICS §8d). invert(include_single=True)
    # is the energy-conserving route; here we only bound it.
    assert np.all(total + s_total <= 1.16)
    flags = profiles.validity(model, sa, ssp, eta)
    if 0 < albedo < 0.3:
        assert any("diffusion is invalid" in f for f in flags)
    if albedo >= 0.9 and 1.0 <= eta <= 2.5:
        assert flags == []


@pytest.mark.parametrize("eta", ETAS)
@pytest.mark.parametrize("model", profiles.MODELS)
def test_inversion_finite(model, eta):
    albedo = np.array(ALBEDOS)
    for radius in (1e-6, 1.0, 1e6):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", profiles.ValidityWarning)
            sa, ssp = profiles.invert(model, albedo, radius, eta)
            sa1, ssp1 = profiles.invert(model, albedo, radius, eta, include_single=True)
        for a, s in ((sa, ssp), (sa1, ssp1)):
            assert np.all(np.isfinite(a)) and np.all(np.isfinite(s)) and np.all(a >= 0) and np.all(s >= 0)
            np.testing.assert_allclose(a + s, 1 / radius, rtol=1e-12)


def _bake_matrix():
    cases = []
    i = 0
    for model in profiles.MODELS + ("single",):
        for albedo in ALBEDOS:
            for eta in ETAS:
                cases.append((model, albedo, eta, float(SIGMA_T[i % SIGMA_T.size])))
                i += 1
    return cases


@pytest.mark.parametrize("model, albedo, eta, sigma_t", _bake_matrix())
def test_lut_bounded(model, albedo, eta, sigma_t):
    sa = (1 - albedo) * sigma_t * np.array([1.0, 0.5, 2.0])
    ssp = albedo * sigma_t * np.array([1.0, 0.5, 2.0])
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        lut = profiles.bake_lut(model, sa, ssp, eta, tolerance=1e-3)
    elapsed = time.perf_counter() - start
    assert elapsed < 5.0                                  # bounded, not a benchmark (those are in tools/)
    assert lut.n <= profiles.lut.N_MAX
    assert math.isfinite(lut.r_max) and lut.r_max > 0
    for arr in (lut.values, lut.cumulative, lut.total, lut.energy_left_out):
        assert np.all(np.isfinite(arr)) and np.all(arr >= 0)
    assert np.all(lut.total <= 1 + 1e-9)
    r = np.linspace(0, 2 * lut.r_max, 257)
    assert np.all(np.isfinite(lut(r))) and np.all(lut(r) >= 0)
    if model != "single" and 0 < albedo < 0.3:
        assert not lut.valid and any(issubclass(w.category, profiles.ValidityWarning) for w in caught)


def test_lut_over_wildly_different_channels_is_bounded_and_flagged():
    """Channels 12 decades apart cannot share one sqrt(r) grid at 1e-3: capped size, and it says so."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", profiles.ValidityWarning)
        lut = profiles.bake_lut("qd", [1e-7, 1e-1, 1e5], [1e-6, 1.0, 1e6], 1.3)
    assert lut.n <= profiles.lut.N_MAX
    assert np.all(np.isfinite(lut.values))
    assert not lut.valid


BAD = [("sigma_a", -1.0), ("sigma_a", float("nan")), ("sigma_a", float("inf")),
       ("sigma_s_prime", -0.1), ("sigma_s_prime", float("nan")), ("eta", 0.0), ("eta", -1.0),
       ("eta", float("nan")), ("model", "jensen")]


@pytest.mark.parametrize("name, value", BAD)
def test_invalid_input_names_the_argument(name, value):
    args = {"model": "qd", "sigma_a": 0.1, "sigma_s_prime": 1.0, "eta": 1.3}
    args[name] = value
    r = np.array([0.0, 1.0])
    with pytest.raises(ValueError, match=name):
        profiles.rd(args["model"], r, args["sigma_a"], args["sigma_s_prime"], args["eta"])
    with pytest.raises(ValueError, match=name):
        profiles.rd_total(args["model"], args["sigma_a"], args["sigma_s_prime"], args["eta"])
    with pytest.raises(ValueError, match=name):
        profiles.bake_lut(args["model"], args["sigma_a"], args["sigma_s_prime"], args["eta"])


@pytest.mark.parametrize("kwargs, name", [
    (dict(r=np.array([-1.0])), "r"), (dict(r=np.array([np.nan])), "r"), (dict(sigma_a=-1.0), "sigma_a"),
    (dict(sigma_s=np.inf), "sigma_s"), (dict(g=1.0), "g"), (dict(g=np.nan), "g"), (dict(eta=0.0), "eta"),
])
def test_invalid_single_scattering_input(kwargs, name):
    args = dict(r=np.array([0.5]), sigma_a=0.1, sigma_s=1.0, g=0.0, eta=1.3)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        profiles.rd_single(args["r"], args["sigma_a"], args["sigma_s"], args["g"], args["eta"])


@pytest.mark.parametrize("tolerance", [0.0, -1e-3, 0.9, float("nan")])
def test_invalid_tolerance(tolerance):
    with pytest.raises(ValueError, match="tolerance"):
        profiles.bake_lut("qd", 0.1, 1.0, 1.3, tolerance=tolerance)


def test_mismatched_channels_name_the_argument():
    with pytest.raises(ValueError, match="sigma_s_prime"):
        profiles.rd("qd", np.array([1.0]), [0.1, 0.2], [1.0, 1.0, 1.0], 1.3)
    with pytest.raises(ValueError, match="sigma_s_prime"):
        profiles.bake_lut("dipole", [0.1, 0.2], [1.0, 1.0, 1.0], 1.3)
