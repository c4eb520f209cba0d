"""Diffusion models: closed forms, limits, similarity and QD convergence (PHYSICS.md §2-§4, §8b.4)."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

import profiles
from profiles import models as M
from profiles import qd as Q

ALPHAS = [0.3, 0.5, 0.7, 0.9, 0.99, 0.999]


def _coefs(alpha, sigma_t=1.0):
    return (1.0 - alpha) * sigma_t, alpha * sigma_t


def _integral(model, alpha, eta, sigma_t=1.0):
    sa, ssp = _coefs(alpha, sigma_t)
    f = lambda r: 2 * math.pi * r * float(profiles.rd(model, np.array([r]), sa, ssp, eta)[0])
    scale = 1.0 / sigma_t
    edges = [0.0, 0.01 * scale, 0.1 * scale, 1 * scale, 10 * scale, 100 * scale, 1e3 * scale]
    total = sum(quad(f, a, b, limit=400, epsabs=0, epsrel=1e-11)[0] for a, b in zip(edges[:-1], edges[1:]))
    return total + quad(f, edges[-1], np.inf, limit=400)[0]


@pytest.mark.parametrize("model", ["dipole", "better_dipole", "qd"])
@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize("eta", [1.0, 1.3, 1.5])
def test_total_is_the_integral_of_the_profile(model, alpha, eta):
    sa, ssp = _coefs(alpha)
    total = float(profiles.rd_total(model, sa, ssp, eta))
    assert _integral(model, alpha, eta) == pytest.approx(total, rel=1e-6, abs=1e-9)
    # and the closed-form cumulative reaches it
    assert float(profiles.rd_cumulative(model, np.array([1e7]), sa, ssp, eta)[0]) == pytest.approx(total, rel=1e-5)


@pytest.mark.parametrize("alpha", ALPHAS + [1.0])
@pytest.mark.parametrize("eta", [1.0, 1.3, 1.5, 2.5])
def test_published_closed_form_totals(alpha, eta):
    sa, ssp = _coefs(alpha)
    # Jensen et al. 2001 (PHYSICS §2), with F_dr = 2 C1
    fdr = profiles.diffuse_reflectance(eta)
    A = (1 + fdr) / (1 - fdr)
    s = math.sqrt(3 * (1 - alpha))
    jensen = alpha / 2 * (1 + math.exp(-4.0 / 3.0 * A * s)) * math.exp(-s)
    assert float(profiles.rd_total("dipole", sa, ssp, eta)) == pytest.approx(jensen, rel=1e-10)
    # d'Eon 2012 better dipole (PHYSICS §3)
    c_phi, c_e, A = profiles.boundary_constants(eta)
    mu_hat = math.sqrt((1 - alpha) * (2 - alpha) / 3)
    x = math.exp(-4 * A * mu_hat)
    ratio = (1 - x) / mu_hat if mu_hat > 0 else 4 * A
    better = alpha ** 2 / 2 * math.exp(-math.sqrt(3 * (1 - alpha) / (2 - alpha))) * (c_e * (1 + x) + c_phi * ratio)
    assert float(profiles.rd_total("better_dipole", sa, ssp, eta)) == pytest.approx(better, rel=1e-10)
    # quantized diffusion keeps the energy of the continuous extended source (PHYSICS §4.7)
    D = (2 - alpha) / 3
    s_tr = math.sqrt((1 - alpha) / D)
    zb = 2 * A * D
    phi = (1 - math.exp(-2 * zb * s_tr)) / (2 * D * s_tr) if s_tr > 0 else zb / D
    cont = alpha ** 2 / (1 + s_tr) * (c_phi * phi + c_e * (1 + math.exp(-2 * zb * s_tr)) / 2)
    assert float(profiles.rd_total("qd", sa, ssp, eta)) == pytest.approx(cont, rel=1e-5)


def test_totals_against_reference_table():
    """PHYSICS §8d (eta 1.3, fit constants): Jensen 0.0745 @ 0.5, 0.2991 @ 0.9; better 0.2434 @ 0.9."""
    assert float(profiles.rd_total("dipole", *_coefs(0.5), 1.3)) == pytest.approx(0.0745, rel=5e-3)
    assert float(profiles.rd_total("dipole", *_coefs(0.9), 1.3)) == pytest.approx(0.2991, rel=5e-3)
    assert float(profiles.rd_total("better_dipole", *_coefs(0.9), 1.3)) == pytest.approx(0.2434, rel=5e-3)
    assert float(profiles.rd_total("better_dipole", *_coefs(0.99), 1.3)) == pytest.approx(0.6421, rel=5e-3)


@pytest.mark.parametrize("model", profiles.MODELS)
def test_unit_albedo_reflects_everything(model):
    assert float(profiles.rd_total(model, 0.0, 1.0, 1.3)) == pytest.approx(1.0, abs=1e-5)


def test_extrapolated_boundary_zero_fluence():
    """Image sources sit so that the fluence vanishes at z = -zb (PHYSICS §3, §4.3)."""
    for alpha in (0.5, 0.9, 0.999):
        sa, ssp = _coefs(alpha)
        _, c_phi, c_e, D, s, zr, zv = M._better_params(*M.coefficients(sa, ssp)[:3], np.float64(alpha), 1.3)
        zb = 2 * profiles.boundary_constants(1.3)[2] * D
        for r in (0.0, 0.3, 2.0):
            # fluence at height zb above the surface: real source at depth zr, image at depth -|zv|
            d_real = math.hypot(r, zr + zb)
            d_image = math.hypot(r, zv - zb)
            phi = (math.exp(-s * d_real) / d_real - math.exp(-s * d_image) / d_image) / (4 * math.pi * D)
            assert abs(phi) < 1e-14
        # QD: every Gaussian's real and image depth weights cancel at z = -zb
        v = np.geomspace(1e-3, 1e3, 20)
        real, _ = Q._qd_depth_weights(v, alpha, float(D), float(zb))       # source at z' seen from z = -zb
        image, _ = Q._qd_depth_weights(v, alpha, float(D), float(2 * zb - zb))
        np.testing.assert_allclose(real - image, 0.0, atol=1e-15)


@pytest.mark.parametrize("model", profiles.MODELS)
def test_similarity_scaling(model):
    """Rd(r; k sigma) = k^2 Rd(k r; sigma) (PHYSICS §0)."""
    sa, ssp = np.array([0.03, 0.2, 0.5]), np.array([0.7, 0.9, 1.0])
    r = np.array([0.0, 0.01, 0.3, 1.0, 4.0, 20.0])
    for k in (1e-4, 0.37, 12.0, 1e5):
        lhs = profiles.rd(model, r / k, k * sa, k * ssp, 1.3)
        rhs = k * k * profiles.rd(model, r, sa, ssp, 1.3)
        np.testing.assert_allclose(lhs, rhs, rtol=1e-9)


def test_broadcast_shapes():
    r = np.linspace(0, 5, 7)
    for model in profiles.MODELS:
        assert profiles.rd(model, r, [0.1, 0.2, 0.3], [1, 1, 1], 1.3).shape == (7, 3)
        assert profiles.rd(model, r, 0.1, 1.0, 1.3).shape == (7,)
        assert profiles.rd_total(model, [0.1, 0.2, 0.3], 1.0, 1.3).shape == (3,)


def _extended_source(r, alpha, eta):
    """Continuous extended-source better dipole, alpha' ∫ Q(z) [C_phi phi + C_E E] dz (PHYSICS §4.7)."""
    c_phi, c_e, A = profiles.boundary_constants(eta)
    D = (2 - alpha) / 3
    s = math.sqrt((1 - alpha) / D)
    zb = 2 * A * D

    def integrand(z):
        d1 = math.hypot(r, z)
        d2 = math.hypot(r, z + 2 * zb)
        phi = (math.exp(-s * d1) / d1 - math.exp(-s * d2) / d2) / (4 * math.pi * D)
        flux = (z * (1 + s * d1) * math.exp(-s * d1) / d1 ** 3
                + (z + 2 * zb) * (1 + s * d2) * math.exp(-s * d2) / d2 ** 3) / (4 * math.pi)
        return alpha * math.exp(-z) * (c_phi * phi + c_e * flux)

    pts = [r * 0.1, r, 3 * r] if r > 0 else None
    return alpha * quad(integrand, 0, np.inf, points=None, limit=400, epsrel=1e-10)[0] if pts is None else \
        alpha * (quad(integrand, 0, 10 * r + 1, points=pts, limit=400, epsrel=1e-10)[0]
                 + quad(integrand, 10 * r + 1, np.inf, limit=400)[0])


@pytest.mark.parametrize("alpha", [0.3, 0.9, 0.99])
def test_qd_converges_to_continuous_extended_source(alpha):
    r = np.geomspace(0.05, 30, 30)
    ref = np.array([_extended_source(x, alpha, 1.3) for x in r])
    weight = ref * r * r                                  # energy per log-radius
    errors = {}
    for tol in (0.3, 1e-2, 1e-3, 1e-4):
        Q.qd_gaussians.cache_clear()
        got = M.qd_rd(r, 1 - alpha, alpha, 1.3, tolerance=tol)
        errors[tol] = float(np.sum(weight * np.abs(got / ref - 1)) / weight.sum())
        # the bins are chosen so the shape error stays below the tolerance (mid-field, energy weighted)
        assert errors[tol] <= max(tol, 2e-5), errors
    assert errors[1e-4] < errors[1e-2] < errors[0.3]


def test_qd_golden_ratio_error_law():
    """The measured error model behind the bin choice: ~0.012 (ratio-1)^2 at the golden ratio."""
    r = np.geomspace(0.05, 30, 30)
    for alpha in (0.5, 0.9):
        ref = np.array([_extended_source(x, alpha, 1.3) for x in r])
        v, w = Q._qd_terms(alpha, 1.3, 1.618)
        got = np.sum(w[None] * np.exp(-r[:, None] ** 2 / (2 * v[None])) / (2 * math.pi * v[None]), axis=1)
        weight = ref * r * r
        err = float(np.sum(weight * np.abs(got / ref - 1)) / weight.sum())
        assert err <= 1.5 * Q.QD_SHAPE_ERROR_COEF * 0.618 ** 2
        assert err >= 0.3 * Q.QD_SHAPE_ERROR_COEF * 0.618 ** 2     # the law is not vacuous


def test_near_source_behaviour():
    """Point-source dipoles are finite at r = 0; QD's extended source rises like 1/r (PHYSICS §8a)."""
    sa, ssp = _coefs(0.9)
    for model in ("dipole", "better_dipole"):
        v0 = float(profiles.rd(model, np.array([0.0]), sa, ssp, 1.3)[0])
        assert np.isfinite(v0) and v0 > 0
    small = profiles.rd("qd", np.array([0.02, 0.04]), sa, ssp, 1.3)
    assert 1.6 < small[0] / small[1] < 2.2
