"""Fresnel terms: exact quadrature moments against an independent Fresnel formula and known limits."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

import profiles


def fresnel_textbook(eta, mu):
    """Unpolarised Fresnel reflectance from inside, written with the sine/tangent form (independent)."""
    if eta == 1.0:
        return 0.0
    theta_i = math.acos(min(1.0, mu))
    s = eta * math.sin(theta_i)
    if s >= 1.0:
        return 1.0
    theta_t = math.asin(s)
    if theta_i == 0.0:
        return ((eta - 1.0) / (eta + 1.0)) ** 2
    rs = math.sin(theta_i - theta_t) / math.sin(theta_i + theta_t)
    rp = math.tan(theta_i - theta_t) / math.tan(theta_i + theta_t)
    return 0.5 * (rs * rs + rp * rp)


@pytest.mark.parametrize("eta", [0.5, 0.8, 1.0, 1.0001, 1.1, 1.3, 1.5, 2.0, 2.5, 3.0])
def test_moments_match_independent_quadrature(eta):
    mu_c = math.sqrt(1 - 1 / eta ** 2) if eta > 1 else 0.0
    pts = [mu_c] if mu_c > 0 else None
    c1 = quad(lambda m: fresnel_textbook(eta, m) * m, 0, 1, points=pts, limit=200, epsabs=1e-13)[0]
    c2 = quad(lambda m: fresnel_textbook(eta, m) * m * m, 0, 1, points=pts, limit=200, epsabs=1e-13)[0]
    got = profiles.fresnel_moments(eta)
    assert got[0] == pytest.approx(c1, abs=1e-9)
    assert got[1] == pytest.approx(c2, abs=1e-9)


@pytest.mark.parametrize("mu", [0.0, 0.1, 0.5, 0.63, 0.64, 0.9, 1.0])
@pytest.mark.parametrize("eta", [0.7, 1.0, 1.3, 2.5])
def test_reflectance_matches_textbook_form(eta, mu):
    ref = fresnel_textbook(eta, mu) if mu > 0 else 1.0 if eta != 1.0 else 0.0
    assert float(profiles.fresnel_reflectance(eta, mu)) == pytest.approx(ref, abs=1e-12)


def test_index_matched_boundary_constants():
    c_phi, c_e, a = profiles.boundary_constants(1.0)
    assert (c_phi, c_e, a) == (0.25, 0.5, 1.0)
    assert profiles.diffuse_reflectance(1.0) == 0.0


def test_constants_continuous_through_eta_one():
    """The polynomial fits jump at eta = 1 (2C1 = 0.0043); the quadrature must not."""
    for eta in (1.0001, 0.9999):
        c_phi, c_e, a = profiles.boundary_constants(eta)
        assert abs(c_phi - 0.25) < 1e-3 and abs(c_e - 0.5) < 1e-3 and abs(a - 1.0) < 1e-3


def test_agrees_with_published_fit_where_the_fit_is_good():
    """d'Eon-Irving fits at eta = 1.3: 2C1 = 0.44529, 3C2 = 0.29745, |fit error| <= 0.003 (PHYSICS §1.1)."""
    c1, c2 = profiles.fresnel_moments(1.3)
    assert abs(2 * c1 - 0.44529) < 0.003
    assert abs(3 * c2 - 0.29745) < 0.005
    # Jensen's F_dr fit at 1.3 is 2C1 to 1e-3
    eta = 1.3
    assert abs(profiles.diffuse_reflectance(eta) - (-1.440 / eta ** 2 + 0.710 / eta + 0.668 + 0.0636 * eta)) < 2e-3


@pytest.mark.parametrize("eta", [1.0, 1.3, 1.5, 2.0, 2.5, 3.0])
def test_constants_physical_at_high_index(eta):
    c_phi, c_e, a = profiles.boundary_constants(eta)
    assert 0 < c_phi <= 0.25 and 0 < c_e <= 0.5 and a >= 1.0
    assert 0 < profiles.exit_normalisation(eta) <= 1.0


def test_exit_normalisation_value():
    """1 - 2 C1(1/1.3) = 0.93888 (PHYSICS §3, fit value; quadrature within the fit's 0.003)."""
    assert profiles.exit_normalisation(1.3) == pytest.approx(0.93888, abs=3e-3)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "x"])
def test_bad_eta_raises(bad):
    with pytest.raises(ValueError, match="eta"):
        profiles.fresnel_moments(bad)
