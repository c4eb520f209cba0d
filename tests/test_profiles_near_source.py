"""QD with the near-source correction kappa (profiles/near_source.py): exact, stable, and better vs MC."""
import math
import os
import sys
import warnings

import numpy as np
import pytest
from scipy.integrate import quad

import profiles
from profiles import near_source as NS
from profiles import near_source_fit as NSF
from reference import metrics as MT
from reference.montecarlo import load_dataset

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tools"))


def _kappa_profile(x, alpha, eta, scale=1.0, weight=1.0):
    """Extended-source better dipole with kappa = 1 - w e^{-2 s (d_r + z)} (pbrt BeamDiffusionMS: s = w = 1),
    by quad."""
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
        kappa = 1 - weight * math.exp(-2 * scale * (d1 + z))
        return alpha * alpha * math.exp(-z) * kappa * (c_phi * phi + c_e * flux)

    return quad(f, 0, 4 * x + 1, limit=400, epsrel=1e-11)[0] + quad(f, 4 * x + 1, np.inf, limit=400)[0]


@pytest.mark.parametrize("alpha", [0.5, 0.9, 0.999])
@pytest.mark.parametrize("eta", [1.0, 1.3, 1.5])
@pytest.mark.parametrize("g,fit", [(0.0, "shape"), (0.8, "shape"), (0.0, "total"), (0.8, "total")])
def test_corrected_profile_is_the_kappa_integral(alpha, eta, g, fit):
    """The profile is the extended source times kappa with the (scale, weight) measured for the medium,
    times the fit's energy factor (1 for "shape", capped by energy conservation) and, for "total",
    its radial residual c(sigma_t' r)."""
    x = np.geomspace(0.05, 20, 25)
    scale, weight = NSF.params(alpha, eta, g, fit)
    ref = float(profiles.models.near_source_energy([alpha], eta, g, fit)[0]) * \
        np.array([_kappa_profile(v, alpha, eta, scale, weight) for v in x])
    if fit == "total":
        ref = ref * NSF.residual_factor(x, NSF.residual(alpha, eta, g, fit))
    got = profiles.rd("qd", x, 1 - alpha, alpha, eta, near_source=fit, g=g)
    weight = ref * x * x
    # QD itself is within its bin tolerance of the continuous source; the correction adds no error
    assert float(np.sum(weight * np.abs(got / ref - 1)) / weight.sum()) < 2e-3


@pytest.mark.parametrize("alpha", [0.3, 0.9, 0.999])
@pytest.mark.parametrize("fit,g", [(True, 0.0), ("total", 0.0), ("total", 0.85)])
def test_total_and_cumulative_are_the_integral(alpha, fit, g):
    """The total and the cumulative are the profile's integral: the total fit's radial residual sits
    inside the cumulative's integral (a midpoint sum on a 1/32-decade grid) and its total."""
    sa, ssp = 1 - alpha, alpha
    f = lambda r: 2 * math.pi * r * float(profiles.rd("qd", np.array([r]), sa, ssp, 1.3, near_source=fit, g=g)[0])
    pieces = [quad(f, a, b, limit=400)[0] for a, b in ((0, 0.01), (0.01, 0.1), (0.1, 1), (1, 30), (30, 3000))]
    integral = sum(pieces)
    total = float(profiles.rd_total("qd", sa, ssp, 1.3, near_source=fit, g=g))
    assert integral == pytest.approx(total, rel=1e-4)
    cumulative = profiles.rd_cumulative("qd", np.array([0.1, 1.0, 30.0, 1e5]), sa, ssp, 1.3, near_source=fit, g=g)
    np.testing.assert_allclose(np.ravel(cumulative), np.cumsum(pieces)[1:], rtol=1e-4, atol=1e-4 * total)   # the LUT keeps 1e-3 of the total
    if fit != True:     # noqa: E712 (True is the "shape" fit)
        return
    plain = float(profiles.rd_total("qd", sa, ssp, 1.3))
    assert total <= plain                                              # kappa only removes energy
    if NSF.params(alpha, 1.3)[1] > 0:
        assert total < plain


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
@pytest.mark.parametrize("fit", [True, "shape", "total"])
def test_inversion_with_correction(eta, fit):
    albedo = np.array([0.0, 0.1, 0.5, 0.8, 0.95, 0.999])
    sa, ssp = profiles.invert("qd", albedo, 2.0, eta, include_single=True, near_source=fit)
    total = profiles.rd_total("qd", sa, ssp, eta, near_source=fit) + profiles.rd_single_total(sa, ssp, 0.0, eta)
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
        lut = profiles.bake_lut("qd", (1 - albedo) * np.ones(3), albedo * np.ones(3), eta, near_source="total")
    assert np.all(np.isfinite(lut.values)) and np.all(lut.values >= 0) and np.all(lut.total <= 1)


@pytest.mark.parametrize("model", ["dipole", "better_dipole"])
def test_only_for_qd(model):
    with pytest.raises(ValueError, match="near_source"):
        profiles.rd(model, np.array([1.0]), 0.1, 0.9, 1.3, near_source=True)
    with pytest.raises(ValueError, match="near_source"):
        profiles.bake_lut(model, 0.1, 0.9, 1.3, near_source=True)


def test_fit_table_is_what_the_monte_carlo_says():
    """The committed (scale, weight) tables are what tools/gen_near_source_fit.py chooses on the data."""
    import gen_near_source_fit as gen
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", profiles.ValidityWarning)
        tables = gen.table()
    for fit in NSF.FITS:
        assert tables[fit][0] == NSF.LOG2_SCALE[fit]
        assert tables[fit][1] == NSF.WEIGHT[fit]
    assert tables["total"][2] == NSF.ENERGY
    assert all(e == 1.0 for g in tables["shape"][2] for row in g for e in row)
    # the residual's least squares, rounded to 4 decimals: a last digit may differ with the BLAS
    np.testing.assert_allclose(np.array(gen.residual_table(tables)), np.array(NSF.RESIDUAL), atol=2e-4, rtol=0)


def _fit_errors(kinds):
    """[(case, alpha', errors)]: errors (4, 2) = (shape, absolute) error of QD alone, pbrt's kappa and
    the two fits, against the MC, for the dataset's cases of ``kinds``."""
    import gen_near_source_fit as gen
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", profiles.ValidityWarning)
        for c in load_dataset():
            if c["kind"] not in kinds:
                continue
            qd, single, mc = gen.parts(c)
            ap = gen.reduced(c)[4]
            e = [gen.errors(c, qd, single, mc, 0.0), gen.errors(c, qd, single, mc, gen.removed(c, 1.0, 1.0))]
            e += [gen.model_errors(c, fit) for fit in NSF.FITS]       # as the profiles evaluate them
            rows.append((c, ap, np.array(e)))
    return rows


HELD_OUT = ("holdout", "jensen", "aniso")      # none of them is a fit node
NOISE = 0.005                                   # the MC's noise on these metrics, with margin


def test_shape_fit_beats_pbrt_kappa_on_cases_it_was_not_chosen_on():
    """Hold-out MC cases (alpha', eta, g between the grid's nodes), the Jensen materials and the first
    anisotropic cases: the shape fit's shape error is better than pbrt's kappa as a rule, never worse
    by more than the MC's noise where diffusion holds (alpha' >= 0.5; at alpha' = 0.4, g = 0.65 the
    interpolated weight gives 4.4 % against 2.6 %), within the issue's 5 % worst channel where the
    similarity relation holds too (g <= 0.8), and within 6 % everywhere (g = 0.85, alpha' 0.4-0.6:
    5.5-5.8 %, pbrt 9.4-12.5 %)."""
    rows = _fit_errors(HELD_OUT)
    assert len(rows) >= 60
    pbrt, fit = np.array([r[2][1, 0] for r in rows]), np.array([r[2][2, 0] for r in rows])
    assert np.median(fit) <= np.median(pbrt) - NOISE
    worse = [(r[0]["name"], r[2][1, 0], r[2][2, 0]) for r in rows
             if r[1] >= 0.5 and r[2][2, 0] > r[2][1, 0] + NOISE]
    assert not worse, worse
    valid = np.array([r[1] >= 0.5 and r[0]["g"] <= 0.8 for r in rows])
    assert fit[valid].max() <= 0.05
    assert fit.max() <= 0.06


def test_total_fit_gets_the_total_right_without_losing_the_shape():
    """Physical input: the total fit's absolute error (the total included) is well below pbrt's kappa,
    in the median and the worst case, and its shape error no worse in the worst case; on the held-out
    cases within the issue's 5 % worst channel everywhere (g = 0.85, alpha' = 0.4: 3.7 %; 6.3 % before
    the radial residual), and 3.5 % where diffusion and the similarity relation hold (alpha' >= 0.5,
    g <= 0.8: 2.4 %; 4.3 % before)."""
    rows = _fit_errors(HELD_OUT)
    pbrt, fit = np.array([r[2][1] for r in rows]), np.array([r[2][3] for r in rows])
    assert np.median(fit[:, 1]) <= np.median(pbrt[:, 1]) - 2 * NOISE
    assert fit[:, 1].max() < pbrt[:, 1].max()
    assert fit[:, 0].max() <= pbrt[:, 0].max() + NOISE
    valid = np.array([r[1] >= 0.5 and r[0]["g"] <= 0.8 for r in rows])
    assert fit[valid, 1].max() <= 0.035
    assert fit[:, 1].max() <= 0.05


def test_energy_factor_gives_forward_scattering_media_their_total():
    """g > 0, physical input: the similarity relation leaves diffusion's multiple scattering short of
    the MC's (pbrt's kappa: absolute error 10.9 % in the median of the held-out cases); the total
    fit's energy factor (near_source_fit.ENERGY) and radial residual take it to under 4 % (1.3 %), and never makes a medium
    send back more light than enters it (a medium without absorption: all of it)."""
    rows = [r for r in _fit_errors(("holdout", "aniso")) if r[0]["g"] > 0]
    assert len(rows) >= 20
    assert np.median([r[2][3, 1] for r in rows]) <= 0.04
    assert np.median([r[2][1, 1] for r in rows]) >= 0.08
    for g in (0.5, 0.8, 0.9, 0.95):
        for eta in (1.0, 1.3, 1.5, 2.0):
            for a in (0.9, 0.999, 0.99999, 1.0):
                total = float(profiles.rd_total("qd", 1 - a, a, eta, near_source="total", g=g)) + \
                    float(profiles.rd_single_total(1 - a, a / (1 - g), g, eta))
                assert total <= 1.0 + 1e-9, (g, eta, a, total)
    assert NSF.energy(0.9, 1.3, 0.8, "shape") == 1.0 and NSF.energy(0.9, 1.3, 0.8, "total") > 1.1


def test_fit_helps_forward_scattering_media():
    """g >= 0.8 (physical input): pbrt's kappa removes the light too close to the source."""
    rows = [r for r in _fit_errors(("aniso", "holdout")) if r[0]["g"] >= 0.8]
    assert len(rows) >= 10
    assert np.median([r[2][2, 0] for r in rows]) <= np.median([r[2][1, 0] for r in rows]) - 2 * NOISE


def test_correction_is_per_channel():
    """Each channel gets its own (scale, weight): a three-channel profile is the three one-channel ones,
    and a channel whose measured weight is 0 is plain QD."""
    alpha = np.array([0.3, 0.9, 0.999])
    g = np.array([0.0, 0.8, 0.5])
    r = np.geomspace(0.01, 20, 40)
    both = profiles.rd("qd", r, 1 - alpha, alpha, 1.3, near_source=True, g=g)
    for c in range(3):
        one = profiles.rd("qd", r, 1 - alpha[c], alpha[c], 1.3, near_source=True, g=g[c])
        np.testing.assert_allclose(both[:, c], one.ravel(), rtol=1e-12)
    assert NSF.params(0.3, 1.3, 0.0)[1] == 0.0
    np.testing.assert_allclose(both[:, 0], profiles.rd("qd", r, 0.7, 0.3, 1.3), rtol=1e-12)
    assert np.all(both[:, 1] < profiles.rd("qd", r, 0.1, 0.9, 1.3))


def test_bad_g_and_parameters_are_refused():
    with pytest.raises(ValueError, match="g"):
        profiles.rd("qd", np.array([1.0]), 0.1, 0.9, 1.3, near_source=True, g=1.0)
    with pytest.raises(ValueError, match="g"):
        profiles.bake_lut("qd", [0.1, 0.1], [0.9, 0.9], 1.3, near_source=True, g=[0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="scale"):
        NS.removed_total(0.9, 1.3, 1e-3, 0.0, 1.0)
    with pytest.raises(ValueError, match="weight"):
        NS.removed_total(0.9, 1.3, 1e-3, 1.0, 1.5)
    with pytest.raises(ValueError, match="near_source"):
        profiles.rd("qd", np.array([1.0]), 0.1, 0.9, 1.3, near_source="both")


@pytest.mark.parametrize("channel", range(3))
def test_physical_total_against_an_independent_slab_monte_carlo(channel):
    """The skin medium of the truth scenes (accuracy.md §1; eta = 1, g = 0, physical input): the total
    fit's whole reflectance (multiple + single scattering) is the semi-infinite medium's within 2 %,
    checked against the finite-slab Monte Carlo at 300 mean free paths (tests/reference/slab_mc.py,
    which none of the tables were made from). Measured 0.4 / 0.7 / 1.4 % in R / G / B; 1.9 / 3.5 /
    4.1 % too bright before the radial residual (the energy factor cannot go below 1)."""
    from reference.slab_mc import simulate_slab
    sigma_s, sigma_a = (0.74, 0.88, 1.01)[channel], (0.032, 0.17, 0.48)[channel]
    mc = simulate_slab(sigma_s / (sigma_s + sigma_a), 300.0, 0.0, 1.0, n_photons=200_000, seed=11 + channel)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", profiles.ValidityWarning)
        model = float(profiles.rd_total("qd", sigma_a, sigma_s, 1.0, near_source="total")) + \
            float(profiles.rd_single_total(sigma_a, sigma_s, 0.0, 1.0))
    assert abs(model / mc["R"] - 1.0) <= 0.02 + 3 * mc["se_R"] / mc["R"]
