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


def test_smoothing_over_the_mesh_is_a_one_ring_mean_that_keeps_components_apart():
    """Two triangles sharing an edge and a lone triangle: one pass is each vertex's mean with its
    edge neighbours; a constant stays constant; the lone triangle never takes the others' values."""
    tris = np.array([[0, 1, 2], [1, 3, 2], [4, 5, 6]])
    edges = pm.mesh_edges(tris)
    assert sorted(map(tuple, edges)) == [(0, 1), (0, 2), (1, 2), (1, 3), (2, 3), (4, 5), (4, 6), (5, 6)]
    v = np.array([[1.0], [2.0], [3.0], [4.0], [10.0], [20.0], [30.0]])
    once = pm.smooth_over_mesh(v, edges, 1)
    np.testing.assert_allclose(once[:, 0], [(1 + 2 + 3) / 3, (1 + 2 + 3 + 4) / 4, (1 + 2 + 3 + 4) / 4,
                                            (2 + 3 + 4) / 3, 20, 20, 20])
    np.testing.assert_allclose(pm.smooth_over_mesh(np.full((7, 3), 0.7), edges, 3), 0.7)
    many = pm.smooth_over_mesh(v, edges, 200)
    np.testing.assert_allclose(many[4:, 0], 20.0)
    assert np.all((many[:4, 0] > 1.0) & (many[:4, 0] < 4.0))
    np.testing.assert_array_equal(pm.smooth_over_mesh(v, edges, 0), v)


def test_incidence_cosine_of_smoothed_bakes_is_the_ratio_of_neighbourhood_sums():
    """Where a noisy T is smoothed with B, the cosine is the neighbourhood's B over 2 T, not the
    mean of the samples' own ratios (whose 1/T would be biased high)."""
    rng = np.random.default_rng(3)
    n = 2000
    tris = np.array([[i, i + 1, i + 2] for i in range(n - 2)])
    edges = pm.mesh_edges(tris)
    mu = 0.6
    b = np.full((n, 3), mu)
    t = 0.5 * rng.exponential(1.0, (n, 3))            # a few paths' unbiased estimate of 0.5
    smooth = lambda x: pm.smooth_over_mesh(x, edges, 1)      # noqa: E731
    smoothed = pm.incidence_cosine(b, t, smooth)
    expected = np.clip(smooth(b) / (2 * smooth(t)), 0.0, 1.0)
    np.testing.assert_allclose(smoothed, expected)
    # the smoothed cosine is much nearer the true 0.6 than the per-sample ratio
    assert abs(np.median(smoothed) - mu) < abs(np.median(pm.incidence_cosine(b, t)) - mu)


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


def _first_scattering_exit(g, eta, mu0, n=2_000_000, batches=4, bins=20, seed=7):
    """Monte Carlo of the single-scattering exit, independent of profiles.oblique: a beam at outside
    cosine mu0 refracts in, scatters once at an exponential depth (Henyey-Greenstein by its inverse
    CDF), leaves upward with its attenuation and the exit Fresnel transmittance, refracts out.
    Returns (bin centres in the outside exit cosine, radiance over the Lambertian of the same
    exitance per bin)."""
    rng = np.random.default_rng(seed)
    inside0 = np.sqrt(1.0 - (1.0 - mu0 ** 2) / eta ** 2)
    s0 = np.sqrt(1.0 - inside0 ** 2)
    edges = np.linspace(0.0, 1.0, bins + 1)
    flux = np.zeros(bins)
    for _ in range(batches):
        z = -np.log(rng.random(n)) * inside0                      # depth of the first event (mfp)
        u = rng.random(n)
        if abs(g) < 1e-6:
            cos = 1.0 - 2.0 * u
        else:
            cos = (1.0 + g * g - ((1.0 - g * g) / (1.0 - g + 2.0 * g * u)) ** 2) / (2.0 * g)
        sin = np.sqrt(np.clip(1.0 - cos ** 2, 0.0, 1.0))
        # the beam travels along (s0, 0, -inside0); the scattered direction's z component
        wz = -inside0 * cos + s0 * sin * np.cos(2.0 * np.pi * rng.random(n))
        up = wz > 1e-9
        weight = np.exp(-z[up] / wz[up]) * (1.0 - fresnel_reflectance(eta, wz[up]))
        outside = np.sqrt(np.clip(1.0 - eta ** 2 * (1.0 - wz[up] ** 2), 0.0, 1.0))
        flux += np.histogram(outside, edges, weights=weight)[0]
    centres, width = 0.5 * (edges[1:] + edges[:-1]), edges[1] - edges[0]
    return centres, flux / (centres * width) / (2.0 * flux.sum())


def test_single_scattering_exit_shape_is_chandrasekhars_law_at_eta_1():
    """Isotropic, index-matched: L(mu) ∝ mu0 / (mu0 + mu), so over the Lambertian of the same
    exitance 1 / (4 (mu0 + mu) r(mu0)), r(mu0) = (1 - mu0 ln(1 + 1/mu0)) / 2."""
    mu = np.linspace(0.0, 1.0, 11)
    for mu0 in (1.0, 2.0 / 3.0, 0.3):
        r = 0.5 * (1.0 - mu0 * np.log(1.0 + 1.0 / mu0))
        assert np.allclose(O.exit_shape(mu, 0.0, 1.0, mu0)[:, 0], 1.0 / (4.0 * (mu0 + mu) * r), rtol=1e-6)


@pytest.mark.parametrize("g, eta", [(0.5, 1.0), (0.0, 1.4), (0.8, 1.3)])
def test_single_scattering_exit_shape_against_a_monte_carlo(g, eta):
    """Within 3 % of a first-scattering Monte Carlo (8M events, 20 bins; at g = 0.8 few events turn
    back and 32M give about 1 % noise per bin; the bins' own averaging of the curve is under that)
    where the exit carries light (mu >= 0.15)."""
    centres, mc = _first_scattering_exit(g, eta, O.EXIT_MU0, batches=16 if g > 0.6 else 4)
    model = O.exit_shape(centres, g, eta)[:, 0]
    keep = centres >= 0.15
    assert np.allclose(model[keep], mc[keep], rtol=0.03), np.stack([centres, model, mc])[:, keep]


def _assert_the_polynomial_keeps_the_exitance_and_follows(coefficients, shape, rtol):
    """The quartic's cosine-weighted mean is 1 (the exitance kept) and it follows ``shape`` (mu)
    within rtol for mu >= 0.1."""
    assert coefficients.shape == (O.EXIT_DEGREE + 1, 3)
    x, w = np.polynomial.legendre.leggauss(40)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    value = sum(c[None, :] * x[:, None] ** k for k, c in enumerate(coefficients))
    assert np.allclose(2.0 * np.sum(w[:, None] * x[:, None] * value, axis=0), 1.0, atol=1e-12)
    mu = np.linspace(0.1, 1.0, 46)
    fit = sum(c[None, :] * mu[:, None] ** k for k, c in enumerate(coefficients))
    assert np.allclose(fit, shape(mu), rtol=rtol)


@pytest.mark.parametrize("g, eta", [(0.0, 1.0), (0.5, 1.0), (0.8, 1.0), (0.0, 1.4), (0.8, 1.4)])
def test_the_exit_polynomial_keeps_the_exitance_and_follows_the_shape(g, eta):
    _assert_the_polynomial_keeps_the_exitance_and_follows(
        O.exit_polynomial([g, 0.0, g], eta), lambda mu: O.exit_shape(mu, [g, 0.0, g], eta), 0.032)


def test_view_cosines_from_the_camera():
    positions = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    persp = {"type": "PERSP", "location": np.array([0.0, 0.0, 1.0]), "forward": np.array([0.0, 0.0, -1.0])}
    assert np.allclose(pm.view_cosines(positions, normals, persp), [1.0, np.sqrt(0.5), 0.0])
    ortho = dict(persp, type="ORTHO", forward=np.array([0.0, -0.6, -0.8]))
    assert np.allclose(pm.view_cosines(positions, -normals, ortho), [0.8, 0.8, 0.0])   # |n . v|: back faces too
    assert np.allclose(pm.view_cosines(positions, normals, None), 1.0)


def test_h_function_against_chandrasekhars_values():
    """Isotropic scattering's H-function: at albedo 1, H(1) = 2.9078 (Chandrasekhar's table) and
    the first moment ∫ mu H dmu = 2 / sqrt(3) (the conservative case's identity; the iteration
    imposes only the zeroth moment); H = 1 without scattering and at mu = 0."""
    x, w = np.polynomial.legendre.leggauss(40)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    h = O.h_function([1.0, 0.0, 0.6], np.concatenate([[1.0, 0.0], x]))
    assert abs(h[0, 0] - 2.9078) < 5e-4
    assert abs(np.sum(w * x * h[2:, 0]) - 2.0 / np.sqrt(3.0)) < 1e-3
    assert np.allclose(h[:, 1], 1.0) and np.allclose(h[1], 1.0)
    assert np.all(np.diff(h[2:, 2]) > 0)                     # increasing in mu


def _multiple_scattering_exit(albedo, mu0, n=2_000_000, bins=20, seed=11):
    """Monte Carlo of the exit of light scattered at least twice in a semi-infinite isotropic
    medium at eta = 1, independent of profiles.oblique: a beam at cosine mu0, exponential steps,
    isotropic directions, the weight times the albedo at each event; (bin centres in the exit
    cosine, radiance over the Lambertian of the same exitance per bin)."""
    rng = np.random.default_rng(seed)
    depth = -np.log(rng.random(n)) * mu0
    weight = np.full(n, float(albedo))
    order = np.ones(n, np.int64)
    edges = np.linspace(0.0, 1.0, bins + 1)
    flux = np.zeros(bins)
    while len(depth):
        down = 1.0 - 2.0 * rng.random(len(depth))               # the new direction's cosine to the depth axis
        depth = depth + down * -np.log(rng.random(len(depth)))
        out = depth < 0.0
        tally = out & (order >= 2)
        flux += np.histogram(-down[tally], edges, weights=weight[tally])[0]
        keep = ~out & (weight > 1e-6)
        depth, weight, order = depth[keep], weight[keep] * albedo, order[keep] + 1
    centres, width = 0.5 * (edges[1:] + edges[:-1]), edges[1] - edges[0]
    return centres, flux / (centres * width) / (2.0 * flux.sum())


@pytest.mark.parametrize("albedo", [0.9, 0.99])
def test_multiple_scattering_exit_shape_against_a_monte_carlo(albedo):
    """Chandrasekhar's (H(mu) H(mu0) - 1) / (mu + mu0) within 3 % of the Monte Carlo (2M photons,
    20 bins: about 1 % noise per bin) where the exit carries light (mu >= 0.15), at the shape's
    incidence; limb-darkened (head-on above grazing) near albedo 1."""
    centres, mc = _multiple_scattering_exit(albedo, O.EXIT_MU0)
    model = O.multiple_exit_shape(centres, [albedo], 1.0)[:, 0]
    keep = centres >= 0.15
    assert np.allclose(model[keep], mc[keep], rtol=0.03), np.stack([centres, model, mc])[:, keep]
    assert albedo < 0.95 or model[-1] > 1.2 * model[2]


@pytest.mark.parametrize("eta", [1.0, 1.4])
def test_the_multiple_scattering_exit_polynomial_keeps_the_exitance(eta):
    alpha = np.array([0.5, 0.99, 0.0])                   # no scattering: Lambertian (nothing to shape)
    coefficients = O.exit_polynomial(0.0, eta, alpha_prime=alpha)
    _assert_the_polynomial_keeps_the_exitance_and_follows(
        coefficients, lambda mu: O.multiple_exit_shape(mu, alpha, eta), 0.02)
    assert np.allclose(coefficients[:, 2], [1.0, 0.0, 0.0, 0.0, 0.0], atol=1e-12)


def _refined_grid(m, levels):
    """A square grid of m x m cells refined ``levels`` times by edge halving, its coarse vertices
    first (as bmesh's subdivision keeps them): (positions (N, 2), triangle edges, coarse count)."""
    n = m * 2 ** levels
    ij = np.array([(i, j) for i in range(n + 1) for j in range(n + 1)])
    coarse = np.all(ij % 2 ** levels == 0, axis=1)
    order = np.concatenate([np.flatnonzero(coarse), np.flatnonzero(~coarse)])
    index = np.empty(len(ij), np.int64)
    index[order] = np.arange(len(ij))
    at = lambda i, j: index[i * (n + 1) + j]        # noqa: E731
    tris = [t for i in range(n) for j in range(n)
            for t in ((at(i, j), at(i + 1, j), at(i + 1, j + 1)), (at(i, j), at(i + 1, j + 1), at(i, j + 1)))]
    return ij[order] / float(n), pm.mesh_edges(np.array(tris)), int(coarse.sum())


def test_prolong_carries_the_unrefined_meshs_values_to_the_refined_vertices():
    """Oblique Light's incidence bake of the unrefined mesh, carried to the samples that refine it
    twice: the given vertices unchanged, a constant exactly, a linear field no worse than the
    nearest given vertex's value would be (half a coarse spacing times the gradient) and inside the
    grid a quarter of that (mean-of-neighbours passes: not exact at the border, where the
    neighbourhood is one-sided); a vertex no edge reaches gets 0."""
    xy, edges, k = _refined_grid(8, 2)
    h, gradient = 1.0 / 8, np.hypot(1.0, 2.0)
    linear = (xy[:, 0] + 2 * xy[:, 1])[:, None] * np.array([1.0, -1.0, 0.5])
    out = pm.prolong(linear[:k], len(xy), edges)
    np.testing.assert_array_equal(out[:k], linear[:k])
    error = np.abs(out - linear) / np.array([1.0, 1.0, 0.5])
    inside = np.all((xy > 1e-9) & (xy < 1 - 1e-9), axis=1)
    assert np.max(error) < 0.5 * h * gradient and np.max(error[inside]) < 0.25 * h * gradient
    np.testing.assert_allclose(pm.prolong(np.full((k, 3), 0.3), len(xy), edges), 0.3, rtol=1e-14)
    lone = pm.prolong(np.ones((1, 3)), 3, np.array([[0, 1]]))
    np.testing.assert_array_equal(lone, [[1.0] * 3, [1.0] * 3, [0.0] * 3])
