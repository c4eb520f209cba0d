"""The finite-slab Monte Carlo (tests/reference/slab_mc.py) against what is known exactly: the
unscattered beam exp(-tau), the single-scattering reflectance's closed form, zero albedo, the
semi-infinite walk (tests/reference/montecarlo.py) for a slab too thick to reach the far face, and
adding-doubling (iadpython, an independent method) for the slab's total R and T.
Tolerances: 4 standard errors of the tallies (a tally's weights lie in [0, 1], so its variance is
at most p(1 - p)/N)."""
import math
import warnings

import numpy as np
import pytest

pytest.importorskip("numba")

from tests.reference.montecarlo import simulate  # noqa: E402
from tests.reference.slab_mc import simulate_slab, single_scattering_reflectance  # noqa: E402

N = 100_000


def _se(p, n=N):
    return math.sqrt(max(p * (1.0 - p), 1e-12) / n)


@pytest.mark.parametrize("tau", [0.25, 1.0, 3.0])
def test_the_unscattered_beam_is_exp_minus_tau(tau):
    out = simulate_slab(0.8, tau, n_photons=N)
    exact = math.exp(-tau)
    assert abs(out["T_ballistic"] - exact) <= 4 * _se(exact), (out["T_ballistic"], exact)


@pytest.mark.parametrize("albedo, tau", [(0.5, 0.3), (0.9, 3.0)])
def test_single_scattering_reflectance_matches_its_closed_form(albedo, tau):
    out = simulate_slab(albedo, tau, g=0.0, n_photons=N)
    exact = single_scattering_reflectance(albedo, tau)
    assert abs(out["R_single"] - exact) <= 4 * _se(exact), (out["R_single"], exact)


def test_zero_albedo_only_lets_the_beam_through():
    out = simulate_slab(0.0, 1.5, n_photons=20_000)
    assert out["R"] == 0.0 and out["T_single"] == 0.0 and out["T_multiple"] == 0.0
    assert abs(out["T"] - math.exp(-1.5)) <= 4 * _se(math.exp(-1.5), 20_000)


def test_a_thick_slab_is_the_semi_infinite_medium():
    """Nothing reaches z = 60 mfp at albedo 0.9: the same walks as the semi-infinite code, the same bits."""
    slab = simulate_slab(0.9, 60.0, g=0.5, n_photons=50_000)
    semi = simulate(0.9, 1.0, 0.5, n_photons=50_000)
    assert slab["R"] == semi["total"] and slab["T"] == 0.0


def test_energy_and_determinism():
    import numba
    a = simulate_slab(0.95, 2.0, g=0.8, eta=1.4, n_photons=40_000, seed=7)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)                     # the same bits whatever the thread count
    try:
        b = simulate_slab(0.95, 2.0, g=0.8, eta=1.4, n_photons=40_000, seed=7)
    finally:
        numba.set_num_threads(threads)
    assert a["R"] == b["R"] and a["T"] == b["T"] and np.array_equal(a["rd"], b["rd"])
    assert 0.0 < a["R"] and 0.0 < a["T"] and a["R"] + a["T"] < 1.0       # some light is absorbed
    radial = np.sum(a["rd"] * np.pi * (a["edges"][1:] ** 2 - a["edges"][:-1] ** 2))
    assert radial <= a["R"] + 1e-12 and radial > 0.99 * a["R"]           # the profile holds the total
    with pytest.raises(ValueError):
        simulate_slab(0.5, 0.0)


@pytest.mark.parametrize("albedo, tau, g, eta", [(0.9, 1.0, 0.0, 1.0), (0.99, 5.0, 0.8, 1.0), (0.5, 0.3, 0.0, 1.0),
                                                  (0.95, 2.0, 0.5, 1.4)])
def test_slab_totals_match_adding_doubling(albedo, tau, g, eta):
    """Per power entering (the specular part rsp taken out of AD's totals); AD's own error is the
    spread between 16 and 24 quadrature points."""
    iad = pytest.importorskip("iadpython")
    rsp = ((eta - 1.0) / (eta + 1.0)) ** 2
    values = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for points in (16, 24):
            ur1, ut1, _uru, _utu = iad.Sample(a=albedo, b=tau, g=g, n=eta, n_above=1, n_below=1,
                                              quad_pts=points).rt()
            values[points] = ((float(ur1) - rsp) / (1.0 - rsp), float(ut1) / (1.0 - rsp))
    out = simulate_slab(albedo, tau, g=g, eta=eta, n_photons=N)
    for index, (key, se) in enumerate((("R", "se_R"), ("T", "se_T"))):
        spread = abs(values[16][index] - values[24][index])
        assert abs(out[key] - values[24][index]) <= 4 * out[se] + spread, (key, out[key], values)


@pytest.mark.parametrize("mu0", [0.5, 0.2588])
def test_an_oblique_beam_matches_the_closed_forms(mu0):
    """A beam at cosine mu0 (index-matched): the unscattered part exp(-tau/mu0) and Chandrasekhar's
    single-scattering reflectance; grazing light scatters back more (the profiles assume a normal
    beam: docs/accuracy.md §7)."""
    out = simulate_slab(0.9, 2.0, g=0.0, n_photons=N, mu0=mu0)
    ballistic = math.exp(-2.0 / mu0)
    assert abs(out["T_ballistic"] - ballistic) <= 4 * _se(ballistic), (out["T_ballistic"], ballistic)
    single = single_scattering_reflectance(0.9, 2.0, mu0=mu0)
    assert abs(out["R_single"] - single) <= 4 * _se(single), (out["R_single"], single)
    assert single > single_scattering_reflectance(0.9, 2.0)
    semi = single_scattering_reflectance(0.9, 1e6, mu0=mu0)
    assert semi == pytest.approx(0.45 * (1.0 - mu0 * math.log(1.0 + 1.0 / mu0)), rel=1e-6)
    normal = simulate_slab(0.9, 2.0, g=0.0, n_photons=N, mu0=1.0)
    assert normal["R"] == simulate_slab(0.9, 2.0, g=0.0, n_photons=N)["R"]     # mu0 = 1: the normal beam
    with pytest.raises(ValueError, match="mu0"):
        simulate_slab(0.9, 2.0, mu0=0.0)
