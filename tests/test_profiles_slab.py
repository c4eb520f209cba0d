"""profiles.slab (what a part of finite thickness reflects and transmits) against the finite-slab
Monte Carlo (tests/reference/slab_mc.py, an independent code) and against what is exact.

Tolerances. The single-scattering ratios are closed-form integrals of the same transport the
Monte Carlo simulates: 4 standard errors of the tallies. The multiple-scattering ratios come from
diffusion (the extended-source multipole less single scattering), whose error grows with
absorption: 0.04 of the semi-infinite reflectance for albedo >= 0.7 (the diffusion error of the
semi-infinite profiles at those albedos is of the same order, docs/physics.md), 4 standard
errors on top.
"""
import math

import numpy as np
import pytest

from profiles import slab

pytest.importorskip("numba")

from tests.reference.slab_mc import simulate_slab  # noqa: E402

N = 60_000


def _ratio_se(x, y, se_x, se_y):
    return abs(x / y) * math.sqrt((se_x / max(x, 1e-12)) ** 2 + (se_y / y) ** 2)


def _tally_se(p, n=N):
    return math.sqrt(max(p * (1.0 - p), 1e-12) / n)


def test_thick_parts_are_the_semi_infinite_medium():
    f_R, f_T = slab.slab_factors([0.03, 0.2], [1.0, 0.8], 1.3, np.array([np.inf, 1e6]))
    assert np.all(f_R == 1.0) and np.all(f_T == 0.0)
    f_R, f_T = slab.slab_factors([0.03, 0.2], [1.0, 0.8], 1.3, np.array([400.0]))   # ~ 400 mfp
    assert np.allclose(f_R, 1.0, atol=1e-6) and np.allclose(f_T, 0.0, atol=1e-6)


@pytest.mark.parametrize("tau", [0.3, 1.0, 5.0, 40.0])
def test_without_absorption_the_diffusion_totals_conserve_energy(tau):
    """sigma_a = 0: every photon that interacts leaves on one side or the other, R + T = 1 - e^-tau."""
    R, T = slab.slab_totals(0.0, 1.0, 1.0, np.array([tau]))
    assert abs(float(R[0, 0] + T[0, 0]) - (1.0 - math.exp(-tau))) < 1e-9


@pytest.mark.parametrize("albedo", [0.99, 0.9, 0.7])
def test_multiple_scattering_ratios_match_the_slab_monte_carlo(albedo):
    semi = simulate_slab(albedo, 300.0, n_photons=2 * N, seed=11)
    taus = np.array([0.5, 1.0, 2.0, 4.0, 8.0])
    f_R, f_T = slab.slab_factors(1.0 - albedo, albedo, 1.0, taus)
    for k, tau in enumerate(taus):
        mc = simulate_slab(albedo, tau, n_photons=N, seed=12 + k)
        r = mc["R_multiple"] / semi["R_multiple"]
        t = mc["T_multiple"] / semi["R_multiple"]
        se_r = _ratio_se(mc["R_multiple"], semi["R_multiple"], _tally_se(mc["R_multiple"]),
                         _tally_se(semi["R_multiple"], 2 * N))
        se_t = _ratio_se(mc["T_multiple"], semi["R_multiple"], _tally_se(mc["T_multiple"]),
                         _tally_se(semi["R_multiple"], 2 * N))
        assert abs(f_R[k, 0] - r) <= 0.04 + 4 * se_r, (albedo, tau, f_R[k, 0], r)
        assert abs(f_T[k, 0] - t) <= 0.04 + 4 * se_t, (albedo, tau, f_T[k, 0], t)


@pytest.mark.parametrize("albedo, g", [(0.99, 0.0), (0.9, 0.0), (0.95, 0.8)])
def test_single_scattering_ratios_match_the_slab_monte_carlo(albedo, g):
    semi = simulate_slab(albedo, 300.0, g=g, n_photons=2 * N, seed=21)
    taus = np.array([0.25, 0.6, 2.0])
    # the table's medium: sigma_s' = (1 - g) sigma_s, sigma_t = 1
    f_R, f_T = slab.single_slab_factors(1.0 - albedo, albedo * (1.0 - g), g, taus)
    for k, tau in enumerate(taus):
        mc = simulate_slab(albedo, tau, g=g, n_photons=N, seed=22 + k)
        r, t = mc["R_single"] / semi["R_single"], mc["T_single"] / semi["R_single"]
        se_r = _ratio_se(mc["R_single"], semi["R_single"], _tally_se(mc["R_single"]), _tally_se(semi["R_single"], 2 * N))
        se_t = _ratio_se(mc["T_single"], semi["R_single"], _tally_se(mc["T_single"]), _tally_se(semi["R_single"], 2 * N))
        assert abs(f_R[k, 0] - r) <= 4 * se_r + 1e-3, (tau, f_R[k, 0], r)
        assert abs(f_T[k, 0] - t) <= 4 * se_t + 1e-3, (tau, f_T[k, 0], t)


def test_the_tables_interpolate_the_direct_sums():
    d = np.geomspace(0.01, 50.0, 37)
    f_R, f_T = slab.slab_factors([0.032, 0.17, 0.48], [0.74, 0.88, 1.01], 1.0, d)
    R, T = slab.slab_totals([0.032, 0.17, 0.48], [0.74, 0.88, 1.01], 1.0, np.append(d, np.inf))
    # slab_totals is all orders; the factors are multiple scattering: compare their shapes only where
    # single scattering is small (thick), and the interpolation everywhere against a direct table
    direct = [slab._multiple_optical(a, s, z, np.append(d * st, np.inf)) for a, s, z, st in
              zip(*slab._optical([0.032, 0.17, 0.48], [0.74, 0.88, 1.01], 1.0)[1:], np.array([0.772, 1.05, 1.49]))]
    for c, (r, t) in enumerate(direct):
        assert np.allclose(f_R[:, c], np.minimum(r[:-1] / r[-1], 1.0), atol=2e-3)
        assert np.allclose(f_T[:, c], t[:-1] / r[-1], atol=2e-3)
    assert R.shape == (38, 3) and np.all(T[-1] == 0.0)


def test_thin_limit_brackets_the_transmission_fraction():
    sa, ssp = [0.032, 0.17, 0.48], [0.74, 0.88, 1.01]
    limit = slab.thin_limit(sa, ssp, 1.0, 1e-3)
    beyond = slab.slab_factors(sa, ssp, 1.0, limit * 1.001)[1]
    assert np.all(np.diag(beyond) <= 1e-3)
    within = slab.slab_factors(sa, ssp, 1.0, limit * 0.9)[1]
    assert np.all(np.diag(within) > 1e-3)


def test_bad_thickness_is_refused():
    with pytest.raises(ValueError, match="thickness"):
        slab.slab_factors(0.1, 1.0, 1.0, np.array([-1.0]))
    with pytest.raises(ValueError, match="thickness"):
        slab.slab_factors(0.1, 1.0, 1.0, np.array([np.nan]))
    with pytest.raises(ValueError, match="g"):
        slab.single_slab_factors(0.1, 1.0, 1.0, np.array([1.0]))


# -- the radial shapes (slab_profiles, shape_ratios) ------------------------------------------------

@pytest.mark.parametrize("d", [0.5, 2.0, 6.0])
def test_the_radial_profiles_integrate_to_the_slab_totals(d):
    """2 pi ∫ R(r) r dr and 2 pi ∫ T(r) r dr of the radial flux sums are the totals of the depth
    sums (slab_totals): the same multipole, summed two independent ways."""
    sigma_a, sigma_s_prime, eta = [0.01, 0.2], [1.0, 0.9], 1.3
    r = np.geomspace(1e-6, 400.0, 20001)
    R, T = slab.slab_profiles(sigma_a, sigma_s_prime, eta, d, r)
    R_tot, T_tot = slab.slab_totals(sigma_a, sigma_s_prime, eta, np.array([d]))
    def integrate(f):               # trapezoid rule in r
        g = 2.0 * np.pi * r[:, None] * f
        return (0.5 * (g[1:] + g[:-1]) * np.diff(r)[:, None]).sum(axis=0)
    assert np.allclose(integrate(R), R_tot[0], rtol=2e-3) and np.allclose(integrate(T), T_tot[0], rtol=2e-3)
    S_R, S_T = slab.shape_ratios(sigma_a, sigma_s_prime, eta, np.inf, r[::100])
    assert np.allclose(S_R, 1.0) and np.all(S_T == 0.0)


# Measured in the same comparison (tools/bench_accuracy.py --radial-shapes, docs/accuracy.md §6):
# the lit face's shape with S_R puts <= 1.8 % of the light in the wrong annuli at tau >= 2,
# the far face's multipole T(r) <= 12.2 % (tau = 1), <= 5.5 % from tau = 4; the semi-infinite shape 3-68 %.
@pytest.mark.parametrize("albedo, tau", [(0.99, 2.0), (0.99, 8.0), (0.9, 4.0)])
def test_a_slabs_radial_shapes_match_the_monte_carlo(albedo, tau):
    """The light's radial distribution on each face of a slab against the finite-slab Monte Carlo
    (multiple scattering, eta = 1, g = 0): the semi-infinite shape times S_R on the lit face, the
    multipole's T(r) on the far face. Tolerances: diffusion's shape error at these albedos (the
    semi-infinite profiles' is 1-3 % at albedo >= 0.9, docs/physics.md) and the tallies' noise
    (200 k photons, 32 annuli: under 1 %); the semi-infinite shape, which Thin Parts scales by the
    totals, must be clearly worse wherever it is off by more than the tolerance."""
    from tests.reference.metrics import SHAPE_EDGES as edges, misplaced
    mid = np.sqrt(np.maximum(edges[:-1], 0.01) * edges[1:])
    area = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    semi = simulate_slab(albedo, 300.0, n_photons=200_000, seed=31, edges=edges)["rd_multiple"]
    mc = simulate_slab(albedo, tau, n_photons=200_000, seed=32, edges=edges)
    S_R, _ = slab.shape_ratios([1.0 - albedo], [albedo], 1.0, tau, mid)
    T = slab.slab_profiles([1.0 - albedo], [albedo], 1.0, tau, mid)[1][:, 0]
    lit, lit_now = misplaced(semi * S_R[:, 0], mc["rd_multiple"], area), misplaced(semi, mc["rd_multiple"], area)
    far, far_now = misplaced(T, mc["td_multiple"], area), misplaced(semi, mc["td_multiple"], area)
    assert lit <= 0.03, (lit, lit_now)
    assert far <= (0.09 if tau < 4 else 0.05), (far, far_now)
    for new, now in ((lit, lit_now), (far, far_now)):
        assert now <= 0.03 or now >= 3.0 * new, (new, now)


@pytest.mark.parametrize("tau", [0.02, 0.3, 3.0, 40.0])
def test_radial_shapes_numba_kernel_equals_the_numpy_series(tau, monkeypatch):
    """The radial shapes' image series (profiles._kernels.slab_radial_kernel, used with numba) gives
    the numpy loop's R(r) and T(r) to 1e-7 of their peaks: both stop where a pair adds less than
    RADIAL_TOLERANCE, per radius (numba) or for all radii (numpy)."""
    r = np.concatenate([[0.0], np.geomspace(1e-3, 60.0, 80)])
    jitted = slab._radial_optical(0.93, 0.45, 0.71, tau, r)
    monkeypatch.setattr(slab, "HAVE_NUMBA", False)
    plain = slab._radial_optical(0.93, 0.45, 0.71, tau, r)
    for a, b in zip(jitted, plain):
        assert np.all(np.isfinite(a))
        assert np.max(np.abs(a - b)) <= 1e-7 * max(np.max(np.abs(b)), 1e-300), (tau, np.max(np.abs(a - b)))
