"""Multiple-scattering diffusion profiles Rd(r) for a normally incident beam on a semi-infinite medium.

All three models of the S(wi)SS paper, per unit power *entering* the medium (no entry Fresnel),
in 1/length^2, with their exact cumulative energy ``∫0^R 2 pi r Rd dr`` in closed form:

* ``dipole``        classical dipole, Jensen et al. 2001 (PHYSICS.md §2): flux term only, D = 1/(3 sigma_t').
* ``better_dipole`` d'Eon 2012 (PHYSICS.md §3): Grosjean D, Rd = alpha'^2 (C_phi phi + C_E E).
* ``qd``            quantized diffusion, d'Eon & Irving 2011 (PHYSICS.md §4): the extended source
                    Q(z) = alpha' sigma_t' exp(-sigma_t' z) with the time-resolved Green's function
                    quantized into Gaussians; bins chosen from a tolerance (:func:`qd_gaussians`).

Shapes: ``r`` of shape S against coefficients of shape C gives S + C (e.g. (N,) x (3,) -> (N, 3)).
Every model obeys similarity scaling Rd(r; k sigma) = k^2 Rd(k r; sigma); the QD bins are built in
optical units (sigma_t' = 1) and scaled, so they depend only on (alpha', eta, tolerance).
"""
import functools
import math

import numpy as np

from . import _validate as V
from .fresnel import boundary_constants, jensen_A
from ._jit import HAVE_NUMBA
from .special import erfcx

FOUR_PI = 4.0 * math.pi


coefficients = V.coefficients


def _outer(r, coef_shape):
    """r reshaped to broadcast against coefficient arrays: result shape r.shape + coef_shape."""
    r = np.asarray(r, dtype=np.float64)
    if not np.all(np.isfinite(r)) or np.any(r < 0):
        raise ValueError("r: radii must be finite and >= 0")
    return r.reshape(r.shape + (1,) * len(coef_shape))


def _exp_diff(sigma, a, b, d=None):
    """(exp(-sigma a) - exp(-sigma b)) / sigma for b >= a, stable as sigma -> 0 (limit b - a).

    ``d`` = b - a may be passed when it is known more accurately than the difference of a and b.
    """
    d = b - a if d is None else d
    x = sigma * d
    small = x < 1e-8
    with np.errstate(invalid="ignore", divide="ignore"):
        val = np.exp(-sigma * a) * np.where(small, d * (1.0 - 0.5 * x), -np.expm1(-x) / np.where(small, 1.0, sigma))
    return val


def _flux_point(rho2, z, sigma_tr):
    """Normal flux of a unit point source at depth z through the plane: z (1 + s rho) e^{-s rho} / (4 pi rho^3)."""
    rho = np.sqrt(rho2)
    return z * (1.0 + sigma_tr * rho) * np.exp(-sigma_tr * rho) / (FOUR_PI * rho2 * rho)


def _flux_point_cumulative(R, z, sigma_tr):
    """∫0^R 2 pi r (flux of a point source at depth z) dr = (e^{-s z} - z e^{-s rho}/rho)/2, rho = sqrt(R^2+z^2)."""
    rho = np.sqrt(R * R + z * z)
    # e^{-s z} - (z/rho) e^{-s rho} = e^{-s z}(1 - z/rho) + (z/rho)(e^{-s z} - e^{-s rho}); 1 - z/rho = R^2/(rho(rho+z))
    return 0.5 * (np.exp(-sigma_tr * z) * R * R / (rho * (rho + z)) + (z / rho) * sigma_tr * _exp_diff(sigma_tr, z, rho))


def _fluence_dipole_cumulative(R, zr, zv_abs, sigma_tr, D):
    """∫0^R 2 pi r [phi_real - phi_image] dr for the better dipole, phi = e^{-s rho}/(4 pi D rho).

    = (1/(2D)) [ (e^{-s zr} - e^{-s zv})/s - (e^{-s rho_r} - e^{-s rho_v})/s ]; both brackets are
    written as differences known in closed form, so there is no cancellation at R >> zv or s = 0.
    """
    rho_r = np.sqrt(R * R + zr * zr)
    rho_v = np.sqrt(R * R + zv_abs * zv_abs)
    d_rho = (zv_abs * zv_abs - zr * zr) / (rho_r + rho_v)
    return (_exp_diff(sigma_tr, zr, zv_abs) - _exp_diff(sigma_tr, rho_r, rho_v, d_rho)) / (2.0 * D)


# --------------------------------------------------------------------------------------------------
# classical dipole (Jensen et al. 2001)

def _dipole_params(stp, alpha, sa, eta):
    stp_safe = np.where(stp > 0, stp, 1.0)
    D = 1.0 / (3.0 * stp_safe)
    sigma_tr = np.sqrt(3.0 * sa * stp)
    zr = 1.0 / stp_safe
    zv = zr + 4.0 * jensen_A(eta) * D          # image height above the surface, zv+ = zr + 4AD
    return alpha * (stp > 0), sigma_tr, zr, zv


def dipole_rd(r, sigma_a, sigma_s_prime, eta):
    sa, ssp, stp, alpha = coefficients(sigma_a, sigma_s_prime)
    R = _outer(r, stp.shape)
    a, s, zr, zv = _dipole_params(stp, alpha, sa, V.eta_value(eta))
    return a * (_flux_point(R * R + zr * zr, zr, s) + _flux_point(R * R + zv * zv, zv, s))


def dipole_cumulative(r, sigma_a, sigma_s_prime, eta):
    sa, ssp, stp, alpha = coefficients(sigma_a, sigma_s_prime)
    R = _outer(r, stp.shape)
    a, s, zr, zv = _dipole_params(stp, alpha, sa, V.eta_value(eta))
    return np.maximum(a * (_flux_point_cumulative(R, zr, s) + _flux_point_cumulative(R, zv, s)), 0.0)


def dipole_total(sigma_a, sigma_s_prime, eta):
    """(alpha'/2)(e^{-s zr} + e^{-s zv}) = J01's closed form (alpha'/2)(1 + e^{-4/3 A sqrt(3(1-a'))}) e^{-sqrt(3(1-a'))}."""
    sa, ssp, stp, alpha = coefficients(sigma_a, sigma_s_prime)
    a, s, zr, zv = _dipole_params(stp, alpha, sa, V.eta_value(eta))
    return 0.5 * a * (np.exp(-s * zr) + np.exp(-s * zv))


# --------------------------------------------------------------------------------------------------
# better dipole (d'Eon 2012)

def _better_params(sa, ssp, stp, alpha, eta):
    c_phi, c_e, A = boundary_constants(eta)
    stp_safe = np.where(stp > 0, stp, 1.0)
    D = (2.0 * sa + ssp) / (3.0 * stp_safe * stp_safe)      # Grosjean: (2 - alpha')/(3 sigma_t')
    D = np.where(stp > 0, D, 1.0)
    sigma_tr = np.sqrt(sa / D)
    zr = 1.0 / stp_safe
    zb = 2.0 * A * D
    zv_abs = zr + 2.0 * zb                                   # image at z = -zr - 2 zb
    weight = alpha * alpha * (stp > 0)
    return weight, c_phi, c_e, D, sigma_tr, zr, zv_abs


def better_dipole_rd(r, sigma_a, sigma_s_prime, eta):
    sa, ssp, stp, alpha = coefficients(sigma_a, sigma_s_prime)
    R = _outer(r, stp.shape)
    w, c_phi, c_e, D, s, zr, zv = _better_params(sa, ssp, stp, alpha, V.eta_value(eta))
    dr = np.sqrt(R * R + zr * zr)
    dv = np.sqrt(R * R + zv * zv)
    phi = (np.exp(-s * dr) / dr - np.exp(-s * dv) / dv) / (FOUR_PI * D)
    flux = _flux_point(dr * dr, zr, s) + _flux_point(dv * dv, zv, s)
    return w * (c_phi * np.maximum(phi, 0.0) + c_e * flux)


def better_dipole_cumulative(r, sigma_a, sigma_s_prime, eta):
    sa, ssp, stp, alpha = coefficients(sigma_a, sigma_s_prime)
    R = _outer(r, stp.shape)
    w, c_phi, c_e, D, s, zr, zv = _better_params(sa, ssp, stp, alpha, V.eta_value(eta))
    phi = np.maximum(_fluence_dipole_cumulative(R, zr, zv, s, D), 0.0)   # rounding at R -> 0
    flux = _flux_point_cumulative(R, zr, s) + _flux_point_cumulative(R, zv, s)
    return np.maximum(w * (c_phi * phi + c_e * flux), 0.0)


def better_dipole_total(sigma_a, sigma_s_prime, eta):
    sa, ssp, stp, alpha = coefficients(sigma_a, sigma_s_prime)
    w, c_phi, c_e, D, s, zr, zv = _better_params(sa, ssp, stp, alpha, V.eta_value(eta))
    phi = _exp_diff(s, zr, zv) / (2.0 * D)
    flux = 0.5 * (np.exp(-s * zr) + np.exp(-s * zv))
    return w * (c_phi * phi + c_e * flux)


# --------------------------------------------------------------------------------------------------
# quantized diffusion (d'Eon & Irving 2011)

# First bin edge in optical units (sigma_t' tau_1): the first Gaussian has width ~ sqrt(2 D tau_1)
# ~ 0.008 mfp, far inside the 0.05 mfp where diffusion profiles are compared at all (PHYSICS §4.7).
QD_FIRST_EDGE = 1e-4
QD_MAX_EDGE = 1e13           # tau cap in optical units when sigma_a = 0 (tail energy ~ 1e-7)
QD_MAX_RATIO = 1.618         # golden ratio (ray_engine's choice), the coarsest bins we use
QD_MIN_RATIO = 1.02
# Measured shape error of moment-matched bins: energy-weighted mean |R/R_fine - 1| over 0.05-30 mfp
# ~= QD_SHAPE_ERROR_COEF * (ratio - 1)^2 for alpha' in [0.3, 1], eta 1.3 (0.0039-0.0043 at the golden
# ratio, 0.0003-0.0004 at 1.15). Regenerated by tools/bench_profiles.py; asserted in the tests.
QD_SHAPE_ERROR_COEF = 0.012
_GL_T, _GL_W = np.polynomial.legendre.leggauss(4)
_GL_T = 0.5 * (_GL_T + 1.0)
_GL_W = 0.5 * _GL_W


def _qd_depth_weights(v, alpha, D, m):
    """w_phi(v, m) and w_E(v, m) for the source alpha' e^{-z} (sigma_t' = 1), PHYSICS.md §4 step 3."""
    sqrt2v = np.sqrt(2.0 * v)
    gauss = np.exp(-m * m / (2.0 * v))
    w_phi = 0.5 * alpha * gauss * erfcx((m + v) / sqrt2v)
    w_e = D * (alpha * gauss / np.sqrt(2.0 * math.pi * v) - w_phi)
    return w_phi, np.maximum(w_e, 0.0)


def qd_ratio_for(tolerance):
    """Time-bin ratio whose predicted shape error is tolerance/2 (clamped to [1.02, 1.618])."""
    ratio = 1.0 + math.sqrt(0.5 * tolerance / QD_SHAPE_ERROR_COEF)
    return min(QD_MAX_RATIO, max(QD_MIN_RATIO, ratio))


def _qd_terms(alpha, eta, ratio, first_edge=QD_FIRST_EDGE):
    """Gaussians of the QD profile in optical units: (variance v_i, weight W_i), R(r) = sum W_i G2(v_i, r).

    Time bins [tau_i, tau_i+1] grow geometrically by ``ratio`` from ``first_edge`` up to where
    e^{-sigma_a tau} is negligible. Each bin's weight is the exact bin integral of
    alpha' e^{-sigma_a t} w_R(2 D t) (4-point Gauss-Legendre; the first bin with t = tau_1 u^2 for
    its t^{-1/2} flux singularity) and its Gaussian sits at the weighted mean variance, so the
    quantization keeps the energy and the second moment r^2 of every bin exactly. d'Eon & Irving
    take the weight at the bin's mid-point instead, which biases the profile ~1.9 % low at the golden
    ratio (PHYSICS.md §4.7); with moment matching the total is exact and the shape error is 0.4 %.
    """
    c_phi, c_e, A = boundary_constants(eta)
    sa = 1.0 - alpha
    D = (2.0 * sa + alpha) / 3.0                             # Grosjean, optical units
    zb = 2.0 * A * D
    tau_max = QD_MAX_EDGE if sa <= 0 else min(QD_MAX_EDGE, 50.0 / sa)   # e^{-sigma_a tau} < 2e-22 beyond
    n = int(math.ceil(math.log(tau_max / first_edge) / math.log(ratio))) + 1
    edges = np.concatenate(([0.0], first_edge * ratio ** np.arange(n)))
    lo, hi = edges[:-1, None], edges[1:, None]
    t = lo + (hi - lo) * _GL_T[None, :]
    jac = (hi - lo) * _GL_W[None, :]
    t[0] = hi[0] * _GL_T ** 2
    jac[0] = hi[0] * 2.0 * _GL_T * _GL_W
    v = 2.0 * D * t
    phi0, e0 = _qd_depth_weights(v, alpha, D, 0.0)
    phib, eb = _qd_depth_weights(v, alpha, D, 2.0 * zb)
    w_r = c_phi * np.maximum(phi0 - phib, 0.0) + c_e * (e0 + eb)    # fluence zero at z = -zb
    energy = alpha * np.exp(-sa * t) * w_r * jac
    W = energy.sum(axis=1)
    v_mean = (energy * v).sum(axis=1) / np.where(W > 0, W, 1.0)
    return np.where(W > 0, v_mean, v[:, -1]), W


def qd_continuous_total(alpha, eta):
    """Total of the continuous extended-source model that QD quantizes (PHYSICS.md §4.7), optical units."""
    c_phi, c_e, A = boundary_constants(eta)
    alpha = np.asarray(alpha, dtype=np.float64)
    sa = 1.0 - alpha
    D = (2.0 * sa + alpha) / 3.0
    s = np.sqrt(sa / D)
    zb = 2.0 * A * D
    x = np.exp(-2.0 * zb * s)
    with np.errstate(invalid="ignore", divide="ignore"):
        phi = np.where(s > 1e-12, -np.expm1(-2.0 * zb * s) / np.where(s > 1e-12, 2.0 * D * s, 1.0), zb / D)
    return alpha * alpha / (1.0 + s) * (c_phi * phi + c_e * (1.0 + x) / 2.0)


@functools.lru_cache(maxsize=4096)
def qd_gaussians(alpha, eta, tolerance=1e-3):
    """QD Gaussians (v, W, ratio) in optical units for one channel, bins chosen to ``tolerance``.

    The ratio comes from :func:`qd_ratio_for`; trailing Gaussians whose summed weight is below
    1e-3 tolerance of the total are dropped (their energy lies far beyond any LUT range).
    """
    alpha = float(alpha)
    if alpha <= 0.0:
        return np.ones(1), np.zeros(1), QD_MAX_RATIO
    ratio = qd_ratio_for(tolerance)
    v, w = _qd_terms(alpha, eta, ratio)
    tail = np.cumsum(w[::-1])[::-1]
    keep = max(1, int(np.searchsorted(-tail, -1e-3 * tolerance * w.sum())))
    return v[:keep].copy(), w[:keep].copy(), ratio


def qd_table(alpha_arr, eta, tolerance):
    """Padded (K, C) arrays of QD variances and weights (optical units) for per-channel alphas."""
    flat = np.atleast_1d(alpha_arr).ravel()
    terms = [qd_gaussians(float(a), float(eta), float(tolerance))[:2] for a in flat]
    k = max(len(v) for v, _ in terms)
    V_ = np.full((k, flat.size), 1e300)         # padding: an infinitely wide Gaussian of weight 0
    W_ = np.zeros((k, flat.size))
    for c, (v, w) in enumerate(terms):
        V_[: len(v), c] = v
        W_[: len(w), c] = w
    return V_, W_


def _qd_setup(sigma_a, sigma_s_prime, eta, tolerance):
    sa, ssp, stp, alpha = coefficients(sigma_a, sigma_s_prime)
    eta = V.eta_value(eta)
    tolerance = V.tolerance_value(tolerance)
    V_, W_ = qd_table(alpha, eta, tolerance)
    return stp, V_, W_


def qd_rd_table(r, stp, V_, W_):
    """QD profile from precomputed Gaussians (see :func:`qd_table`), r (N,) -> (N, C)."""
    flat_r = np.ascontiguousarray(np.asarray(r, dtype=np.float64).ravel())
    stp_c = np.ascontiguousarray(stp.ravel())
    if HAVE_NUMBA and flat_r.size * V_.shape[0] >= 4096:
        from ._kernels import qd_rd_kernel
        out = np.empty((flat_r.size, stp_c.size))
        qd_rd_kernel(flat_r, stp_c, V_, W_, out)
        return out
    x = flat_r[:, None] * stp_c[None, :]             # optical radius, (N, C)
    out = np.zeros_like(x)
    for k in range(V_.shape[0]):                     # loop over Gaussians keeps memory at N x C
        v = V_[k]
        out += W_[k] * np.exp(-x * x / (2.0 * v)) / (2.0 * math.pi * v)
    out *= stp_c[None, :] ** 2                       # similarity scaling
    return out


def qd_cumulative_table(r, stp, V_, W_):
    """QD energy within r from precomputed Gaussians, r (N,) -> (N, C)."""
    flat_r = np.ascontiguousarray(np.asarray(r, dtype=np.float64).ravel())
    stp_c = np.ascontiguousarray(stp.ravel())
    if HAVE_NUMBA:
        from ._kernels import qd_cumulative_kernel
        out = np.empty((flat_r.size, stp_c.size))
        qd_cumulative_kernel(flat_r, stp_c, V_, W_, out)
        return out
    x = flat_r[:, None] * stp_c[None, :]
    out = np.zeros_like(x)
    for k in range(V_.shape[0]):
        out += W_[k] * -np.expm1(-x * x / (2.0 * V_[k]))
    return out


def _near_source_terms(stp, alpha, eta, R, cumulative, tolerance):
    """Light the kappa correction removes: profile (scaled) or cumulative energy, per channel."""
    from . import near_source as NS
    flat_r = np.asarray(R, dtype=np.float64).ravel()
    out = np.zeros((flat_r.size, stp.size))
    for c, (st, a) in enumerate(zip(stp.ravel(), alpha.ravel())):
        if st <= 0 or a <= 0:
            continue
        x = flat_r * st
        if cumulative:
            out[:, c] = NS.removed_cumulative(x, float(a), eta, tolerance)
        else:
            out[:, c] = NS.removed_fraction_table(x, float(a), eta, tolerance)   # the caller multiplies
    return out


def _qd_corrected(values, stp, alpha, eta, R, cumulative, tolerance):
    if cumulative:
        return np.maximum(values - _near_source_terms(stp, alpha, eta, R, True, tolerance), 0.0)
    return values * (1.0 - _near_source_terms(stp, alpha, eta, R, False, tolerance))


def qd_rd(r, sigma_a, sigma_s_prime, eta, tolerance=1e-3, near_source=False):
    stp, V_, W_ = _qd_setup(sigma_a, sigma_s_prime, eta, tolerance)
    R = np.asarray(r, dtype=np.float64)
    _outer(R, ())                                     # validates r
    out = qd_rd_table(R, stp, V_, W_)
    if near_source:
        alpha = coefficients(sigma_a, sigma_s_prime)[3]
        out = _qd_corrected(out, stp, alpha, V.eta_value(eta), R, False, tolerance)
    return out.reshape(R.shape + stp.shape)


def qd_cumulative(r, sigma_a, sigma_s_prime, eta, tolerance=1e-3, near_source=False):
    stp, V_, W_ = _qd_setup(sigma_a, sigma_s_prime, eta, tolerance)
    R = np.asarray(r, dtype=np.float64)
    _outer(R, ())
    out = qd_cumulative_table(R, stp, V_, W_)
    if near_source:
        alpha = coefficients(sigma_a, sigma_s_prime)[3]
        out = _qd_corrected(out, stp, alpha, V.eta_value(eta), R, True, tolerance)
    return out.reshape(R.shape + stp.shape)


def qd_total(sigma_a, sigma_s_prime, eta, tolerance=1e-3, near_source=False):
    stp, V_, W_ = _qd_setup(sigma_a, sigma_s_prime, eta, tolerance)
    total = W_.sum(axis=0)
    if near_source:
        from . import near_source as NS
        alpha = coefficients(sigma_a, sigma_s_prime)[3].ravel()
        total = total - np.array([NS.removed_total(float(a), V.eta_value(eta), tolerance) for a in alpha])
    return np.maximum(total, 0.0).reshape(stp.shape)


PROFILE = {
    "dipole": (dipole_rd, dipole_cumulative, dipole_total),
    "better_dipole": (better_dipole_rd, better_dipole_cumulative, better_dipole_total),
    "qd": (qd_rd, qd_cumulative, qd_total),
}
