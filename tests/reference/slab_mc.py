"""Monte Carlo reference for a finite slab (MCML, Wang, Jacques & Zheng 1995, one layer of finite
thickness): the ground truth of thin parts (issue 15, PHYSICS.md §11) for the profiles and for the
volumetric Cycles renders of tools/gen_truth_scenes.py.

Setup: optical units (sigma_t = 1, lengths in mean free paths); a slab 0 <= z <= tau, the same
relative index eta on both faces; a pencil beam (normal incidence, or cosine mu0) enters at the origin along +z
with weight 1 (per unit power entering: no specular term). Free paths -ln(xi); implicit capture
w *= albedo at each scattering event; Henyey-Greenstein phase function g. At a face the weight
w * (1 - Fr(eta, mu)) escapes (exact unpolarised Fresnel; eta = 1 gives Fr = 0) and w * Fr is
reflected (a fresh free path: memoryless). Russian roulette below 1e-4 (survive 1/10, weight x10).

Tallies (per photon, then means and standard errors over photons): escaped weight through the
front face (reflectance R) and the back face (transmittance T), each split into single scattering
(order 1), multiple (order >= 2; at eta != 1 also the beam reflected inside off the back face that
leaves through the front unscattered, order 0) and, for T, the unscattered beam (order 0: exp(-tau)
at eta = 1),
and binned by the exit point's radius in annuli of ``edges`` (Rd(r), Td(r) in 1/mfp^2; also multiple
scattering alone, order >= 2).

Determinism: ``n_batches`` fixed batches, each with its own xoshiro256** stream (the RNG of
``montecarlo``, seeded from (seed, batch)); batches run in parallel (prange) and are reduced in a
fixed order, so a result is the same bits whatever the thread count.
"""
import numpy as np
from numba import njit, prange

from .montecarlo import _bin_index, _fresnel, _seed_state, _uniform_open0, default_edges

__all__ = ["simulate_slab", "single_scattering_reflectance"]

RR_THRESHOLD = 1e-4
RR_SURVIVAL = 0.1
# tot columns: R single, R multiple, T ballistic, T single, T multiple (sums), then their squares
N_TOT = 5


@njit(cache=True)
def _hg(g, xi):
    if g == 0.0:
        return 2.0 * xi - 1.0
    tmp = (1.0 - g * g) / (1.0 - g + 2.0 * g * xi)
    cost = (1.0 + g * g - tmp * tmp) / (2.0 * g)
    return min(1.0, max(-1.0, cost))


@njit(cache=True)
def _run_batch(albedo, tau, eta, g, mu0, n, seed, stream, edges, rad_r, rad_t, rad_m, tot):
    s = _seed_state(seed, stream)
    two_pi = 2.0 * np.pi
    photon = np.zeros(N_TOT)
    for _p in range(n):
        x = 0.0
        y = 0.0
        z = 0.0
        ux = np.sqrt(1.0 - mu0 * mu0)         # 0 exactly at normal incidence
        uy = 0.0
        uz = mu0
        w = 1.0
        order = 0
        photon[:] = 0.0
        while True:
            step = -np.log(_uniform_open0(s))
            hit = -1.0
            face = 0
            if uz < 0.0 and z + step * uz <= 0.0:
                hit = -z / uz
                face = 0
            elif uz > 0.0 and z + step * uz >= tau:
                hit = (tau - z) / uz
                face = 1
            if hit >= 0.0:
                x += ux * hit
                y += uy * hit
                z = 0.0 if face == 0 else tau
                fr = _fresnel(eta, abs(uz))
                esc = w * (1.0 - fr)
                if esc > 0.0:
                    r = np.sqrt(x * x + y * y)
                    b = _bin_index(edges, r)
                    if face == 0:
                        column = 0 if order == 1 else 1
                        rad_r[b] += esc
                    else:
                        column = 2 if order == 0 else (3 if order == 1 else 4)
                        rad_t[b] += esc
                    if order >= 2:
                        rad_m[face, b] += esc
                    photon[column] += esc
                w = w * fr
                if w <= 0.0:
                    break
                uz = -uz
                continue
            x += ux * step
            y += uy * step
            z += uz * step
            w *= albedo
            order += 1
            if w <= 0.0:
                break
            cost = _hg(g, _uniform_open0(s))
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
            if w < RR_THRESHOLD:
                if _uniform_open0(s) <= RR_SURVIVAL:
                    w /= RR_SURVIVAL
                else:
                    break
        for k in range(N_TOT):
            tot[k] += photon[k]
            tot[N_TOT + k] += photon[k] * photon[k]
        tot[2 * N_TOT] += (photon[0] + photon[1]) ** 2
        tot[2 * N_TOT + 1] += (photon[2] + photon[3] + photon[4]) ** 2


@njit(cache=True, parallel=True)
def _run_all(albedo, tau, eta, g, mu0, counts, seed, edges, rad_r, rad_t, rad_m, tot):
    for bi in prange(counts.size):
        _run_batch(albedo, tau, eta, g, mu0, counts[bi], seed, bi, edges, rad_r[bi], rad_t[bi], rad_m[bi], tot[bi])


def simulate_slab(albedo, tau, g=0.0, eta=1.0, n_photons=200_000, seed=1, edges=None, n_batches=64, mu0=1.0):
    """The slab's reflectance and transmittance for a pencil beam (see the module docstring).
    mu0: the cosine of the beam's direction inside the medium to the inward normal (1: normal
    incidence; at eta = 1 the cosine of the angle of incidence); the radial tallies stay radii
    about the entry point. Returns a dict: R, T (totals: T includes the unscattered beam), R_single,
    R_multiple, T_ballistic, T_single, T_multiple, se_R, se_T (standard errors of R and T), the
    radial rd, td (1/mfp^2 per annulus of edges, beyond the last edge dropped), the same of
    multiple scattering alone (rd_multiple, td_multiple: order >= 2) and the inputs."""
    albedo, tau, g, eta, mu0 = float(albedo), float(tau), float(g), float(eta), float(mu0)
    if not 0.0 < mu0 <= 1.0:
        raise ValueError("mu0 (cosine of the beam to the normal) must be in (0, 1]")
    if not 0.0 <= albedo < 1.0:
        raise ValueError("albedo must be in [0, 1)")
    if not tau > 0.0:
        raise ValueError("tau (optical thickness) must be > 0")
    if not -1.0 < g < 1.0:
        raise ValueError("g must be in (-1, 1)")
    if not eta > 0.0:
        raise ValueError("eta must be > 0")
    edges = default_edges() if edges is None else np.asarray(edges, np.float64)
    n_photons = int(n_photons)
    n_batches = int(max(1, min(n_batches, n_photons)))
    counts = np.full(n_batches, n_photons // n_batches, dtype=np.int64)
    counts[: n_photons % n_batches] += 1
    rad_r = np.zeros((n_batches, edges.size))
    rad_t = np.zeros((n_batches, edges.size))
    rad_m = np.zeros((n_batches, 2, edges.size))
    tot = np.zeros((n_batches, 2 * N_TOT + 2))
    _run_all(albedo, tau, eta, g, mu0, counts, np.uint64(int(seed)), edges, rad_r, rad_t, rad_m, tot)
    T = tot.sum(axis=0)
    R_r, R_t, R_m = rad_r.sum(axis=0), rad_t.sum(axis=0), rad_m.sum(axis=0)
    N = float(n_photons)
    means = T[:N_TOT] / N
    R, Tr = means[0] + means[1], means[2] + means[3] + means[4]
    var_r = max(T[2 * N_TOT] / N - R * R, 0.0)
    var_t = max(T[2 * N_TOT + 1] / N - Tr * Tr, 0.0)
    area = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    return {"R": R, "T": Tr, "R_single": means[0], "R_multiple": means[1], "T_ballistic": means[2],
            "T_single": means[3], "T_multiple": means[4], "se_R": np.sqrt(var_r / max(N - 1, 1)),
            "se_T": np.sqrt(var_t / max(N - 1, 1)), "rd": R_r[:-1] / N / area, "td": R_t[:-1] / N / area,
            "rd_multiple": R_m[0, :-1] / N / area, "td_multiple": R_m[1, :-1] / N / area,
            "edges": edges.copy(), "albedo": albedo, "tau": tau, "g": g, "eta": eta, "mu0": mu0,
            "n_photons": n_photons, "seed": int(seed), "n_batches": n_batches}


def single_scattering_reflectance(albedo, tau, n=20_000, mu0=1.0):
    """Closed form of the single-scattering reflectance of an isotropic (g = 0), index-matched slab
    under a beam at cosine mu0 (per unit power entering): R1 = (albedo / 2) ∫_0^1 μ/(μ0 + μ)
    (1 − exp(−τ (1/μ0 + 1/μ))) dμ (the beam scatters at depth z with density e^{−z/μ0}/μ0, 1/(4π) per
    steradian leaves upward with e^{−z/μ}; Chandrasekhar's R1 = (albedo/2)(1 − μ0 ln(1 + 1/μ0)) at
    τ = ∞); midpoint rule in μ."""
    mu = (np.arange(n) + 0.5) / n
    return 0.5 * albedo * float(np.mean(mu / (mu0 + mu) * (1.0 - np.exp(-tau * (1.0 / mu0 + 1.0 / mu)))))
