"""Near-source correction for quantized diffusion (kappa of Habel, Christensen & Jarosz 2013).

The extended-source diffusion profile overestimates light that leaves close to where it entered
from shallow depths (PHYSICS.md §4.7, §8d: QD and PBD without kappa are 4-5x too high at
r = 0.025/sigma_t'). Photon beam diffusion multiplies each depth's dipole by
kappa = 1 - exp(-2 sigma_t' (d_r + z)) (pbrt-v3 ``BeamDiffusionMS``). QD integrates the depths
analytically, so the correction is applied as the fraction of each radius' light that kappa
removes from the continuous extended source:

    R_QD,kappa(r) = R_QD(r) (1 - f(x)),   f(x) = Delta(x) / R_ext(x)  in [0, 1),  x = sigma_t' r,
    R_ext(x) = alpha' ∫0^inf Q(z) [C_phi phi(z, x) + C_E E(z, x)] dz,
    Delta(x) = alpha' ∫0^inf Q(z) e^{-2 (d_r + z)} [C_phi phi(z, x) + C_E E(z, x)] dz,

where phi, E are the better-dipole fluence and flux of a unit source at depth z (image at
z + 2 z_b). Where QD equals the continuous source (x >~ 0.05) this is exactly R_ext - Delta; near
the source it stays non-negative where QD's first time bin has flattened the 1/r peak. Both
z-integrals use z = x sinh(t), which takes out the 1/d^2 peak at z ~ x. The energy removed,
∫ 2 pi r f R_QD dr, is integrated numerically on a sqrt grid (trapezoid in u = sqrt(x / X_MAX)
of a smooth integrand) and cached per (alpha', eta, QD tolerance). Optical units (sigma_t' = 1).

Measured against the Monte Carlo (tools/bench_profiles.py): the median shape error over the
Jensen materials falls from 5.9 % (QD) to 2.6 % (extended source with pbrt's kappa), and the
absolute error from 9.6 % to 4.9 %; with the members measured per channel (near_source_fit.py,
docs/physics.md §2.2) to 1.8 % (fit "shape"), or the absolute error to 3.2 % (fit "total").

The family. pbrt's kappa is one member of kappa = 1 - w exp(-2 s sigma_t' (d_r + z)): ``scale`` s
stretches the depth over which light near the source is removed (s < 1: further), ``weight`` w in
[0, 1] how much of it (the removed light is linear in w, so only s enters the cached tables). pbrt:
s = w = 1. Measured against the Monte Carlo, kappa removes too much at low albedo (QD alone is
better below alpha' ~ 0.6) and too little too close in forward-scattering media (g = 0.8: the
low-order light that leaves near the source has hardly turned, so the deficit reaches further
than one reduced free path). near_source_fit.py holds the (s, w) measured per (alpha', eta, g).
"""
import functools
import math

import numpy as np

from ._jit import HAVE_NUMBA, njit
from .fresnel import boundary_constants
from .qd import qd_gaussians, qd_rd_table

X_MAX = 30.0                 # Delta is taken as 0 beyond: e^{-2 x} < 1e-26 for pbrt's kappa; at the fits' smallest
                             # scale (1/8) the light removed beyond is < 1.2e-6 of the total (alpha' 0.9-0.999)
X_FLOOR = 1e-4               # below, Delta is evaluated at X_FLOOR (the clamp keeps R >= 0 anyway)
Z_MAX = 15.0                 # e^{-3 z} < 3e-20 beyond
_T, _TW = np.polynomial.legendre.leggauss(24)       # Delta to ~1e-9 (checked against scipy quad)
_T = 0.5 * (_T + 1.0)
_TW = 0.5 * _TW
_N_CUM = 513


def _params(alpha, eta):
    c_phi, c_e, A = boundary_constants(eta)
    sa = 1.0 - alpha
    D = (2.0 * sa + alpha) / 3.0
    return c_phi, c_e, D, math.sqrt(sa / D), 2.0 * A * D


@njit
def _delta_kernel(x, alpha, c_phi, c_e, D, s, zb, t, tw, z_max, scale, out, ext):
    four_pi = 4.0 * math.pi
    for j in range(x.shape[0]):
        xj = x[j]
        T = math.asinh(z_max / xj)
        acc = 0.0
        acc_ext = 0.0
        for i in range(t.shape[0]):
            tt = T * t[i]
            z = xj * math.sinh(tt)
            dz = xj * math.cosh(tt) * T * tw[i]
            d1 = math.sqrt(xj * xj + z * z)
            zv = z + 2.0 * zb
            d2 = math.sqrt(xj * xj + zv * zv)
            e1 = math.exp(-s * d1)
            e2 = math.exp(-s * d2)
            phi = (e1 / d1 - e2 / d2) / (four_pi * D)
            flux = (z * (1.0 + s * d1) * e1 / (d1 * d1 * d1) + zv * (1.0 + s * d2) * e2 / (d2 * d2 * d2)) / four_pi
            term = alpha * math.exp(-z) * (c_phi * phi + c_e * flux) * dz
            acc_ext += term
            acc += term * math.exp(-2.0 * scale * (d1 + z))
        out[j] = alpha * acc
        ext[j] = alpha * acc_ext


def _delta_numpy(x, alpha, c_phi, c_e, D, s, zb, scale=1.0):
    """(Delta, R_ext) at optical radii x (numpy mirror of _delta_kernel)."""
    T = np.arcsinh(Z_MAX / x)[:, None]
    tt = T * _T[None, :]
    z = x[:, None] * np.sinh(tt)
    dz = x[:, None] * np.cosh(tt) * T * _TW[None, :]
    d1 = np.sqrt(x[:, None] ** 2 + z * z)
    zv = z + 2.0 * zb
    d2 = np.sqrt(x[:, None] ** 2 + zv * zv)
    e1, e2 = np.exp(-s * d1), np.exp(-s * d2)
    phi = (e1 / d1 - e2 / d2) / (4.0 * math.pi * D)
    flux = (z * (1.0 + s * d1) * e1 / d1 ** 3 + zv * (1.0 + s * d2) * e2 / d2 ** 3) / (4.0 * math.pi)
    term = alpha * np.exp(-z) * (c_phi * phi + c_e * flux) * dz
    return alpha * np.sum(term * np.exp(-2.0 * scale * (d1 + z)), axis=1), alpha * np.sum(term, axis=1)


def _both(x, alpha, eta, scale=1.0):
    x = np.asarray(x, dtype=np.float64)
    delta_, ext = np.zeros(x.shape), np.zeros(x.shape)
    if alpha <= 0.0:
        return delta_, ext
    inside = x < X_MAX
    xs = np.ascontiguousarray(np.maximum(x[inside], X_FLOOR))
    c_phi, c_e, D, s, zb = _params(alpha, eta)
    if HAVE_NUMBA and xs.size >= 16:
        d_part, e_part = np.empty(xs.size), np.empty(xs.size)
        _delta_kernel(xs, alpha, c_phi, c_e, D, s, zb, _T, _TW, Z_MAX, float(scale), d_part, e_part)
    else:
        d_part, e_part = _delta_numpy(xs, alpha, c_phi, c_e, D, s, zb, scale)
    delta_[inside] = d_part
    ext[inside] = e_part
    return delta_, ext


def delta(x, alpha, eta, scale=1.0):
    """Delta(x), the light kappa removes from the continuous extended source (optical units)."""
    return _both(x, alpha, eta, scale)[0]


def removed_fraction(x, alpha, eta, scale=1.0):
    """f(x) = Delta / R_ext in [0, 1): the fraction of the profile at x that kappa (w = 1) removes."""
    d, e = _both(x, alpha, eta, scale)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(e > 0, np.clip(d / np.where(e > 0, e, 1.0), 0.0, 1.0), 0.0)


def _check(scale, weight):
    if not (math.isfinite(scale) and 0.05 <= scale <= 20.0):
        raise ValueError(f"near-source scale: expected a number in [0.05, 20], got {scale!r}")
    if not (math.isfinite(weight) and 0.0 <= weight <= 1.0):
        raise ValueError(f"near-source weight: expected a number in [0, 1], got {weight!r}")
    return float(scale), float(weight)


@functools.lru_cache(maxsize=2048)
def _cumulative_table(alpha, eta, tolerance, scale=1.0):
    """(u grid, energy kappa removes from QD within x = X_MAX u^2, its slope dC/du), one channel."""
    u = np.linspace(0.0, 1.0, _N_CUM)
    x = X_MAX * u * u
    v, w, _ = qd_gaussians(alpha, eta, tolerance)
    r_qd = qd_rd_table(x, np.ones(1), v[:, None], w[:, None])[:, 0]          # optical units, sigma_t' = 1
    fraction = removed_fraction(x, alpha, eta, scale)
    integrand = 2.0 * math.pi * x * fraction * r_qd * (2.0 * X_MAX * u)      # 2 pi x R dx/du, smooth in u
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(u))))
    return u, cum, integrand, fraction


def removed_fraction_table(x, alpha, eta, tolerance=1e-3, scale=1.0, weight=1.0):
    """w f(x) interpolated (linearly in sqrt(x)) from the cached table: what the LUT bake uses."""
    x = np.asarray(x, dtype=np.float64)
    scale, weight = _check(scale, weight)
    if alpha <= 0.0 or weight == 0.0:
        return np.zeros(x.shape)
    u_grid, _, _, fraction = _cumulative_table(float(alpha), float(eta), float(tolerance), scale)
    return weight * np.where(x < X_MAX, np.interp(np.sqrt(np.clip(x, 0.0, X_MAX) / X_MAX), u_grid, fraction), 0.0)


def removed_cumulative(x, alpha, eta, tolerance=1e-3, scale=1.0, weight=1.0):
    """Energy kappa removes within optical radius x (one channel), cubic Hermite on the cached table."""
    x = np.asarray(x, dtype=np.float64)
    scale, weight = _check(scale, weight)
    if alpha <= 0.0 or weight == 0.0:
        return np.zeros(x.shape)
    u_grid, cum, slope, _ = _cumulative_table(float(alpha), float(eta), float(tolerance), scale)
    n1 = u_grid.size - 1
    u = np.sqrt(np.clip(x, 0.0, X_MAX) / X_MAX) * n1
    i = np.minimum(u.astype(np.int64), n1 - 1)
    t = u - i
    h = 1.0 / n1
    val = ((2 * t ** 3 - 3 * t ** 2 + 1) * cum[i] + (t ** 3 - 2 * t ** 2 + t) * h * slope[i]
           + (-2 * t ** 3 + 3 * t ** 2) * cum[i + 1] + (t ** 3 - t ** 2) * h * slope[i + 1])
    return weight * np.clip(val, np.minimum(cum[i], cum[i + 1]), np.maximum(cum[i], cum[i + 1]))


def removed_total(alpha, eta, tolerance=1e-3, scale=1.0, weight=1.0):
    """Total energy kappa removes from the QD profile (optical units, one channel)."""
    scale, weight = _check(scale, weight)
    if alpha <= 0.0 or weight == 0.0:
        return 0.0
    return weight * float(_cumulative_table(float(alpha), float(eta), float(tolerance), scale)[1][-1])


@functools.lru_cache(maxsize=64)
def _total_curve(eta, tolerance, params):
    """removed_total on a grid of y = sqrt(1 - alpha') (129 nodes), for fast inversion; ``params``
    maps alpha' to (scale, weight) (a hashable callable: pbrt's kappa or the measured fit)."""
    y = np.linspace(0.0, 1.0, 129)
    values = np.array([removed_total(1.0 - yy * yy, eta, tolerance, *params(1.0 - yy * yy, eta))
                       for yy in y])
    return y, values


def pbrt_params(alpha, eta):
    """pbrt-v3's kappa: scale = weight = 1 whatever the medium."""
    return 1.0, 1.0


def removed_total_interpolated(alpha, eta, tolerance=1e-3, params=pbrt_params):
    """removed_total for an array of alpha' by linear interpolation in sqrt(1 - alpha')."""
    y_grid, values = _total_curve(float(eta), float(tolerance), params)
    y = np.sqrt(np.clip(1.0 - np.asarray(alpha, dtype=np.float64), 0.0, 1.0))
    return np.interp(y, y_grid, values)
