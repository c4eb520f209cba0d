"""Oblique incidence (profiles/oblique.py) against closed forms and the slab Monte Carlo, and its
use by the prepass gather (Oblique Light, docs/accuracy.md §8)."""
import math

import numpy as np
import pytest

from core import prepass_math as pm
from core.prepass_gather import ComponentGather
from profiles import oblique as O
from profiles.fresnel import exit_normalisation, fresnel_reflectance
from tests.reference.slab_mc import simulate_slab

MUS = (0.231, 0.5, 0.769)


def test_isotropic_single_scattering_is_chandrasekhars_closed_form():
    """g = 0, eta = 1: R_s(mu0) / alpha = (1 - mu0 ln((1 + mu0) / mu0)) / 2, so the ratio to the normal
    beam is (1 - mu0 ln((1 + mu0)/mu0)) / (1 - ln 2): the quadrature to 1e-4."""
    mu = np.array([0.05, 0.1, 0.231, 0.5, 0.769, 1.0])
    exact = (1.0 - mu * np.log((1.0 + mu) / mu)) / (1.0 - math.log(2.0))
    model = O.factors("single", mu, 1.0, g=0.0)[:, 0]
    np.testing.assert_allclose(model, exact, rtol=2e-3)      # the table's linear interpolation in mu


@pytest.mark.parametrize("albedo, g", [(0.95, 0.8), (0.9, 0.5), (0.68, 0.0)])
def test_single_scattering_ratio_against_the_monte_carlo(albedo, g):
    """The Monte Carlo's order-1 tally under a beam at cosine mu0 over its normal beam's: the model
    is exact, so the tolerance is the Monte Carlo's noise (4 standard errors of a ratio of two
    binomial counts). Forward scattering (g 0.8) makes oblique light's single scattering 3 to 8
    times the normal beam's."""
    photons = 60_000
    normal = simulate_slab(albedo, 200.0, g=g, n_photons=photons, seed=31)
    for k, mu in enumerate((0.231, 0.5)):
        run = simulate_slab(albedo, 200.0, g=g, n_photons=photons, seed=32 + k, mu0=mu)
        ratio = run["R_single"] / normal["R_single"]
        se = ratio * math.sqrt(1.0 / (run["R_single"] * photons) + 1.0 / (normal["R_single"] * photons))
        model = O.factors("single", [mu], 1.0, g=g)[0, 0]
        assert abs(model - ratio) < 4 * se + 0.01 * ratio, (albedo, g, mu, model, ratio, se)


@pytest.mark.parametrize("albedo", [0.6779, 0.9585, 0.9901])
def test_multiple_scattering_ratio_against_the_monte_carlo(albedo):
    """Diffusion's extended source less its own single scattering against the Monte Carlo's
    multiple-scattering tally (eta = 1, g = 0): within 0.03 plus 4 standard errors (the accuracy
    docs/accuracy.md §8 states); it rises at low albedo and falls at high albedo, as the Monte Carlo."""
    photons = 60_000
    normal = simulate_slab(albedo, 200.0, n_photons=photons, seed=41)
    for k, mu in enumerate((0.231, 0.5)):
        run = simulate_slab(albedo, 200.0, n_photons=photons, seed=42 + k, mu0=mu)
        ratio = run["R_multiple"] / normal["R_multiple"]
        se = ratio * math.sqrt(1.0 / (run["R_multiple"] * photons) + 1.0 / (normal["R_multiple"] * photons))
        model = O.factors("multiple", [mu], 1.0, alpha_prime=[albedo])[0, 0]
        assert abs(model - ratio) < 0.03 + 4 * se, (albedo, mu, model, ratio, se)


def test_entry_is_fresnel_against_the_diffuse_transmittance():
    """The entry ratio averages to 1 over uniform light (its reference is the diffuse transmittance
    c = 1 - 2 C1(1/eta) the prepass's radiometry uses), is 1 at eta = 1, and at normal incidence is
    (1 - ((eta - 1)/(eta + 1))^2) / c."""
    x, w = np.polynomial.legendre.leggauss(200)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    for eta in (1.3, 1.5):
        assert abs(2.0 * np.sum(w * x * O.entry_ratio(eta, x)) - 1.0) < 2e-3
        normal = (1.0 - ((eta - 1.0) / (eta + 1.0)) ** 2) / exit_normalisation(eta)
        assert abs(float(O.entry_ratio(eta, 1.0)) - normal) < 1e-9
    np.testing.assert_allclose(O.entry_ratio(1.0, x), 1.0)
    # Snell: the inside cosine of grazing light at eta 1.3 is the critical angle's
    assert abs(float(O.inside_cosine(1.3, 0.0)) - math.sqrt(1.0 - 1.0 / 1.69)) < 1e-12
    assert float(fresnel_reflectance(1.3, O.inside_cosine(1.3, 1.0))) < 0.02


def test_diffuse_normalised_factors_average_to_one_under_uniform_light():
    x, w = np.polynomial.legendre.leggauss(64)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    for kind, kwargs in (("single", {"g": [0.0, 0.5, 0.8]}), ("multiple", {"alpha_prime": [0.5, 0.9, 0.999]})):
        for eta in (1.0, 1.4):
            f = O.factors(kind, x, eta, diffuse=True, **kwargs)
            np.testing.assert_allclose(2.0 * (w[:, None] * x[:, None] * f).sum(axis=0), 1.0, atol=3e-3)
            raw = O.factors(kind, x, eta, **kwargs)
            assert np.all(raw[-1] > 0.5) and np.all(np.isfinite(raw))


def test_bad_input_is_refused_by_name():
    with pytest.raises(ValueError, match="kind"):
        O.factors("diffusion", [0.5], 1.3, alpha_prime=[0.9])
    with pytest.raises(ValueError, match="alpha_prime"):
        O.factors("multiple", [0.5], 1.3)
    with pytest.raises(ValueError, match="alpha_prime"):
        O.factors("multiple", [0.5], 1.3, alpha_prime=[1.5])
    with pytest.raises(ValueError, match="g"):
        O.factors("single", [0.5], 1.3, g=1.0)
    with pytest.raises(ValueError, match="eta"):
        O.factors("single", [0.5], 0.0)
    with pytest.raises(ValueError, match="mu"):
        O.factors("single", [float("nan")], 1.3)


def test_incidence_cosine_from_the_two_bakes():
    """B / 2T: a sun at 60 degrees bakes B = E cos / pi and T = E / 2 pi, so 0.5; unlit samples 1."""
    e = 3.0
    b = np.array([[e * 0.5 / math.pi] * 3, [0.0, 0.0, 0.0], [0.1, 0.1, 0.1]])
    t = np.array([[e / (2 * math.pi)] * 3, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(pm.incidence_cosine(b, t), [[0.5] * 3, [1.0] * 3, [1.0] * 3])


def test_the_gather_raises_each_tables_light_by_its_factor():
    """A uniformly lit flat lattice at one incidence: each component is the gather without the
    correction times its table's factor (linear in the power; the energy cap is the geometry's)."""
    import profiles
    n = 41
    spacing = 0.5e-3
    g = (np.arange(n) - n // 2) * spacing
    x, y = np.meshgrid(g, g)
    pos = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], axis=1)
    areas = np.full(n * n, spacing ** 2)
    light = np.full((n * n, 3), 0.3)
    sides = np.zeros(n * n, np.int8)
    sa, ssp, eta, gg = np.array([30.0, 150.0, 450.0]), np.array([800.0, 900.0, 1000.0]), 1.3, 0.6
    luts = {"sss1": profiles.bake_lut("qd", sa, ssp, eta),
            "sss1_single": profiles.bake_lut("single", sa, ssp, eta, g=gg)}
    media = {"sss1": (sa, ssp, eta), "sss1_single": (sa, ssp, eta, np.full(3, gg))}
    mu = 0.4
    centre = [n * n // 2]

    def run(**kwargs):
        gather = ComponentGather(pos, areas, light, sides, pos[centre], luts, ["sss1_front", "sss1_single"],
                                 media=media, **kwargs)
        for _ in gather.steps():
            pass
        return gather

    plain = run()
    tilted = run(incidence=np.full((n * n, 3), mu))
    artist = run(incidence=np.full((n * n, 3), mu), incidence_diffuse=["sss1", "sss1_single"])
    alpha_prime = ssp / (sa + ssp)
    ms = np.array([O.factors("multiple", [mu], eta, alpha_prime=[a])[0, 0] for a in alpha_prime])
    ss = O.factors("single", [mu], eta, g=gg)[0, 0]
    np.testing.assert_allclose(tilted.results["sss1_front"] / plain.results["sss1_front"], ms[None], rtol=1e-5)
    np.testing.assert_allclose(tilted.results["sss1_single"] / plain.results["sss1_single"], ss, rtol=1e-5)
    ms_d = np.array([O.factors("multiple", [mu], eta, alpha_prime=[a], diffuse=True)[0, 0] for a in alpha_prime])
    np.testing.assert_allclose(artist.results["sss1_front"] / plain.results["sss1_front"], ms_d[None], rtol=1e-5)
    assert set(tilted.info["oblique_factor"]) == {"sss1", "sss1_single"}


def test_light_groups_shares_make_the_whole_the_sum_of_its_parts():
    """Two groups and the rest: the whole light's factor is the share-weighted factors, so the
    whole light's oblique power is the groups' and the rest's oblique powers summed exactly."""
    rng = np.random.default_rng(5)
    b1, b2, rest = (rng.uniform(0.1, 1.0, (50, 3)) for _ in range(3))
    mu = [rng.uniform(0.1, 1.0, (50, 1)) * np.ones((1, 3)) for _ in range(3)]
    t = [b / (2 * m) for b, m in zip((b1, b2, rest), mu)]
    shares = pm.incidence_shares(b1 + b2 + rest, t[0] + t[1] + t[2], [(b1, t[0]), (b2, t[1])])
    assert len(shares) == 3
    np.testing.assert_allclose(sum(s for s, _ in shares), 1.0)
    for (share, cosine), m in zip(shares, mu):
        np.testing.assert_allclose(cosine, m)
    f = lambda m: O.factors("single", m[:, 0], 1.3, g=0.5)[:, 0]       # noqa: E731
    whole = (b1 + b2 + rest)[:, 0] * sum(s[:, 0] * f(c) for s, c in shares)
    np.testing.assert_allclose(whole, b1[:, 0] * f(mu[0]) + b2[:, 0] * f(mu[1]) + rest[:, 0] * f(mu[2]), rtol=1e-12)
    # no groups: the one light
    (share, cosine), = pm.incidence_shares(b1, t[0], [])
    np.testing.assert_allclose(share, 1.0)
    np.testing.assert_allclose(cosine, mu[0])
