"""Monte Carlo reference for the searchlight problem (MCML style).

Method: Wang, Jacques & Zheng, "MCML -- Monte Carlo modeling of light transport in multi-layered
tissues", Comput. Methods Programs Biomed. 47 (1995) 131-146, restricted to one semi-infinite
homogeneous layer.  See PHYSICS.md section 8b.

Setup and conventions
---------------------
* Optical units: sigma_t = 1, so every length (radii, annulus edges) is in mean free paths (mfp)
  and Rd(r) is in 1/mfp^2.  For a physical medium, Rd_phys(r) = sigma_t^2 * Rd(sigma_t * r).
* Pencil beam at the origin along +z (into the medium, z > 0 inside).  Each photon starts *inside*
  with weight 1: the results are "per unit power that entered the medium" (no specular term).
* Free path -ln(xi)/sigma_t; implicit capture w *= albedo at every scattering event;
  Henyey-Greenstein phase function with parameter g.
* Smooth boundary, relative index eta = n_medium / n_outside.  When a path crosses z = 0 the
  weight w*(1 - Fr(eta, mu)) escapes (exact unpolarised Fresnel, mu = cosine inside; total
  internal reflection gives Fr = 1; eta = 1 gives Fr = 0 exactly) and w*Fr is specularly
  reflected.  The reflected photon draws a fresh free path from the boundary, which is exact
  because the exponential distribution is memoryless.
* Russian roulette when w < 1e-4 after a scattering event: survive with probability 1/10 and
  weight * 10 (unbiased).
* Tally: escaped weight by the radius of the *exit point*, in annuli [r_i, r_{i+1}), separately
  for scattering order 1 ("single") and order >= 2 ("multiple"), plus an overflow tally beyond
  the last edge.  Rd_i = W_i / (N pi (r_{i+1}^2 - r_i^2)) is the exact annulus average
  (no bin-centre correction).  Standard errors come from per-photon first and second moments.

Determinism: the photons are split into ``n_batches`` fixed batches, each with its own
xoshiro256** stream seeded by splitmix64 from (seed, batch index).  Batches run in parallel
(numba prange) and their tallies are reduced in a fixed order afterwards, so a result is
bit-identical for a given (seed, n_photons, n_batches) whatever the number of threads.
"""
import math
import os

import numpy as np
import numba
from numba import njit, prange

__all__ = ["default_edges", "fresnel_internal", "simulate", "load_dataset", "DATASET_PATH"]

DATASET_PATH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                            "data", "mc_profiles.npz")

RR_THRESHOLD = 1e-4
RR_SURVIVAL = 0.1


def default_edges():
    """Annulus edges in mfp: 0, then 61 log-spaced edges from 0.01 to 200 (61 annuli in all).

    Weight beyond 200 mfp goes to a separate overflow tally.  Computed with Python floats
    (libm pow) rather than np.geomspace, whose last bit differs between numpy 1.26 and 2.x, so
    the edges -- and hence the tallies -- are bit-identical in both Blender environments.
    """
    lo, hi, n = math.log10(0.01), math.log10(200.0), 60
    e = [0.0] + [10.0 ** (lo + (hi - lo) * i / n) for i in range(n + 1)]
    e[1], e[-1] = 0.01, 200.0
    return np.array(e, dtype=np.float64)


# ---------------------------------------------------------------------------------------------
# Fresnel (exact, unpolarised)
# ---------------------------------------------------------------------------------------------
@njit(cache=True, fastmath=False)
def _fresnel(eta, cos_i):
    """Unpolarised Fresnel reflectance for light inside (index ratio eta = n_in/n_out) hitting
    the boundary with cosine cos_i (to the normal, inside).  Exact eta = 1 -> 0; TIR -> 1."""
    if eta == 1.0:
        return 0.0
    if cos_i <= 0.0:
        return 1.0
    if cos_i > 1.0:
        cos_i = 1.0
    sin2_t = eta * eta * (1.0 - cos_i * cos_i)
    if sin2_t >= 1.0:
        return 1.0
    cos_t = np.sqrt(1.0 - sin2_t)
    # from medium n1 = eta into n2 = 1
    rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    return 0.5 * (rs * rs + rp * rp)


def fresnel_internal(eta, mu):
    """Vectorised exact unpolarised Fresnel reflectance Fr(eta, mu) (numpy, for tests)."""
    mu = np.atleast_1d(np.asarray(mu, dtype=np.float64))
    out = np.empty_like(mu)
    for i in range(mu.size):
        out.flat[i] = _fresnel(float(eta), float(mu.flat[i]))
    return out


# ---------------------------------------------------------------------------------------------
# RNG: splitmix64 seeding + xoshiro256** (Blackman & Vigna)
# ---------------------------------------------------------------------------------------------
_U = np.uint64


@njit(cache=True)
def _splitmix64(x):
    x = x + _U(0x9E3779B97F4A7C15)
    z = x
    z = (z ^ (z >> _U(30))) * _U(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> _U(27))) * _U(0x94D049BB133111EB)
    z = z ^ (z >> _U(31))
    return x, z


@njit(cache=True)
def _rotl(x, k):
    return (x << _U(k)) | (x >> _U(64 - k))


@njit(cache=True)
def _next_u64(s):
    result = _rotl(s[1] * _U(5), 7) * _U(9)
    t = s[1] << _U(17)
    s[2] ^= s[0]
    s[3] ^= s[1]
    s[1] ^= s[2]
    s[0] ^= s[3]
    s[2] ^= t
    s[3] = _rotl(s[3], 45)
    return result


@njit(cache=True)
def _uniform_open0(s):
    """Uniform double in (0, 1] (safe for -log)."""
    return (float(_next_u64(s) >> _U(11)) + 1.0) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def _seed_state(seed, stream):
    s = np.empty(4, dtype=np.uint64)
    x = _U(seed) ^ (_U(stream) * _U(0xD1B54A32D192ED03))
    for i in range(4):
        x, z = _splitmix64(x)
        s[i] = z
    # warm-up
    for i in range(16):
        _next_u64(s)
    return s


# ---------------------------------------------------------------------------------------------
# Random walk
# ---------------------------------------------------------------------------------------------
@njit(cache=True)
def _bin_index(edges, r):
    nb = edges.size - 1
    if r >= edges[nb]:
        return nb  # overflow
    return np.searchsorted(edges, r, side="right") - 1


@njit(cache=True)
def _run_batch(albedo, eta, g, n, seed, stream, edges, sum_s, sq_s, sum_m, sq_m, tot):
    """Trace n photons; accumulate per-bin sums / sums of squares (of per-photon weights) into
    the 1D rows sum_s, sq_s, sum_m, sq_m (length nbins + 1, last = overflow) and into tot:
    [sum single, sum multiple, sq single, sq multiple, sum single*multiple, n_steps]."""
    s = _seed_state(seed, stream)
    nb1 = edges.size  # nbins + overflow
    acc_s = np.zeros(nb1)
    acc_m = np.zeros(nb1)
    touched = np.empty(2 * nb1 + 2, dtype=np.int64)
    flag = np.zeros(nb1, dtype=np.uint8)
    two_pi = 2.0 * np.pi
    n_steps = 0
    for _p in range(n):
        x = 0.0
        y = 0.0
        z = 0.0
        ux = 0.0
        uy = 0.0
        uz = 1.0
        w = 1.0
        order = 0
        nt = 0
        ps = 0.0
        pm = 0.0
        while True:
            n_steps += 1
            step = -np.log(_uniform_open0(s))
            if uz < 0.0 and z + step * uz <= 0.0:
                # hit the boundary: move to z = 0, split weight
                t = -z / uz
                x += ux * t
                y += uy * t
                z = 0.0
                fr = _fresnel(eta, -uz)
                esc = w * (1.0 - fr)
                if esc > 0.0 and order >= 1:
                    r = np.sqrt(x * x + y * y)
                    b = _bin_index(edges, r)
                    if flag[b] == 0:
                        flag[b] = 1
                        touched[nt] = b
                        nt += 1
                    if order == 1:
                        acc_s[b] += esc
                        ps += esc
                    else:
                        acc_m[b] += esc
                        pm += esc
                w = w * fr
                if w <= 0.0:
                    break
                uz = -uz
                continue
            x += ux * step
            y += uy * step
            z += uz * step
            # scattering event with implicit capture
            w *= albedo
            order += 1
            if w <= 0.0:
                break
            # Henyey-Greenstein
            xi = _uniform_open0(s)
            if g == 0.0:
                cost = 2.0 * xi - 1.0
            else:
                tmp = (1.0 - g * g) / (1.0 - g + 2.0 * g * xi)
                cost = (1.0 + g * g - tmp * tmp) / (2.0 * g)
                if cost < -1.0:
                    cost = -1.0
                elif cost > 1.0:
                    cost = 1.0
            sint = np.sqrt(max(0.0, 1.0 - cost * cost))
            phi = two_pi * _uniform_open0(s)
            cosp = np.cos(phi)
            sinp = np.sin(phi)
            if abs(uz) > 0.99999:
                ux = sint * cosp
                uy = sint * sinp
                uz = cost if uz > 0.0 else -cost
            else:
                temp = np.sqrt(1.0 - uz * uz)
                nux = sint * (ux * uz * cosp - uy * sinp) / temp + ux * cost
                nuy = sint * (uy * uz * cosp + ux * sinp) / temp + uy * cost
                nuz = -sint * cosp * temp + uz * cost
                ux = nux
                uy = nuy
                uz = nuz
            # Russian roulette
            if w < RR_THRESHOLD:
                if _uniform_open0(s) <= RR_SURVIVAL:
                    w /= RR_SURVIVAL
                else:
                    break
        # per-photon second moments
        for k in range(nt):
            b = touched[k]
            a1 = acc_s[b]
            a2 = acc_m[b]
            sum_s[b] += a1
            sq_s[b] += a1 * a1
            sum_m[b] += a2
            sq_m[b] += a2 * a2
            acc_s[b] = 0.0
            acc_m[b] = 0.0
            flag[b] = 0
        tot[0] += ps
        tot[1] += pm
        tot[2] += ps * ps
        tot[3] += pm * pm
        tot[4] += ps * pm
    tot[5] += n_steps


@njit(cache=True, parallel=True)
def _run_all(albedo, eta, g, counts, seed, edges, sum_s, sq_s, sum_m, sq_m, tot):
    for bi in prange(counts.size):
        _run_batch(albedo, eta, g, counts[bi], seed, bi, edges,
                   sum_s[bi], sq_s[bi], sum_m[bi], sq_m[bi], tot[bi])


def _se(sum_, sq, n):
    mean = sum_ / n
    var = np.maximum(sq / n - mean * mean, 0.0)
    return np.sqrt(var / max(n - 1, 1))


def simulate(albedo, eta, g=0.0, n_photons=100_000, seed=1, edges=None, n_batches=64):
    """Run the MCML-style random walk (see module docstring) and return a dict of tallies.

    Parameters: albedo = sigma_s/sigma_t (single-scattering albedo), eta = n_medium/n_outside,
    g = HG mean cosine, n_photons, seed (int >= 0), edges = annulus edges in mfp (default
    ``default_edges()``; must start at 0 and increase), n_batches = fixed RNG streams.

    Returned keys (all per unit power entering the medium; lengths in mfp):
      edges (mfp, length nb+1); rd_single, rd_multiple: annulus-average Rd in 1/mfp^2 (length nb);
      se_single, se_multiple: their standard errors; total_single, total_multiple, total
      (= sum of escaped weight / N, overflow included) with se_total_single, se_total_multiple,
      se_total; overflow_single, overflow_multiple (weight fraction escaping beyond edges[-1]) and
      their se_*; w_single, w_multiple (weight fraction per annulus, length nb);
      n_photons, seed, n_batches, albedo, eta, g, n_steps (number of free paths traced).
    """
    albedo = float(albedo)
    eta = float(eta)
    g = float(g)
    if not (0.0 <= albedo <= 1.0):
        raise ValueError("albedo must be in [0, 1]")
    if not (eta > 0.0):
        raise ValueError("eta must be > 0")
    if not (-1.0 < g < 1.0):
        raise ValueError("g must be in (-1, 1)")
    if albedo == 1.0:
        # conservative scattering: Russian roulette never triggers; walks are unbounded
        raise ValueError("albedo = 1 is not supported (unbounded walks)")
    edges = default_edges() if edges is None else np.asarray(edges, dtype=np.float64)
    if edges[0] != 0.0 or np.any(np.diff(edges) <= 0.0):
        raise ValueError("edges must start at 0 and increase strictly")
    n_photons = int(n_photons)
    n_batches = int(max(1, min(n_batches, n_photons)))
    counts = np.full(n_batches, n_photons // n_batches, dtype=np.int64)
    counts[: n_photons % n_batches] += 1
    nb1 = edges.size
    sum_s = np.zeros((n_batches, nb1))
    sq_s = np.zeros((n_batches, nb1))
    sum_m = np.zeros((n_batches, nb1))
    sq_m = np.zeros((n_batches, nb1))
    tot = np.zeros((n_batches, 6))
    _run_all(albedo, eta, g, counts, np.uint64(int(seed)), edges, sum_s, sq_s, sum_m, sq_m, tot)
    # fixed-order reduction over batches (deterministic)
    S_s, Q_s, S_m, Q_m, T = (a.sum(axis=0) for a in (sum_s, sq_s, sum_m, sq_m, tot))
    N = n_photons
    area = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    se_w_s = _se(S_s, Q_s, N)
    se_w_m = _se(S_m, Q_m, N)
    ts, tm = T[0] / N, T[1] / N
    var_s = max(T[2] / N - ts * ts, 0.0)
    var_m = max(T[3] / N - tm * tm, 0.0)
    cov = T[4] / N - ts * tm
    var_t = max(var_s + var_m + 2.0 * cov, 0.0)
    d = max(N - 1, 1)
    return {
        "edges": edges.copy(),
        "rd_single": S_s[:-1] / N / area,
        "rd_multiple": S_m[:-1] / N / area,
        "se_single": se_w_s[:-1] / area,
        "se_multiple": se_w_m[:-1] / area,
        "w_single": S_s[:-1] / N,
        "w_multiple": S_m[:-1] / N,
        "overflow_single": S_s[-1] / N,
        "overflow_multiple": S_m[-1] / N,
        "se_overflow_single": se_w_s[-1],
        "se_overflow_multiple": se_w_m[-1],
        "total_single": ts,
        "total_multiple": tm,
        "total": ts + tm,
        "se_total_single": np.sqrt(var_s / d),
        "se_total_multiple": np.sqrt(var_m / d),
        "se_total": np.sqrt(var_t / d),
        "n_photons": N,
        "seed": int(seed),
        "n_batches": n_batches,
        "albedo": albedo,
        "eta": eta,
        "g": g,
        "n_steps": int(T[5]),
    }


# ---------------------------------------------------------------------------------------------
# Stored dataset
# ---------------------------------------------------------------------------------------------
_ARRAY_KEYS = ("rd_single", "rd_multiple", "se_single", "se_multiple")
_SCALAR_KEYS = ("total_single", "total_multiple", "total", "se_total_single",
                "se_total_multiple", "se_total", "overflow_single", "overflow_multiple",
                "se_overflow_single", "se_overflow_multiple", "albedo", "eta", "g",
                "sigma_s_prime", "sigma_a")
_INT_KEYS = ("n_photons", "seed", "n_batches")
_STR_KEYS = ("name", "material", "channel", "kind")


def load_dataset(path=None):
    """Load the committed MC dataset (``tests/data/mc_profiles.npz``, written by
    ``tools/gen_reference_data.py``).

    Returns a list of dicts, one per case, with the keys of ``simulate`` (edges, rd_single,
    rd_multiple, se_single, se_multiple, total_single, total_multiple, total, se_*, overflow_*,
    n_photons, seed, n_batches) plus name, material ('' for synthetic cases), channel
    ('R'/'G'/'B' or ''), kind ('jensen', 'stress' or 'aniso'), sigma_s_prime and sigma_a
    (mm^-1 for Jensen materials, NaN otherwise), eta, g, albedo (= sigma_s/sigma_t in the
    sigma_t = 1 units of the run).  Lengths in mfp, Rd in 1/mfp^2.
    """
    path = DATASET_PATH if path is None else path
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    edges = data["edges"]
    cases = []
    for i in range(data["albedo"].size):
        c = {"edges": edges.copy()}
        for k in _ARRAY_KEYS:
            c[k] = data[k][i].astype(np.float64)
        for k in _SCALAR_KEYS:
            c[k] = float(data[k][i])
        for k in _INT_KEYS:
            c[k] = int(data[k][i])
        for k in _STR_KEYS:
            c[k] = str(data[k][i])
        area = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
        c["w_single"] = c["rd_single"] * area
        c["w_multiple"] = c["rd_multiple"] * area
        cases.append(c)
    return cases
