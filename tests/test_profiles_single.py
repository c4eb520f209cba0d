"""Single scattering against the defining integral over depth (PHYSICS.md §5, pbrt's BeamDiffusionSS)."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

import profiles
from test_profiles_fresnel import fresnel_textbook


def _hg(cos_theta, g):
    return (1 - g * g) / (4 * math.pi * (1 + g * g - 2 * g * cos_theta) ** 1.5)


def _direct(r, alpha, g, eta):
    """∫ sigma_s e^{-t} p(-t/d) e^{-d} (1 - Fr(t/d)) (t/d)/d^2 dt, sigma_t = 1."""
    def f(t):
        d = math.hypot(r, t)
        mu = t / d
        return alpha * math.exp(-t - d) * _hg(-mu, g) * (1 - fresnel_textbook(eta, mu)) * mu / d ** 2
    t_crit = r * math.sqrt(eta * eta - 1) if eta > 1 else 0.0     # shallower scattering is totally reflected
    return quad(f, t_crit, t_crit + 50 + r, limit=500, epsabs=0, epsrel=1e-11)[0]


@pytest.mark.parametrize("eta", [0.8, 1.0, 1.3, 1.5, 2.5])
@pytest.mark.parametrize("g", [0.0, 0.8, -0.5])
def test_profile_is_the_exact_integral(eta, g):
    alpha = 0.7
    r = np.array([1e-3, 0.05, 0.3, 1.0, 4.0, 15.0])
    got = profiles.rd_single(r, 1 - alpha, alpha, g, eta)
    ref = np.array([_direct(x, alpha, g, eta) for x in r])
    np.testing.assert_allclose(got, ref, rtol=1e-6)


@pytest.mark.parametrize("eta", [1.0, 1.3, 1.5])
@pytest.mark.parametrize("g", [0.0, 0.8])
def test_total_and_cumulative(eta, g):
    alpha = 0.6
    mu_c = math.sqrt(1 - 1 / eta ** 2) if eta > 1 else 0.0
    closed = alpha * 2 * math.pi * quad(lambda m: _hg(-m, g) * (1 - fresnel_textbook(eta, m)) * m / (1 + m),
                                        mu_c, 1, limit=200, epsrel=1e-12)[0]
    assert float(profiles.rd_single_total(1 - alpha, alpha, g, eta)) == pytest.approx(closed, rel=1e-8)
    big = float(profiles.single_cumulative(np.array([1e6]), 1 - alpha, alpha, g, eta)[0])
    assert big == pytest.approx(closed, rel=1e-8)
    # cumulative at a finite radius equals the integral of the profile
    R = 2.0
    f = lambda x: 2 * math.pi * x * float(profiles.rd_single(np.array([x]), 1 - alpha, alpha, g, eta)[0])
    part = quad(f, 0, 0.01, limit=200)[0] + quad(f, 0.01, R, limit=200)[0]
    assert float(profiles.single_cumulative(np.array([R]), 1 - alpha, alpha, g, eta)[0]) == pytest.approx(part, rel=1e-6)


def test_known_single_scattering_totals():
    """MC single-scattering totals at eta 1.3, g = 0 (PHYSICS §8d): 0.0378 @ 0.5, 0.0680 @ 0.9."""
    assert float(profiles.rd_single_total(0.5, 0.5, 0.0, 1.3)) == pytest.approx(0.0378, rel=0.01)
    assert float(profiles.rd_single_total(0.1, 0.9, 0.0, 1.3)) == pytest.approx(0.0680, rel=0.01)
    # index-matched, isotropic: alpha (1 - ln 2)/2
    assert float(profiles.rd_single_total(0.0, 1.0, 0.0, 1.0)) == pytest.approx((1 - math.log(2)) / 2, rel=1e-10)


def test_finite_at_the_origin_and_scaling():
    v = profiles.rd_single(np.array([0.0, 1e-9]), 0.1, 0.9, 0.0, 1.3)
    assert np.all(np.isfinite(v)) and np.all(v > 0)
    r = np.array([0.01, 0.5, 3.0])
    for k in (1e-3, 7.0, 1e4):
        np.testing.assert_allclose(profiles.rd_single(r / k, 0.1 * k, 0.9 * k, 0.3, 1.3),
                                   k * k * profiles.rd_single(r, 0.1, 0.9, 0.3, 1.3), rtol=1e-9)


def test_shapes_follow_the_contract():
    assert np.shape(profiles.rd_single(1.0, 0.1, 0.9, 0.0, 1.3)) == ()
    assert np.shape(profiles.rd_single([1.0, 2.0], [0.1, 0.2, 0.3], 0.9, 0.0, 1.3)) == (2, 3)
    assert np.shape(profiles.rd_single(np.ones((2, 4)), [0.1, 0.2, 0.3], 0.9, 0.0, 1.3)) == (2, 4, 3)
    for model in profiles.MODELS:
        assert np.shape(profiles.rd(model, 1.0, 0.1, 1.0, 1.3)) == ()
