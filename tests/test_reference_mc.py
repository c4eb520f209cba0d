"""Tests of the Monte Carlo ground truth itself (tests/reference/montecarlo.py) and of the stored
dataset tests/data/mc_profiles.npz.

Independent checks:
* adding-doubling totals (iadpython 0.5.3, PHYSICS.md section 8b.2), with the AD discretisation
  error measured as the spread between 16, 20 and 24 quadrature points;
* exact single scattering, derived here: a photon first scatters at depth z (pdf e^-z, weight
  alpha), leaves in direction cosine mu (to the outward normal) with pdf 2 pi p_HG(-mu) dmu,
  reaches the surface with probability e^{-z/mu} and escapes with 1 - Fr(eta, mu):
      R_ss = alpha 2 pi int_0^1 p_HG(-mu) (1 - Fr) mu/(1 + mu) dmu      (int_0^inf e^{-z(1+1/mu)} dz),
  per annulus (exit radius r = z s/mu, s = sqrt(1-mu^2), depth integral analytic)
      W[r0, r1) = alpha 2 pi int p_HG(-mu) (1 - Fr) mu/(1+mu) [e^{-(1+mu) r0/s} - e^{-(1+mu) r1/s}] dmu,
  cross-checked against the radial form Rd_ss(r) = alpha int e^{-z} p_HG(-mu) e^{-d} (1 - Fr) mu/d^2 dz
  (d = sqrt(r^2 + z^2), mu = z/d; solid angle of the exit area element mu dA/d^2);
* the independently measured totals of PHYSICS.md section 8d (loose).
Tolerances: 4 standard errors (of the MC, combined with the other estimate's own error) plus the
measured AD discretisation error / quadrature error.
"""
import functools
import math
import os
import warnings

import numpy as np
import pytest
from scipy import integrate

from tests.reference import montecarlo as mc

HAVE_DATA = os.path.exists(mc.DATASET_PATH)
needs_data = pytest.mark.skipif(not HAVE_DATA, reason="tests/data/mc_profiles.npz missing")
K_SIGMA = 4.0


# ---------------------------------------------------------------------------------------------
# independent formulas
# ---------------------------------------------------------------------------------------------
def fresnel_angles(eta, mu):
    """Unpolarised Fresnel reflectance from the angle form (Rs = sin^2(ti-tt)/sin^2(ti+tt),
    Rp = tan^2(ti-tt)/tan^2(ti+tt)), for light inside a medium of relative index eta."""
    ti = math.acos(min(max(mu, 0.0), 1.0))
    st = eta * math.sin(ti)
    if st >= 1.0:
        return 1.0
    if ti < 1e-7:
        return ((eta - 1.0) / (eta + 1.0)) ** 2
    tt = math.asin(st)
    if abs(ti - tt) < 1e-300:
        return 0.0
    rs = (math.sin(ti - tt) / math.sin(ti + tt)) ** 2
    rp = (math.tan(ti - tt) / math.tan(ti + tt)) ** 2 if abs(ti + tt - math.pi / 2) > 1e-12 else 0.0
    return 0.5 * (rs + rp)


def p_hg(g, cos_theta):
    """Henyey-Greenstein phase function per steradian."""
    return (1.0 - g * g) / (4.0 * math.pi * (1.0 + g * g - 2.0 * g * cos_theta) ** 1.5)


def mu_critical(eta):
    return math.sqrt(1.0 - 1.0 / eta ** 2) if eta > 1.0 else 0.0


def ss_total_exact(alpha, eta, g):
    mc_ = mu_critical(eta)
    f = lambda mu: 2 * math.pi * p_hg(g, -mu) * (1.0 - fresnel_angles(eta, mu)) * mu / (1.0 + mu)
    val, err = integrate.quad(f, mc_, 1.0, epsabs=1e-13, epsrel=1e-11, limit=200)
    return alpha * val, alpha * err


def ss_rd_exact(alpha, eta, g, r):
    """Exact single-scattering Rd(r) (1/mfp^2), sigma_t = 1."""
    zc = r * math.sqrt(eta * eta - 1.0) if eta > 1.0 else 0.0

    def f(z):
        d = math.hypot(r, z)
        mu = z / d
        return math.exp(-z - d) * p_hg(g, -mu) * (1.0 - fresnel_angles(eta, mu)) * mu / (d * d)

    pts = [p for p in (zc + r, zc + 3 * r) if p < 60]
    val, _ = integrate.quad(f, zc, 60.0, points=pts or None, epsabs=0, epsrel=1e-9, limit=400)
    return alpha * val


def ss_annulus_weight(alpha, eta, g, r0, r1):
    """Exact fraction of the entered power that escapes after exactly one scattering with its
    exit point in r0 <= r < r1.  A photon scattered at depth z leaving with cosine mu exits at
    r = z s/mu (s = sqrt(1 - mu^2)), so the depth integral over [r0 mu/s, r1 mu/s] is analytic:
        W = alpha 2 pi int p_HG(-mu) (1 - Fr) mu/(1+mu) [e^{-(1+mu) r0/s} - e^{-(1+mu) r1/s}] dmu.
    """
    def f(mu):
        s = math.sqrt(max(1.0 - mu * mu, 0.0))
        e0 = 1.0 if r0 == 0.0 else (math.exp(-(1 + mu) * r0 / s) if s > 0 else 0.0)
        e1 = math.exp(-(1 + mu) * r1 / s) if s > 0 else 0.0
        return 2 * math.pi * p_hg(g, -mu) * (1.0 - fresnel_angles(eta, mu)) * mu / (1 + mu) * (e0 - e1)

    val, _ = integrate.quad(f, mu_critical(eta), 1.0, epsabs=1e-15, epsrel=1e-10, limit=400)
    return alpha * val


def ad_total(alpha, eta, g, quad_pts):
    """Adding-doubling diffuse total per entered power (semi-infinite, normal incidence)."""
    import iadpython as iad
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ur1 = iad.Sample(a=alpha, b=float("inf"), g=g, n=eta, n_above=1, n_below=1,
                         quad_pts=quad_pts).rt()[0]
    rsp = ((eta - 1.0) / (eta + 1.0)) ** 2
    return (float(ur1) - rsp) / (1.0 - rsp)


@functools.lru_cache(maxsize=None)
def ad_reference(alpha, eta, g):
    """AD value at 24 points and its discretisation error max |AD(q) - AD(24)|, q = 16, 20
    (the sequence is monotone with shrinking steps for eta != 1, so this bounds AD(24)'s error)."""
    v = {q: ad_total(alpha, eta, g, q) for q in (16, 20, 24)}
    assert all(np.isfinite(list(v.values())))
    return v[24], max(abs(v[16] - v[24]), abs(v[20] - v[24]))


# ---------------------------------------------------------------------------------------------
# Fresnel
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("eta", [0.7, 1.0, 1.0 + 1e-9, 1.3, 1.5, 2.0])
def test_fresnel_matches_angle_form(eta):
    mus = np.linspace(0.0, 1.0, 2001)[1:]
    ours = mc.fresnel_internal(eta, mus)
    ref = np.array([fresnel_angles(eta, m) for m in mus])
    assert np.all((ours >= 0) & (ours <= 1))
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12)
    assert mc.fresnel_internal(eta, 1.0)[0] == pytest.approx(((eta - 1) / (eta + 1)) ** 2, abs=1e-15)


def test_fresnel_limits():
    assert mc.fresnel_internal(1.0, [1e-9, 0.5, 1.0]).tolist() == [0.0, 0.0, 0.0]
    # total internal reflection below the critical cosine, continuity above it
    mcrit = mu_critical(1.3)
    assert mc.fresnel_internal(1.3, mcrit * (1 - 1e-9))[0] == 1.0
    assert mc.fresnel_internal(1.3, mcrit * (1 + 1e-9))[0] > 0.99
    assert mc.fresnel_internal(1.3, 0.0)[0] == 1.0
    # 2 C1(1.3) by quadrature = 0.4445 (PHYSICS.md section 0)
    two_c1 = 2 * integrate.quad(lambda m: mc.fresnel_internal(1.3, m)[0] * m, 0, 1,
                                points=[mcrit])[0]
    assert two_c1 == pytest.approx(0.4445, abs=5e-4)


# ---------------------------------------------------------------------------------------------
# exact single scattering
# ---------------------------------------------------------------------------------------------
def test_ss_formulas_consistent():
    """The radial SS formula integrates to the closed-form SS total (checks the test's own maths)."""
    for alpha, eta, g in [(0.9, 1.3, 0.0), (0.9, 1.0, 0.0), (0.7, 1.5, 0.8)]:
        tot, _ = ss_total_exact(alpha, eta, g)
        # the annulus formula telescopes to the total ...
        assert ss_annulus_weight(alpha, eta, g, 0.0, 1e6) == pytest.approx(tot, rel=1e-9)
        # ... and agrees with the (differently derived) radial Rd(r) integrated over an annulus
        for r0, r1 in ((0.3, 0.4), (1.0, 1.5)):
            rad = integrate.quad(lambda r: 2 * math.pi * r * ss_rd_exact(alpha, eta, g, r), r0, r1,
                                 epsrel=1e-9)[0]
            assert rad == pytest.approx(ss_annulus_weight(alpha, eta, g, r0, r1), rel=1e-6)
    # g = 0, eta = 1: alpha/2 (1 - ln 2)
    assert ss_total_exact(1.0, 1.0, 0.0)[0] == pytest.approx(0.5 * (1 - math.log(2)), rel=1e-10)


@pytest.mark.parametrize("alpha,eta,g", [(0.5, 1.3, 0.0), (0.9, 1.0, 0.0), (0.9, 1.5, 0.0),
                                         (0.95, 1.3, 0.8), (0.9, 1.3, -0.5), (0.9, 0.8, 0.0)])
def test_mc_single_scattering_total_fresh(alpha, eta, g):
    r = mc.simulate(alpha, eta, g, n_photons=100_000, seed=11)
    exact, qerr = ss_total_exact(alpha, eta, g)
    assert abs(r["total_single"] - exact) <= K_SIGMA * r["se_total_single"] + qerr
    assert r["se_total_single"] < 0.05 * exact  # the test has teeth: a 20% error would fail


@needs_data
def test_dataset_single_scattering_totals():
    bad = []
    for c in mc.load_dataset():
        exact, qerr = ss_total_exact(c["albedo"], c["eta"], c["g"])
        if abs(c["total_single"] - exact) > K_SIGMA * c["se_total_single"] + qerr:
            bad.append((c["name"], c["total_single"], c["se_total_single"], exact))
        # order-1 backscatter is rare for forward-peaked g, so its tally is noisier there (g >= 0.85:
        # a few thousand order-1 escapes in the grid's high-albedo cases, 0.2 % of the energy)
        assert c["se_total_single"] < (0.02 if c["g"] == 0.0 else 0.05 if c["g"] < 0.85 else 0.1) * exact, c["name"]
    assert not bad, bad


@needs_data
@pytest.mark.parametrize("name", ["stress_a0.9_eta1.3", "stress_a0.5_eta1.5", "stress_a0.99_eta1",
                                  "aniso_a0.9_eta1.3_g0.8"])
def test_dataset_single_scattering_radial(name):
    """Annulus weights of order-1 escapes vs the exact radial SS integral (tests radius
    tallying and the annulus normalisation)."""
    c = {d["name"]: d for d in mc.load_dataset()}[name]
    e = c["edges"]
    area = np.pi * (e[1:] ** 2 - e[:-1] ** 2)
    chi2, n = 0.0, 0
    for i in range(e.size - 1):
        w, se = c["rd_single"][i] * area[i], c["se_single"][i] * area[i]
        if w <= 0 or se > 0.1 * w:
            continue
        exact = ss_annulus_weight(c["albedo"], c["eta"], c["g"], e[i], e[i + 1])
        z = (w - exact) / se
        assert abs(z) < 4.5, (i, e[i], e[i + 1], w, se, exact)
        chi2 += z * z
        n += 1
    assert n >= 15
    # chi^2 with n dof: mean n, sd sqrt(2n); 4 sd is a loose, statistics-derived bound
    assert chi2 < n + 4 * math.sqrt(2 * n), (chi2, n)


# ---------------------------------------------------------------------------------------------
# adding-doubling
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("alpha,eta,g", [(0.5, 1.3, 0.0), (0.9, 1.0, 0.0), (0.9, 1.5, 0.0),
                                         (0.9, 1.3, 0.8), (0.9, 1.3, -0.3), (0.99, 1.3, 0.0)])
def test_mc_total_vs_adding_doubling_fresh(alpha, eta, g):
    r = mc.simulate(alpha, eta, g, n_photons=200_000, seed=5)
    ad, ad_err = ad_reference(alpha, eta, g)
    assert ad_err < 2e-3 * ad
    assert abs(r["total"] - ad) <= K_SIGMA * r["se_total"] + ad_err, (r["total"], r["se_total"], ad, ad_err)
    assert r["se_total"] < 0.006 * ad


@needs_data
@pytest.mark.parametrize("kind", ["jensen", "stress", "aniso", "aniso_grid", "holdout"])
def test_dataset_totals_vs_adding_doubling(kind):
    bad = []
    cases = [c for c in mc.load_dataset() if c["kind"] == kind]
    assert cases
    for c in cases:
        ad, ad_err = ad_reference(c["albedo"], c["eta"], c["g"])
        # 2M photons at most: totals under 2 % (low albedo, forward g) resolve to 0.5 %
        assert c["se_total"] <= (0.003 if c["total"] > 0.02 else 0.005) * c["total"], c["name"]
        if abs(c["total"] - ad) > K_SIGMA * c["se_total"] + ad_err:
            bad.append((c["name"], c["total"], c["se_total"], ad, ad_err))
    assert not bad, bad


# ---------------------------------------------------------------------------------------------
# sanity
# ---------------------------------------------------------------------------------------------
def test_zero_albedo_gives_zero():
    r = mc.simulate(0.0, 1.3, n_photons=20_000, seed=1)
    assert r["total"] == 0.0 and r["total_single"] == 0.0 and r["total_multiple"] == 0.0
    assert not np.any(r["rd_single"]) and not np.any(r["rd_multiple"])


def test_eta_one_continuity():
    """eta = 1 is special-cased (Fr = 0); eta = 1 +- 1e-6 must agree with it statistically."""
    res = {eta: mc.simulate(0.9, eta, n_photons=100_000, seed=3 + i)
           for i, eta in enumerate((1.0, 1.0 + 1e-6, 1.0 - 1e-6))}
    a = res[1.0]
    for eta in (1.0 + 1e-6, 1.0 - 1e-6):
        b = res[eta]
        for k in ("total_single", "total_multiple"):
            tol = K_SIGMA * math.hypot(a["se_" + k], b["se_" + k])
            assert abs(a[k] - b[k]) <= tol, (eta, k, a[k], b[k])
    # and eta = 1 matches the closed forms (AD is exact-ish here: no boundary)
    ad, ad_err = ad_reference(0.9, 1.0, 0.0)
    assert abs(a["total"] - ad) <= K_SIGMA * a["se_total"] + ad_err


def test_tallies_sum_to_totals():
    r = mc.simulate(0.999, 1.3, n_photons=3_000, seed=2, edges=np.array([0.0, 0.1, 1.0, 10.0, 30.0]))
    e = r["edges"]
    area = np.pi * (e[1:] ** 2 - e[:-1] ** 2)
    for k in ("single", "multiple"):
        s = np.sum(r["rd_" + k] * area) + r["overflow_" + k]
        assert s == pytest.approx(r["total_" + k], rel=1e-12)
        np.testing.assert_allclose(r["w_" + k], r["rd_" + k] * area, rtol=1e-12)
    assert r["overflow_multiple"] > 0  # 30 mfp is reachable at alpha = 0.999
    assert r["total"] == pytest.approx(r["total_single"] + r["total_multiple"], rel=1e-14)
    # the se of a sum cannot exceed the sum of the se
    assert r["se_total"] <= r["se_total_single"] + r["se_total_multiple"] + 1e-15


def test_rebinning_is_exact():
    """Same seed, coarser edges that are a subset of the default ones: the coarse annulus weight
    equals the sum of the fine ones (the random walk does not depend on the binning)."""
    fine = mc.default_edges()
    coarse = fine[::4]
    a = mc.simulate(0.9, 1.3, n_photons=20_000, seed=9)
    b = mc.simulate(0.9, 1.3, n_photons=20_000, seed=9, edges=coarse)
    wf = a["w_multiple"]
    wc = np.add.reduceat(wf, np.arange(0, wf.size, 4))[: coarse.size - 1]
    np.testing.assert_allclose(b["w_multiple"], wc, rtol=1e-12, atol=1e-18)
    assert b["total"] == a["total"]


def test_deterministic_same_seed_and_thread_independent():
    import numba
    a = mc.simulate(0.95, 1.3, 0.3, n_photons=30_000, seed=42)
    b = mc.simulate(0.95, 1.3, 0.3, n_photons=30_000, seed=42)
    c = mc.simulate(0.95, 1.3, 0.3, n_photons=30_000, seed=43)
    nt = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        d = mc.simulate(0.95, 1.3, 0.3, n_photons=30_000, seed=42)
    finally:
        numba.set_num_threads(nt)
    for k in ("rd_single", "rd_multiple", "se_single", "se_multiple"):
        assert np.array_equal(a[k], b[k]) and np.array_equal(a[k], d[k])
    assert a["total"] == b["total"] == d["total"]
    assert a["total"] != c["total"]


def test_standard_error_is_honest():
    """Spread of independent runs matches the reported standard error (chi^2 on 8 seeds)."""
    runs = [mc.simulate(0.9, 1.3, n_photons=20_000, seed=100 + s) for s in range(8)]
    t = np.array([r["total"] for r in runs])
    se = np.array([r["se_total"] for r in runs])
    # sample variance of the 8 totals vs the mean reported variance: ratio ~ chi2(7)/7
    ratio = np.var(t, ddof=1) / np.mean(se ** 2)
    assert 0.1 < ratio < 2.9  # chi2(7)/7 is outside [0.1, 2.9] with probability < 0.6%


def test_input_validation():
    with pytest.raises(ValueError):
        mc.simulate(1.0, 1.3, n_photons=10)
    with pytest.raises(ValueError):
        mc.simulate(0.5, 1.3, n_photons=10, edges=[0.1, 1.0])


# ---------------------------------------------------------------------------------------------
# stored dataset
# ---------------------------------------------------------------------------------------------
# PHYSICS.md section 8d: MC (2e5 photons; 5e4 at 0.999) SS, MS, total at eta = 1.3, g = 0
PHYSICS_8D = {0.3: (0.0227, 0.0071, 0.0298, 2e5), 0.5: (0.0378, 0.0256, 0.0633, 2e5),
              0.7: (0.0529, 0.0714, 0.1243, 2e5), 0.9: (0.0680, 0.2224, 0.2904, 2e5),
              0.99: (0.0748, 0.5817, 0.6565, 2e5), 0.999: (0.0760, 0.7961, 0.8721, 5e4)}


@needs_data
def test_dataset_vs_physics_8d():
    """Loose: the other MC had N_8d photons; its standard error is estimated as ours scaled by
    sqrt(N_ours/N_8d); add the 4-digit rounding (5e-5)."""
    cases = {(c["albedo"], c["eta"]): c for c in mc.load_dataset() if c["kind"] == "stress"}
    for alpha, (ss, ms, tot, n8) in PHYSICS_8D.items():
        c = cases[(alpha, 1.3)]
        scale = math.sqrt(1.0 + c["n_photons"] / n8)
        for ref, k in ((ss, "total_single"), (ms, "total_multiple"), (tot, "total")):
            se = c["se_" + k] if k != "total" else c["se_total"]
            assert abs(c[k] - ref) <= K_SIGMA * se * scale + 5e-5, (alpha, k, c[k], ref)


@needs_data
def test_dataset_structure_and_metadata():
    import json
    cases = mc.load_dataset()
    names = [c["name"] for c in cases]
    assert len(names) == len(set(names))
    jensen = [c for c in cases if c["kind"] == "jensen"]
    assert len(jensen) == 33 and {c["material"] for c in jensen} >= {"Apple", "Skin1", "Wholemilk", "Marble"}
    for c in jensen:
        assert c["albedo"] == pytest.approx(c["sigma_s_prime"] / (c["sigma_s_prime"] + c["sigma_a"]), rel=1e-14)
        assert c["eta"] == (1.5 if c["material"] == "Marble" else 1.3) and c["g"] == 0.0
    assert len([c for c in cases if c["kind"] == "stress"]) == 18
    assert any(c["g"] != 0 for c in cases if c["kind"] == "aniso")
    for c in cases:
        e = c["edges"]
        assert e[0] == 0.0 and e[-1] == pytest.approx(200.0) and e.size - 1 >= 55
        area = np.pi * (e[1:] ** 2 - e[:-1] ** 2)
        for k in ("single", "multiple"):
            s = np.sum(c["rd_" + k] * area) + c["overflow_" + k]
            assert s == pytest.approx(c["total_" + k], rel=1e-10)
            assert np.all(c["se_" + k] >= 0) and np.all(c["rd_" + k] >= 0)
        # mid-field (1-10 mfp) multiple-scattering annuli resolved to a few percent
        mid = (e[:-1] >= 1.0) & (e[1:] <= 10.0) & (c["rd_multiple"] > 0)
        rel = c["se_multiple"][mid] / c["rd_multiple"][mid]
        if c["total_multiple"] > 0.1:
            assert np.median(rel) < 0.05, c["name"]
    meta_path = mc.DATASET_PATH[:-4] + ".json"
    with open(meta_path) as f:
        meta = json.load(f)
    assert [m["name"] for m in meta["cases"]] == names
    assert [m["n_photons"] for m in meta["cases"]] == [c["n_photons"] for c in cases]
    assert os.path.getsize(mc.DATASET_PATH) + os.path.getsize(meta_path) < 1_000_000


@needs_data
def test_dataset_reproducible_from_seed():
    """A stored case is reproduced bit-for-bit by simulate() with its stored N and seed."""
    c = [d for d in mc.load_dataset() if d["name"] == "stress_a0.3_eta1.3"][0]
    assert np.array_equal(c["edges"], mc.default_edges())
    r = mc.simulate(c["albedo"], c["eta"], c["g"], n_photons=c["n_photons"], seed=c["seed"],
                    n_batches=c["n_batches"])
    assert np.array_equal(r["rd_multiple"], c["rd_multiple"])
    assert r["total"] == c["total"]
