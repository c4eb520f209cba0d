"""Finite slabs: how much of the light entering a part of thickness d leaves on each side (bpy-free).

The semi-infinite profiles hand a sample's whole multiple-scattering reflectance back to the side
it entered. A part of thickness d (an ear, a nostril wing) reflects less and lets the rest through.
This module gives the two totals of the **multipole** (Donner & Jensen 2005, "Light diffusion in
multi-layered translucent materials") fed by the **extended source** of the light's first
interactions (as quantized diffusion and photon beam diffusion do): a point source at depth z0 is
mirrored in both extrapolated boundaries, z_b = 2 A D (D = (2 sigma_a + sigma_s') / (3 sigma_t'^2),
Grosjean's, the one the profiles' better dipole and quantized diffusion use; A the classical
dipole's boundary factor; the classical D = 1 / (3 sigma_t') made sigma_tr too large at low albedo:
a slab of albedo 0.68 and 8 mean free paths transmitted 0.6x the Monte Carlo's light, now 1.15x), real sources at z_r,i = 2 i (d + 2 z_b) + z0 and images at
z_v,i = 2 i (d + 2 z_b) - z0 - 2 z_b, i = -n .. n. A point source at height z above a plane hands
it 2 pi sgn(z) e^{-s |z|} / (4 pi) of flux (s = sigma_tr), so per unit power scattered at z0

    R(d; z0) = alpha'/2  sum_i [ sgn(z_r,i) e^{-s |z_r,i|}     - sgn(z_v,i) e^{-s |z_v,i|} ]
    T(d; z0) = alpha'/2  sum_i [ sgn(d - z_r,i) e^{-s |d - z_r,i|} - sgn(d - z_v,i) e^{-s |d - z_v,i|} ]

and R(d), T(d) are their averages over z0 with the density sigma_t' e^{-sigma_t' z0} on [0, d]
(Gauss-Legendre in u = 1 - e^{-sigma_t' z0}); the light that crosses without interacting is
not diffusion's. A point source at z0 = 1 / sigma_t' (the multipole as published) puts the source
outside a slab thinner than one mean free path and transmits nothing there; the extended source
does not, and is closer to the finite-slab Monte Carlo at 1-2 mean free paths (docs/accuracy.md
§6). Without absorption R + T = 1 - e^{-sigma_t' d}.

The prepass uses the **ratios** R(d) / R(inf) and T(d) / R(inf) (:func:`slab_factors`): they
scale the material's own semi-infinite table, so the model a layer chose still sets the
thick-part answer. For speed the ratios are tabulated per channel on a grid of optical
thickness and interpolated (log-linear), since one prepass asks for them at every sample.
"""
import functools
import math

import numpy as np

from . import _kernels, _validate as V
from ._jit import HAVE_NUMBA
from .fresnel import jensen_A

PAIRS = 12              # image pairs each side (i = -PAIRS .. PAIRS): converged to < 1e-9 for d >= 0.01 mfp
DEPTH_NODES = 32        # Gauss-Legendre nodes of the depth average
RADIAL_TOLERANCE = 1e-7  # the radial shapes' image series stops where a pair adds less than this share
GRID = np.geomspace(1e-3, 1e3, 241)     # optical thicknesses (sigma_t' d) of the tables; beyond 1e3 thick
SHAPE_NODES = 129       # nodes (uniform in sqrt(r)) the slab shapes are computed on (slab_tables)
SPREAD = 0.5            # the far face's peak opposite the entry averaged over max(l/2, SPREAD d) (slab_tables)


def _totals_optical(alpha, s, zb, tau, pairs=PAIRS, nodes=DEPTH_NODES):
    """(R, T) per unit power entering, optical units (sigma_t' = 1), for arrays alpha/s/zb (C,)
    against tau (K,): (K, C) each. tau = inf: the semi-infinite extended-source dipole."""
    x, w = _legendre(nodes)
    tau = np.asarray(tau, np.float64).reshape(-1, 1, 1)               # (K, 1, 1)
    finite = np.isfinite(tau)
    d = np.where(finite, tau, 0.0)
    umax = np.where(finite, -np.expm1(-d), 1.0)
    u = 0.5 * (x[None, :, None] + 1.0) * umax                          # (K, nodes, 1)
    weights = 0.5 * w[None, :, None] * umax
    z0 = -np.log1p(-np.minimum(u, 1.0 - 1e-16))
    s, zb = s[None, None, :], zb[None, None, :]
    R = np.zeros(np.broadcast_shapes(z0.shape, s.shape))
    T = np.zeros_like(R)
    # semi-infinite: the i = 0 pair only
    R_semi = np.exp(-s * z0) + np.exp(-s * (z0 + 2.0 * zb))
    period = 2.0 * (d + 2.0 * zb)
    for i in range(-int(pairs), int(pairs) + 1):
        zr = i * period + z0
        zv = i * period - z0 - 2.0 * zb
        R += np.sign(zr) * np.exp(-s * np.abs(zr)) - np.sign(zv) * np.exp(-s * np.abs(zv))
        T += np.sign(d - zr) * np.exp(-s * np.abs(d - zr)) - np.sign(d - zv) * np.exp(-s * np.abs(d - zv))
    R = np.where(finite, R, R_semi)
    T = np.where(finite, T, 0.0)
    a = 0.5 * alpha[None, :]
    return (np.clip(a * np.sum(weights * R, axis=1), 0.0, None),
            np.clip(a * np.sum(weights * T, axis=1), 0.0, None))


def _optical(sigma_a, sigma_s_prime, eta):
    sa, ssp, stp, alpha = V.coefficients(np.atleast_1d(sigma_a), np.atleast_1d(sigma_s_prime))
    eta = V.eta_value(eta)
    stp_safe = np.where(stp > 0, stp, 1.0)
    D = (2.0 * sa / stp_safe + alpha) / 3.0                # Grosjean's, as the profiles' better dipole (optical units)
    s = np.sqrt(sa / stp_safe / D)                         # sigma_tr / sigma_t'
    zb = 2.0 * jensen_A(eta) * D
    return stp, alpha * (stp > 0), s, zb


def slab_totals(sigma_a, sigma_s_prime, eta, thickness):
    """(R, T): the extended-source multipole's total diffuse reflectance and transmittance of a
    slab, per unit power entering, shape thickness.shape + C. thickness in the length unit of
    1/sigma; ``np.inf`` gives the semi-infinite (R its total, T = 0). Computed directly (no table)."""
    stp, alpha, s, zb = _optical(sigma_a, sigma_s_prime, eta)
    d = _thickness(thickness)
    tau = d.reshape(-1, 1) * stp[None, :]                     # (K, C)
    R = np.empty(tau.shape)
    T = np.empty(tau.shape)
    for c in range(stp.shape[0]):
        R[:, c], T[:, c] = (v[:, 0] for v in _totals_optical(alpha[c:c + 1], s[c:c + 1], zb[c:c + 1], tau[:, c]))
    return R.reshape(d.shape + stp.shape), T.reshape(d.shape + stp.shape)


@functools.lru_cache(maxsize=8)
def _legendre(nodes):
    """Gauss-Legendre nodes and weights on [-1, 1] (read-only): computed once per count (an
    eigenvalue problem: half the time of a radial shape when made at every call)."""
    return _read_only(*np.polynomial.legendre.leggauss(int(nodes)))


def _thickness(thickness):
    d = np.asarray(thickness, dtype=np.float64)
    if np.any(np.isnan(d)) or np.any(d < 0):
        raise ValueError("thickness: must be >= 0 (np.inf where the part is thick)")
    return d


def slab_factors(sigma_a, sigma_s_prime, eta, thickness):
    """(f_R, f_T), each thickness.shape + C: R(d) / R(inf) and T(d) / R(inf).

    What a part of thickness d reflects and transmits, as fractions of what a semi-infinite medium
    of the same coefficients reflects: the factors the prepass puts on a sample's table
    (core.prepass_gather). f_R is in [0, 1]; f_R + f_T may exceed 1 (a thin part loses less light
    to absorption than a deep one). Where the medium reflects nothing, (1, 0). Interpolated from
    a table over optical thickness (GRID): beyond its end (1), (0); below its start, the first node."""
    stp, alpha, s, zb = _optical(sigma_a, sigma_s_prime, eta)
    return _ratios(thickness, stp, lambda c: _multiple_optical(alpha[c], s[c], zb[c], np.append(GRID, np.inf)))


def _ratios(thickness, sigma_t, totals):
    """(f_R, f_T), each thickness.shape + C, interpolated in log optical thickness from
    ``totals(c)`` = (R, T) of channel c on GRID followed by the semi-infinite (R, 0); (1, 0) where
    the channel reflects nothing (or has sigma_t = 0), (0) beyond the grid, the first node below it."""
    d = _thickness(thickness)
    flat = d.reshape(-1)
    f_R = np.ones((flat.size, sigma_t.size))
    f_T = np.zeros((flat.size, sigma_t.size))
    log_grid = np.log(GRID)
    for c in range(sigma_t.size):
        if not sigma_t[c] > 0:
            continue
        R, T = totals(c)
        semi = R[-1]
        if not semi > 0:
            continue
        tau = flat * sigma_t[c]
        inside = np.isfinite(tau) & (tau <= GRID[-1])
        x = np.log(np.maximum(tau[inside], GRID[0]))
        f_R[inside, c] = np.minimum(np.interp(x, log_grid, R[:-1] / semi), 1.0)
        f_T[inside, c] = np.interp(x, log_grid, T[:-1] / semi)
    return f_R.reshape(d.shape + sigma_t.shape), f_T.reshape(d.shape + sigma_t.shape)


def _multiple_optical(alpha, s, zb, tau):
    """(R, T) of multiple scattering alone: the extended-source multipole (every order from the
    first interaction on) less single scattering in the same reduced, isotropic medium (closed
    form): in a slab under a mean free path most light scatters once, and diffusion counts it."""
    R, T = _totals_optical(np.array([alpha]), np.array([s]), np.array([zb]), tau)
    R_s, T_s = _single_optical(alpha, 0.0, tau)
    return np.clip(R[:, 0] - R_s, 0.0, None), np.clip(T[:, 0] - T_s, 0.0, None)


def _single_optical(albedo, g, tau, nodes=64):
    """(R_s, T_s) of single scattering in a slab of optical thickness tau (K,), normal incidence,
    index-matched, Henyey-Greenstein g: 2 pi albedo ∫0^1 p(-+mu) I(mu) dmu with
    I_R = mu/(1+mu) (1 - e^{-tau (1+mu)/mu}) and I_T = mu (e^{-tau} - e^{-tau/mu}) / (1 - mu)."""
    x, w = _legendre(nodes)
    mu = 0.5 * (x + 1.0)
    w = 0.5 * w
    tau = np.asarray(tau, np.float64).reshape(-1, 1)
    finite = np.isfinite(tau)
    t = np.where(finite, tau, 0.0)

    def hg(cos):
        return (1.0 - g * g) / (4.0 * math.pi * (1.0 + g * g - 2.0 * g * cos) ** 1.5)

    i_r = mu / (1.0 + mu) * np.where(finite, -np.expm1(-t * (1.0 + mu) / mu), 1.0)
    i_t = np.where(finite, mu * (np.exp(-t) - np.exp(-t / mu)) / (1.0 - mu), 0.0)
    factor = 2.0 * math.pi * albedo
    return factor * np.sum(w * hg(-mu) * i_r, axis=1), factor * np.sum(w * hg(mu) * i_t, axis=1)


def single_slab_factors(sigma_a, sigma_s_prime, g, thickness):
    """(f_R, f_T), each thickness.shape + C: single scattering's R_s(d) / R_s(inf) and
    T_s(d) / R_s(inf) for a normal beam (closed-form integrals, index-matched; the ratios are put
    on the single-scattering table, whose own Fresnel terms set the thick answer). sigma_s =
    sigma_s' / (1 - g) per channel, as the single-scattering table."""
    sa = V.nonneg_array("sigma_a", np.atleast_1d(sigma_a))
    ssp = V.nonneg_array("sigma_s_prime", np.atleast_1d(sigma_s_prime))
    g = np.broadcast_to(np.asarray(g, np.float64), sa.shape)
    if np.any(np.abs(g) >= 1.0):
        raise ValueError("g: must be within (-1, 1)")
    ss = ssp / (1.0 - g)
    st = np.where(ss > 0, sa + ss, 0.0)          # no scattering: nothing to reflect, (1, 0)
    return _ratios(thickness, st, lambda c: _single_optical(ss[c] / st[c], float(g[c]), np.append(GRID, np.inf)))


def thin_limit(sigma_a, sigma_s_prime, eta, fraction=1e-3):
    """The thickness (length unit of 1/sigma, per channel) beyond which T(d) / R(inf) < fraction
    (the next node of the table's grid): a part thicker than this in every channel is thick."""
    stp, alpha, s, zb = _optical(sigma_a, sigma_s_prime, eta)
    out = np.zeros(stp.shape)
    for c in range(stp.size):
        if not stp[c] > 0:
            continue
        R, T = _multiple_optical(alpha[c], s[c], zb[c], np.append(GRID, np.inf))
        semi = R[-1]
        if not semi > 0:
            continue
        above = np.flatnonzero(T[:-1] / semi > fraction)
        if len(above):
            out[c] = GRID[min(above[-1] + 1, len(GRID) - 1)] / stp[c]
    return out


# -- the radial shapes: what a slab reflects and transmits at a distance r from the entry point ------

def _radial_optical(alpha, s, zb, tau, r, pairs=PAIRS, nodes=DEPTH_NODES):
    """(R(r), T(r)) per unit power entering, optical units (sigma_t' = 1), one channel: the
    extended-source multipole's exitance at radii r (1-D) on the lit face (R) and the far face (T).
    A point source at signed height z above a face hands it z (1 + s rho) e^{-s rho} / (4 pi rho^3)
    (rho = sqrt(r^2 + z^2)) per unit power: the dipole's flux of Jensen et al. 2001, which
    integrates to the totals of _totals_optical. tau = inf: the semi-infinite pair (T = 0)."""
    x, w = _legendre(nodes)
    finite = math.isfinite(tau)
    d = tau if finite else 0.0
    umax = -math.expm1(-d) if finite else 1.0
    u = 0.5 * (x + 1.0) * umax
    weights = 0.5 * w * umax
    z0 = -np.log1p(-np.minimum(u, 1.0 - 1e-16))[None, :]
    r = np.asarray(r, np.float64).reshape(-1, 1)

    def flux(z):
        rho = np.sqrt(r * r + z * z)
        return z * (1.0 + s * rho) * np.exp(-s * rho) / (4.0 * math.pi * np.maximum(rho, 1e-300) ** 3)

    if not finite:
        R = flux(z0) + flux(z0 + 2.0 * zb)
        T = np.zeros_like(R)
    elif HAVE_NUMBA:
        R, T = np.zeros(r.shape[0]), np.zeros(r.shape[0])
        _kernels.slab_radial_kernel(float(s), float(zb), float(d), np.ascontiguousarray(r[:, 0]),
                                    np.ascontiguousarray(z0[0]), np.ascontiguousarray(weights), int(pairs),
                                    RADIAL_TOLERANCE, R, T)
        return alpha * R, alpha * T
    else:
        R = np.zeros((r.shape[0], nodes))
        T = np.zeros_like(R)
        period = 2.0 * (d + 2.0 * zb)
        # image pairs i = 0, then +-1, +-2, ...: each pair's flux falls with |i| (its sources
        # farther, e^{-s rho} / rho^3), so the series stops where a step adds less than
        # RADIAL_TOLERANCE of what is summed, at every radius (thick slabs: a pair or two)
        for i in range(0, int(pairs) + 1):
            step_R, step_T = np.zeros_like(R), np.zeros_like(T)
            for j in ((0,) if i == 0 else (i, -i)):
                zr = j * period + z0
                zv = j * period - z0 - 2.0 * zb
                step_R += flux(zr) - flux(zv)
                step_T += flux(d - zr) - flux(d - zv)
            R += step_R
            T += step_T
            if i > 0 and all(np.all(np.abs(step) @ weights <= RADIAL_TOLERANCE * np.abs(total) @ weights)
                             for step, total in ((step_R, R), (step_T, T))):
                break
    return alpha * (R * weights).sum(axis=1), alpha * (T * weights).sum(axis=1)


def slab_profiles(sigma_a, sigma_s_prime, eta, thickness, r, channels=None):
    """(R, T), each (len(r), C): the extended-source multipole's radial exitance per unit power
    entering (1 / length^2) at lateral distance r from the entry point, on the lit face (R) and on
    the far face (T), for a slab of thickness d (length unit of 1/sigma; np.inf: the semi-infinite
    medium, T = 0). Their integrals 2 pi ∫ R r dr, 2 pi ∫ T r dr are slab_totals'. ``channels``:
    only those computed (the others 0)."""
    stp, alpha, s, zb = _optical(sigma_a, sigma_s_prime, eta)
    r = np.asarray(r, np.float64).reshape(-1)
    d = float(_thickness(thickness))
    R = np.zeros((r.size, stp.size))
    T = np.zeros((r.size, stp.size))
    for c in range(stp.size) if channels is None else channels:
        if stp[c] > 0 and alpha[c] > 0:
            R[:, c], T[:, c] = (v * stp[c] ** 2 for v in _radial_optical(alpha[c], s[c], zb[c], d * stp[c], r * stp[c]))
    return np.clip(R, 0.0, None), np.clip(T, 0.0, None)


def shape_ratios(sigma_a, sigma_s_prime, eta, thickness, r):
    """(S_R, S_T), each (len(r), C): R(r; d) / R(r; inf) and T(r; d) / R(r; inf) of slab_profiles:
    what the semi-infinite profile's shape becomes in a part of thickness d (on the lit face
    narrower; the far face's T(r) is wider than R(r; inf) for thick parts). docs/accuracy.md §6."""
    R, T = slab_profiles(sigma_a, sigma_s_prime, eta, thickness, r)
    R_inf = slab_profiles(sigma_a, sigma_s_prime, eta, np.inf, r)[0]
    ok = R_inf > 0
    inverse = np.where(ok, 1.0 / np.where(ok, R_inf, 1.0), 0.0)
    return np.where(ok, R * inverse, 1.0), T * inverse


def slab_tables(lut, sigma_a, sigma_s_prime, eta, thickness):
    """(lit, far): the layer's table ``lut`` reshaped for a part of thickness d, each with the
    table's total:

    * lit: Rd(r) x S_R(r; d) (shape_ratios), read at the distance from the entry point: the layer's
      own near-source shape, less the far part that the slab's far boundary takes away;
    * far: the multipole's T(r; d), read at the distance from the point opposite the entry (one
      thickness along -N), its 1/r peak there (diffusion's sources at the far face) averaged out
      over max(l/2, SPREAD d) (r -> sqrt(r^2 + that^2), l = 1/sigma_t' per channel).
    """
    d = float(_thickness(thickness))
    # the shapes are smooth in sqrt(r): computed on SHAPE_NODES nodes, interpolated onto the table's
    k = np.linspace(0.0, 1.0, SHAPE_NODES)
    coarse = lut.r_max * k * k
    at = np.sqrt(lut.r / lut.r_max)
    S_R = shape_ratios(sigma_a, sigma_s_prime, eta, d, coarse)[0]
    stp = _optical(sigma_a, sigma_s_prime, eta)[0]
    lit = np.empty_like(lut.values)
    far = np.zeros_like(lut.values)
    for c in range(stp.size):
        lit[:, c] = lut.values[:, c] * np.interp(at, k, S_R[:, c])
        if stp[c] > 0:
            spread = np.sqrt(coarse * coarse + max(0.5 / stp[c], SPREAD * d) ** 2)
            far[:, c] = np.interp(at, k, slab_profiles(sigma_a, sigma_s_prime, eta, d, spread, channels=[c])[1][:, c])
    return lut.reshaped(lit), lut.reshaped(far)


# -- what ignoring a part's thickness costs: the per-object auto of Thin Parts (profiles.auto) ----------

OPTION_TAUS = np.geomspace(0.01, 1e3, 31)   # optical thicknesses the options' errors are tabulated at
OPTION_RADII = 96                           # radial nodes of the shape errors (geometric, from 1e-3 mfp)


@functools.lru_cache(maxsize=256)          # per medium channel, kept for the session
def _option_errors_optical(alpha, s, zb):
    """(e_off, e_thin, transmitted), each len(OPTION_TAUS) and read-only, one channel in optical
    units: at each thickness T(d) / R(inf) of multiple scattering (the thin region's test) and the
    relative error (a share of the semi-infinite reflectance) of

    * off: the semi-infinite medium instead of the slab: (1 - f_R) too much reflected + f_T missing
      transmission (multiple scattering, _multiple_optical);
    * thin: Thin Parts without Slab Shapes: the slab's totals with Rd's radial shape: half the L1
      distance between the slab's lit-face R(r; d) and Rd(r) x (their ratio of totals), plus the
      same between its far-face T(r; d) and Rd(sqrt(r^2 + d^2)) normalised to T's total (the light a
      far-side sample hands the near side through the part), over the semi-infinite total."""
    R_tot, T_tot = _multiple_optical(alpha, s, zb, np.append(OPTION_TAUS, np.inf))
    semi = R_tot[-1]
    if not semi > 0:
        return _read_only(np.zeros(OPTION_TAUS.size), np.zeros(OPTION_TAUS.size), np.zeros(OPTION_TAUS.size))
    transmitted = T_tot[:-1] / semi
    e_off = np.clip(1.0 - R_tot[:-1] / semi, 0.0, None) + transmitted
    # radii to where the semi-infinite profile has fallen by e^-30 (or 50 mfp), thickness included
    r_far = max(50.0, 30.0 / max(s, 1e-6))
    e_thin = np.zeros(OPTION_TAUS.size)
    for k, tau in enumerate(OPTION_TAUS):
        r = np.concatenate(([0.0], np.geomspace(1e-3, r_far + 2.0 * tau, OPTION_RADII)))
        dA = np.zeros_like(r)                     # trapezoid weights of the area integral 2 pi r dr
        seg = np.diff(r)
        dA[:-1] += np.pi * seg * r[:-1]
        dA[1:] += np.pi * seg * r[1:]
        R_inf = _radial_optical(alpha, s, zb, np.inf, r)[0]
        R_d, T_d = _radial_optical(alpha, s, zb, float(tau), r)
        inf_total = R_inf @ dA
        if not inf_total > 0:
            continue
        lit = 0.5 * np.abs(R_d - R_inf * ((R_d @ dA) / inf_total)) @ dA
        across = _radial_optical(alpha, s, zb, np.inf, np.sqrt(r * r + tau * tau))[0]
        across_total = across @ dA
        far = 0.5 * np.abs(T_d - across * ((T_d @ dA) / across_total)) @ dA if across_total > 0 else T_d @ dA
        e_thin[k] = (lit + far) / inf_total
    return _read_only(e_off, e_thin, transmitted)


def _read_only(*arrays):
    """The arrays, made read-only (cached values that every caller shares)."""
    for a in arrays:
        a.flags.writeable = False
    return arrays


def thin_option_errors(sigma_a, sigma_s_prime, eta, thickness, areas, fraction=1e-3):
    """({"off": e, "thin_parts": e}, thin share): the predicted relative error (per channel, C) of
    treating a part's samples as thick ("off") or of Thin Parts without Slab Shapes, for a medium and
    the samples' thickness (length unit of 1/sigma; np.inf: no far side within reach) and areas.

    The error is the area-weighted RMS of each sample's error at its thickness
    (_option_errors_optical, interpolated in log optical thickness) over the part's **thin region**:
    the samples where the slab transmits more than ``fraction`` of the semi-infinite reflectance
    (those Thin Parts treats as thin; elsewhere every option gathers the same). It is the error of
    that region, as one sees an ear, not diluted by the rest of the head; 0 where there is none.
    Thin share (C): that region's share of the area. Slab Shapes is the reference the two are
    measured against (the slab's own shapes): its own residual is not predicted here.
    docs/accuracy.md §7."""
    stp, alpha, s, zb = _optical(sigma_a, sigma_s_prime, eta)
    d = _thickness(thickness).reshape(-1)
    w = np.asarray(areas, np.float64).reshape(-1)
    if w.shape != d.shape or np.any(~np.isfinite(w)) or np.any(w < 0):
        raise ValueError("areas: one finite area >= 0 per thickness (got {} for {})".format(w.shape, d.shape))
    out = {"off": np.zeros(stp.size), "thin_parts": np.zeros(stp.size)}
    share = np.zeros(stp.size)
    total = w.sum()
    if not total > 0:
        return out, share
    log_taus = np.log(OPTION_TAUS)
    for c in range(stp.size):
        if not (stp[c] > 0 and alpha[c] > 0):
            continue
        e_off, e_thin, transmitted = _option_errors_optical(float(alpha[c]), float(s[c]), float(zb[c]))
        tau = d * stp[c]
        inside = np.flatnonzero(np.isfinite(tau) & (tau <= OPTION_TAUS[-1]))
        x = np.log(np.maximum(tau[inside], OPTION_TAUS[0]))
        transmits = np.interp(x, log_taus, transmitted) > fraction
        rows, x = inside[transmits], x[transmits]
        region = float(w[rows].sum())
        if not region > 0:
            continue
        share[c] = region / total
        for name, errors in (("off", e_off), ("thin_parts", e_thin)):
            e = np.interp(x, log_taus, errors)
            out[name][c] = math.sqrt(float(w[rows] @ (e * e)) / region)
    return out, share

