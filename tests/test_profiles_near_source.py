"""QD with the near-source correction kappa (profiles/near_source.py): exact, stable, and better vs MC."""
import math
import warnings

import numpy as np
import pytest
from scipy.integrate import quad

import profiles
from profiles import near_source as NS
from reference import metrics as MT
from reference.montecarlo import load_dataset


def _kappa_profile(x, alpha, eta):
    """Extended-source better dipole with kappa = 1 - e^{-2(d_r + z)} (pbrt BeamDiffusionMS), by quad."""
    c_phi, c_e, A = profiles.boundary_constants(eta)
    D = (2 - alpha) / 3
    s = math.sqrt((1 - alpha) / D)
    zb = 2 * A * D

    def f(z):
        d1 = math.hypot(x, z)
        zv = z + 2 * zb
        d2 = math.hypot(x, zv)
        phi = (math.exp(-s * d1) / d1 - math.exp(-s * d2) / d2) / (4 * math.pi * D)
        flux = (z * (1 + s * d1) * math.exp(-s * d1) / d1 ** 3 + zv * (1 + s * d2) * math.exp(-s * d2) / d2 ** 3) / (4 * math.pi)
        return alpha * alpha * math.exp(-z) * (1 - math.exp(-2 * (d1 + z))) * (c_phi * phi + c_e * flux)

    return quad(f, 0, 4 * x + 1, limit=400, epsrel=1e-11)[0] + quad(f, 4 * x + 1, np.inf, limit=400)[0]


@pytest.mark.parametrize("alpha", [0.5, 0.9, 0.999])
@pytest.mark.parametrize("eta", [1.0, 1.3, 1.5])
def test_corrected_profile_is_the_kappa_integral(alpha, eta):
    x = np.geomspace(0.05, 20, 25)
    ref = np.array([_kappa_profile(v, alpha, eta) for v in x])
    got = profiles.rd("qd", x, 1 - alpha, alpha, eta, near_source=True)
    weight = ref * x * x
    # QD itself is within its bin tolerance of the continuous source; the correction adds no error
    assert float(np.sum(weight * np.abs(got / ref - 1)) / weight.sum()) < 2e-3


@pytest.mark.parametrize("alpha", [0.3, 0.9, 0.999])
def test_total_and_cumulative_are_the_integral(alpha):
    sa, ssp = 1 - alpha, alpha
    f = lambda r: 2 * math.pi * r * float(profiles.rd("qd", np.array([r]), sa, ssp, 1.3, near_source=True)[0])
    integral = sum(quad(f, a, b, limit=400)[0] for a, b in ((0, 0.01), (0.01, 1), (1, 30), (30, 3000)))
    total = float(profiles.rd_total("qd", sa, ssp, 1.3, near_source=True))
    assert integral == pytest.approx(total, rel=1e-4)
    assert float(profiles.rd_cumulative("qd", np.array([1e5]), sa, ssp, 1.3, near_source=True)[0]) == \
        pytest.approx(total, rel=1e-4)
    assert total < float(profiles.rd_total("qd", sa, ssp, 1.3))      # kappa only removes energy


def test_delta_kernel_matches_numpy():
    x = np.geomspace(1e-4, 29, 300)
    c = NS._params(0.9, 1.3)
    slow = NS._delta_numpy(x, 0.9, *c)
    np.testing.assert_allclose(NS.delta(x, 0.9, 1.3), slow[0], rtol=1e-12)
    np.testing.assert_allclose(NS._both(x, 0.9, 1.3)[1], slow[1], rtol=1e-12)


def test_better_than_plain_qd_against_monte_carlo():
    cases = [c for c in load_dataset() if c["kind"] == "jensen" and c["g"] == 0.0]
    plain, corrected, plain_abs, corrected_abs = [], [], [], []
    for c in cases:
        mc, _ = MT.mc_annulus_energy(c)
        a = MT.model_annulus_energy(profiles, "qd", c)
        b = MT.model_annulus_energy(profiles, "qd", c, near_source=True)
        plain.append(MT.shape_error(a, mc, c["edges"]))
        corrected.append(MT.shape_error(b, mc, c["edges"]))
        plain_abs.append(MT.absolute_error(a, mc, c["edges"]))
        corrected_abs.append(MT.absolute_error(b, mc, c["edges"]))
    assert max(corrected) <= 0.10
    assert np.median(corrected) < 0.7 * np.median(plain)
    assert np.median(corrected_abs) < 0.7 * np.median(plain_abs)


@pytest.mark.parametrize("eta", [1.0, 1.3, 1.5, 2.5])
def test_inversion_with_correction(eta):
    albedo = np.array([0.0, 0.1, 0.5, 0.8, 0.95, 0.999])
    sa, ssp = profiles.invert("qd", albedo, 2.0, eta, include_single=True, near_source=True)
    total = profiles.rd_total("qd", sa, ssp, eta, near_source=True) + profiles.rd_single_total(sa, ssp, 0.0, eta)
    np.testing.assert_allclose(total, albedo, atol=1e-4)


def test_without_single_scattering_the_top_albedo_is_clamped_with_a_warning():
    """kappa removes energy even at alpha' = 1 (it is meant to be paired with single scattering)."""
    top = float(profiles.rd_total("qd", 0.0, 1.0, 1.3, near_source=True))
    assert 0.9 < top < 1.0
    with pytest.warns(profiles.ValidityWarning):
        sa, ssp = profiles.invert("qd", [0.999], 1.0, 1.3, near_source=True)
    assert ssp[0] == pytest.approx(1.0)


@pytest.mark.parametrize("albedo", [0.0, 1e-6, 0.01, 0.5, 0.99, 0.9999, 1.0])
@pytest.mark.parametrize("eta", [1.0, 1.0001, 2.5])
def test_stable(albedo, eta):
    sigma_t = np.array([1e-6, 1.0, 1e6])
    r = np.unique(np.outer([0.0, 1e-6, 0.01, 1.0, 100.0, 1e4], 1 / sigma_t))
    v = profiles.rd("qd", r, (1 - albedo) * sigma_t, albedo * sigma_t, eta, near_source=True)
    assert np.all(np.isfinite(v)) and np.all(v >= 0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", profiles.ValidityWarning)
        lut = profiles.bake_lut("qd", (1 - albedo) * np.ones(3), albedo * np.ones(3), eta, near_source=True)
    assert np.all(np.isfinite(lut.values)) and np.all(lut.values >= 0) and np.all(lut.total <= 1)


@pytest.mark.parametrize("model", ["dipole", "better_dipole"])
def test_only_for_qd(model):
    with pytest.raises(ValueError, match="near_source"):
        profiles.rd(model, np.array([1.0]), 0.1, 0.9, 1.3, near_source=True)
    with pytest.raises(ValueError, match="near_source"):
        profiles.bake_lut(model, 0.1, 0.9, 1.3, near_source=True)
