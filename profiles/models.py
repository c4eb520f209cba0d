"""Multiple-scattering diffusion profiles Rd(r) for a normally incident beam on a semi-infinite medium.

All three models of the S(wi)SS paper, per unit power *entering* the medium (no entry Fresnel),
in 1/length^2, with their exact cumulative energy ``∫0^R 2 pi r Rd dr`` in closed form:

* ``dipole``        classical dipole, Jensen et al. 2001 (PHYSICS.md §2): flux term only, D = 1/(3 sigma_t').
* ``better_dipole`` d'Eon 2012 (PHYSICS.md §3): Grosjean D, Rd = alpha'^2 (C_phi phi + C_E E).
* ``qd``            quantized diffusion, d'Eon & Irving 2011 (PHYSICS.md §4): the extended source
                    Q(z) = alpha' sigma_t' exp(-sigma_t' z) with the time-resolved Green's function
                    quantized into Gaussians (``profiles.qd``); bins chosen from a tolerance.

Shapes: ``r`` of shape S against coefficients of shape C gives S + C (e.g. (N,) x (3,) -> (N, 3)).
Every model obeys similarity scaling Rd(r; k sigma) = k^2 Rd(k r; sigma); the QD bins are built in
optical units (sigma_t' = 1) and scaled, so they depend only on (alpha', eta, tolerance).
"""
import functools
import math

import numpy as np

from . import _validate as V
from . import near_source as NS
from . import near_source_fit as NSF
from .fresnel import boundary_constants, jensen_A
from .qd import _qd_setup, qd_cumulative_table, qd_rd_table
from .single import single_total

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
    """Classical dipole, S(wi)SS eq. (4) (Jensen et al. 2001, "A Practical Model for Subsurface Light
    Transport"): Rd = (alpha'/4 pi) [z_r (1 + sigma_tr d_r) e^{-sigma_tr d_r}/d_r^3 + z_v (...)/d_v^3],
    the flux term of S(wi)SS eq. (2) alone (C_phi = 0, C_E = 1)."""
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
    """Better dipole, S(wi)SS eq. (5) (d'Eon 2012, "A Better Dipole"): Rd = alpha'^2 (C_phi phi + C_E E),
    S(wi)SS eq. (2) with C_phi = (1 - 2 C1)/4, C_E = (1 - 3 C2)/2 and Grosjean's D = (2 - alpha')/(3 sigma_t')."""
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


def near_source_params(alpha, eta, g=0.0, fit="shape"):
    """[(scale, weight)] per channel: the measured near-source correction (near_source_fit.py)."""
    alpha = np.ravel(alpha)
    try:
        g = np.broadcast_to(V.g_array(g), alpha.shape)
    except ValueError:
        raise ValueError(f"g: expected a scalar or one value per channel ({alpha.size}), got {g!r}") from None
    return [NSF.params(a, eta, gc, fit) for a, gc in zip(alpha, g)]


def _near_source_terms(stp, alpha, eta, R, cumulative, tolerance, g=0.0, fit="shape"):
    """Light the near-source correction removes: profile (scaled) or cumulative energy, per channel."""
    flat_r = np.asarray(R, dtype=np.float64).ravel()
    out = np.zeros((flat_r.size, stp.size))
    for c, (st, a, sw) in enumerate(zip(stp.ravel(), alpha.ravel(), near_source_params(alpha, eta, g, fit))):
        if st <= 0 or a <= 0:
            continue
        x = flat_r * st
        if cumulative:
            out[:, c] = NS.removed_cumulative(x, float(a), eta, tolerance, *sw)
        else:
            out[:, c] = NS.removed_fraction_table(x, float(a), eta, tolerance, *sw)   # the caller multiplies
    return out


def near_source_energy(alpha, eta, g=0.0, fit="shape", tolerance=1e-3):
    """(C,) the factor on each channel's corrected multiple scattering (near_source_fit.energy: 1 for
    the "shape" fit; for "total", diffusion's total brought to the Monte Carlo's where it is short),
    never more than energy conservation allows (_energy_cap); beyond the fit's last node (alpha' =
    0.999) it goes, linearly in log10(1 - alpha') over three decades, to the factor with which the
    whole reflectance is 1 (a medium without absorption sends back all the light entering it)."""
    alpha = np.ravel(alpha)
    if fit != "total":
        return np.ones(alpha.size)
    g = np.broadcast_to(V.g_array(g), alpha.shape)
    out = np.ones(alpha.size)
    top = -math.log10(1.0 - NSF.ALBEDOS[-1])
    for c, (a, gc) in enumerate(zip(alpha, g)):
        f, cap = NSF.energy(a, eta, gc, fit), _energy_cap(float(a), float(eta), float(gc), float(tolerance))
        if a > NSF.ALBEDOS[-1]:     # beyond the last measured node, to alpha' = 1 (a medium sends back all the light)
            x = -math.log10(1.0 - a) if a < 1.0 else math.inf
            f += min((x - top) / _TO_CONSERVING, 1.0) * (cap - f)
        out[c] = min(f, cap)
    return out


_TO_CONSERVING = 3.0    # decades of 1 - alpha' beyond the fit's last node (0.999) over which the "total"
                        # fit's factor goes to the energy-conserving one (1 - alpha' = 1e-6: the whole reflectance is 1)


@functools.lru_cache(maxsize=4096)
def _energy_cap(alpha, eta, g, tolerance):
    """The largest factor on the corrected multiple scattering (its radial residual included) that
    keeps the medium's whole reflectance (with single scattering) at most 1: a medium without
    absorption sends back all the light entering it, and the fit, measured at alpha' <= 0.999, must
    not make more of it."""
    multiple = _residual_grid(alpha, eta, g, tolerance)[4]
    single = float(np.ravel(single_total(1.0 - alpha, alpha / (1.0 - g) if g < 1.0 else alpha, g, eta))[0])
    return (1.0 - single) / multiple if multiple > 0 else 1.0


_RESIDUAL_STEP = 1.0 / 32.0     # decades: the grid on which the residual-weighted cumulative is summed


@functools.lru_cache(maxsize=4096)
def _residual_grid(alpha, eta, g, tolerance):
    """The "total" fit's radial residual c (near_source_fit.RESIDUAL) for one channel, in optical
    units (sigma_t' = 1; a profile's cumulative is the same at x = sigma_t' r): (u, corrected
    cumulative at 10^u, the c-weighted cumulative there, log c at the knots, the c-weighted total).
    The c-weighted cumulative is the midpoint sum of c over the corrected cumulative's increments on
    a 1/32-decade grid between the first and last knot (c is constant outside them)."""
    log_c = np.asarray(NSF.residual(alpha, eta, g, "total"))
    knots = NSF.RESIDUAL_KNOTS
    u = np.linspace(knots[0], knots[-1], int(round((knots[-1] - knots[0]) / _RESIDUAL_STEP)) + 1)
    scale, weight = NSF.params(alpha, eta, g, "total")
    stp, V_, W_ = _qd_setup(1.0 - alpha, alpha, eta, tolerance)
    x = 10.0 ** u
    corrected = np.maximum(qd_cumulative_table(x, stp, V_, W_)[:, 0]
                           - NS.removed_cumulative(x, alpha, eta, tolerance, scale, weight), 0.0)
    c_mid = NSF.residual_factor(10.0 ** (0.5 * (u[1:] + u[:-1])), log_c)
    weighted = np.concatenate([[corrected[0] * math.exp(log_c[0])], np.diff(corrected) * c_mid])
    weighted = np.cumsum(weighted)
    total_corrected = max(float(W_.sum()) - NS.removed_total(alpha, eta, tolerance, scale, weight), 0.0)
    total = weighted[-1] + math.exp(log_c[-1]) * max(total_corrected - corrected[-1], 0.0)
    return u, corrected, weighted, log_c, float(total), total_corrected


def total_factor(alpha, eta, g=0.0, fit="shape", tolerance=1e-3):
    """(C,) the factor on each channel's corrected total (QD less the near-source correction): the
    energy factor (near_source_energy) and, for "total", the radial residual's share (1 for "shape")."""
    energy = near_source_energy(alpha, eta, g, fit, tolerance)
    if fit != "total":
        return energy
    alpha = np.ravel(alpha)
    g = np.broadcast_to(V.g_array(g), alpha.shape)
    for c, (a, gc) in enumerate(zip(alpha, g)):
        grid = _residual_grid(float(a), float(eta), float(gc), float(tolerance))
        if grid[5] > 0:
            energy[c] *= grid[4] / grid[5]
    return energy


def _residual_terms(stp, alpha, eta, R, corrected, cumulative, tolerance, g):
    """The "total" fit's radial residual applied to the corrected multiple scattering ``corrected``
    (N, C) at radii R: the profile times c(sigma_t' r), or the cumulative with c inside the integral."""
    flat_r = np.asarray(R, dtype=np.float64).ravel()
    out = np.array(corrected, dtype=np.float64, copy=True)
    g = np.broadcast_to(V.g_array(g), np.shape(np.ravel(alpha)))
    for c, (st, a, gc) in enumerate(zip(stp.ravel(), np.ravel(alpha), g)):
        if st <= 0 or a <= 0:
            continue
        u_grid, corr_grid, weighted, log_c, _, _ = _residual_grid(float(a), float(eta), float(gc), float(tolerance))
        x = flat_r * st
        if not cumulative:
            out[:, c] = corrected[:, c] * NSF.residual_factor(x, log_c)
            continue
        u = np.log10(np.maximum(x, 1e-300))
        k = np.clip(np.searchsorted(u_grid, u, side="right") - 1, 0, u_grid.size - 1)
        below, above = u < u_grid[0], u >= u_grid[-1]
        c_mid = NSF.residual_factor(10.0 ** (0.5 * (u_grid[k] + np.clip(u, u_grid[0], u_grid[-1]))), log_c)
        inner = weighted[k] + c_mid * (corrected[:, c] - corr_grid[k])
        out[:, c] = np.where(below, math.exp(log_c[0]) * corrected[:, c],
                             np.where(above, weighted[-1] + math.exp(log_c[-1]) * (corrected[:, c] - corr_grid[-1]),
                                      inner))
    return np.maximum(out, 0.0)


def _qd_corrected(values, stp, alpha, eta, R, cumulative, tolerance, g=0.0, fit="shape"):
    energy = near_source_energy(alpha, eta, g, fit, tolerance)
    if cumulative:
        out = np.maximum(values - _near_source_terms(stp, alpha, eta, R, True, tolerance, g, fit), 0.0)
    else:
        out = values * (1.0 - _near_source_terms(stp, alpha, eta, R, False, tolerance, g, fit))
    if fit == "total":
        out = _residual_terms(stp, alpha, eta, R, out, cumulative, tolerance, g)
    return out * energy


def qd_rd(r, sigma_a, sigma_s_prime, eta, tolerance=1e-3, near_source=False, g=0.0):
    """Quantized diffusion, S(wi)SS eq. (6) (d'Eon & Irving 2011): Rd ~ alpha' sum_i w_R(i) w_i G2D(v_i, r),
    the Gaussians of profiles.qd scaled by sigma_t'^2; near_source applies the near-source correction
    (photon beam diffusion's kappa with the (scale, weight) measured per alpha', eta and g, the phase
    function's mean cosine: the diffusion itself depends on sigma_s' only). near_source: False, True
    or "shape" (the fit for inverted, artist input), "total" (the fit for physical input)."""
    stp, V_, W_ = _qd_setup(sigma_a, sigma_s_prime, eta, tolerance)
    R = np.asarray(r, dtype=np.float64)
    _outer(R, ())                                     # validates r
    out = qd_rd_table(R, stp, V_, W_)
    if near_source:
        alpha = coefficients(sigma_a, sigma_s_prime)[3]
        out = _qd_corrected(out, stp, alpha, V.eta_value(eta), R, False, tolerance, g,
                            V.near_source_flag("qd", near_source))
    return out.reshape(R.shape + stp.shape)


def qd_cumulative(r, sigma_a, sigma_s_prime, eta, tolerance=1e-3, near_source=False, g=0.0):
    stp, V_, W_ = _qd_setup(sigma_a, sigma_s_prime, eta, tolerance)
    R = np.asarray(r, dtype=np.float64)
    _outer(R, ())
    out = qd_cumulative_table(R, stp, V_, W_)
    if near_source:
        alpha = coefficients(sigma_a, sigma_s_prime)[3]
        out = _qd_corrected(out, stp, alpha, V.eta_value(eta), R, True, tolerance, g,
                            V.near_source_flag("qd", near_source))
    return out.reshape(R.shape + stp.shape)


def qd_total(sigma_a, sigma_s_prime, eta, tolerance=1e-3, near_source=False, g=0.0):
    stp, V_, W_ = _qd_setup(sigma_a, sigma_s_prime, eta, tolerance)
    total = W_.sum(axis=0)
    if near_source:
        alpha = coefficients(sigma_a, sigma_s_prime)[3].ravel()
        eta = V.eta_value(eta)
        fit = V.near_source_flag("qd", near_source)
        total = total - np.array([NS.removed_total(float(a), eta, tolerance, *sw)
                                  for a, sw in zip(alpha, near_source_params(alpha, eta, g, fit))])
        total = np.maximum(total, 0.0) * total_factor(alpha, eta, g, fit, tolerance)
    return np.maximum(total, 0.0).reshape(stp.shape)


PROFILE = {
    "dipole": (dipole_rd, dipole_cumulative, dipole_total),
    "better_dipole": (better_dipole_rd, better_dipole_cumulative, better_dipole_total),
    "qd": (qd_rd, qd_cumulative, qd_total),
}
