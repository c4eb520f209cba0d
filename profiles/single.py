"""Single scattering of a normally incident beam in a semi-infinite medium (exact integral).

The single-scattering term of Jensen et al. 2001 ("A Practical Model for Subsurface Light
Transport", the L_o^(1) integral along the refracted outgoing ray, PHYSICS.md §2) for the
searchlight geometry, where the refracted paths are straight lines inside the medium. The beam
enters at the origin (per unit entered power), scatters once at depth t with density
sigma_s e^{-sigma_t t}, and leaves through the boundary at surface distance r along the straight
path of length d = sqrt(r^2 + t^2), with cosine mu = t/d inside, attenuation e^{-sigma_t d}, the
Henyey-Greenstein phase at scattering cosine -mu and Fresnel transmission 1 - Fr(eta, mu):

    Rd_ss(r) = ∫0^inf sigma_s e^{-sigma_t t} p(-t/d) e^{-sigma_t d} (1 - Fr(t/d)) (t/d) / d^2 dt.

With q = sqrt((1+mu)/(1-mu)) = (t + d)/r this becomes (derived here, checked against direct
quadrature in the tests)

    Rd_ss(r) = (sigma_s / r) ∫_{q_c}^inf e^{-sigma_t r q} h(q) dq,  h = p(-mu) (1 - Fr(mu)) 2 mu / (q^2 + 1),

where q_c belongs to the critical cosine (no light escapes beyond the critical angle). The remaining
integrand is smooth except for the square-root onset of transmission at q_c, which the map
q = q_c + L (u/(1-u))^2 removes; 96 Gauss-Legendre nodes in u give ~1e-9 relative. The cumulative
energy and the total follow from the same integral:

    ∫0^R 2 pi r Rd_ss dr = 2 pi alpha ∫ h(q) (1 - e^{-sigma_t R q}) / q dq,
    total = alpha 2 pi ∫_0^1 p(-mu) (1 - Fr(mu)) mu / (1 + mu) dmu   (alpha = sigma_s / sigma_t).

Near r = 0 the profile diverges like 1/r (integrably); values for r below ``R_FLOOR`` / sigma_t are
the average over that disk, so the function stays finite.
"""
import functools
import math

import numpy as np

from . import _validate as V
from ._jit import HAVE_NUMBA
from ._kernels import single_rd_kernel
from .fresnel import fresnel_reflectance

R_FLOOR = 1e-4          # optical radius below which the disk average is returned
_U, _UW = np.polynomial.legendre.leggauss(96)
_U = 0.5 * (_U + 1.0)
_UW = 0.5 * _UW
_M, _MW = np.polynomial.legendre.leggauss(96)
_M = 0.5 * (_M + 1.0)
_MW = 0.5 * _MW


def _hg_backward(mu, g):
    """Henyey-Greenstein phase function at scattering cosine -mu, 1/sr."""
    return (1.0 - g * g) / (4.0 * math.pi * (1.0 + g * g + 2.0 * g * mu) ** 1.5)


def _critical_mu(eta):
    return math.sqrt(1.0 - 1.0 / (eta * eta)) if eta > 1.0 else 0.0


_LEVELS = 64              # node sets for the scales L = 2^-level, level = round(log2(1 + x))


@functools.lru_cache(maxsize=64)
def _node_table(eta, g):
    """Quadrature nodes q and weights h(q) dq for ∫_{q_c}^inf f(q) h(q) dq, one row per scale level.

    The map q = q_c + L (u/(1-u))^2 needs L of the order of the scale of the integrand: 1/x for the
    profile f = e^{-x q} (x = sigma_t r), 1 for the cumulative f = (1 - e^{-x q})/q. Row ``level``
    uses L = 2^-level; any L within a factor sqrt(2) of the ideal scale integrates to ~1e-9, so the
    rows are built once per (eta, g) and shared by every radius and channel.
    """
    mu_c = _critical_mu(eta)
    q_c = math.sqrt((1.0 + mu_c) / (1.0 - mu_c))
    L = 2.0 ** -np.arange(_LEVELS, dtype=np.float64)[:, None]
    s = _U / (1.0 - _U)
    q = q_c + L * s * s
    dq = L * 2.0 * s / (1.0 - _U) ** 2 * _UW
    mu = (q * q - 1.0) / (q * q + 1.0)
    h = _hg_backward(mu, g) * (1.0 - fresnel_reflectance(eta, mu)) * 2.0 * mu / (q * q + 1.0)
    return np.ascontiguousarray(q), np.ascontiguousarray(h * dq)


def _level(x):
    return np.clip(np.rint(np.log2(1.0 + x)), 0, _LEVELS - 1).astype(np.int64)


def _prepare(sigma_a, sigma_s, g, eta):
    sa = V.nonneg_array("sigma_a", sigma_a)
    ss = V.nonneg_array("sigma_s", sigma_s)
    g = V.g_array(g)
    eta = V.eta_value(eta)
    sa, ss, g = np.broadcast_arrays(sa, ss, g)
    st = sa + ss
    alpha = np.where(st > 0, ss / np.where(st > 0, st, 1.0), 0.0)
    return st, alpha, g.astype(np.float64), eta


def _optical_cumulative(x, alpha, g, eta):
    """Energy within optical radius x (sigma_t = 1), from the level-0 nodes (L = 1) of each g."""
    x = np.asarray(x, dtype=np.float64)
    g = np.broadcast_to(g, x.shape)
    out = np.empty(x.shape)
    for g_value in np.unique(g):
        sel = g == g_value
        q, hw = _node_table(eta, float(g_value))
        out[sel] = np.sum(hw[0] * -np.expm1(-x[sel][:, None] * q[0]) / q[0], axis=-1)
    return 2.0 * math.pi * np.broadcast_to(alpha, x.shape) * out


def rd_single(r, sigma_a, sigma_s, g, eta):
    """Single-scattering radial reflectance per unit entered power, 1/length^2 (shape r.shape + C)."""
    st, alpha, g, eta = _prepare(sigma_a, sigma_s, g, eta)
    r = np.asarray(r, dtype=np.float64)
    if not np.all(np.isfinite(r)) or np.any(r < 0):
        raise ValueError("r: radii must be finite and >= 0")
    R = r.reshape(r.shape + (1,) * st.ndim)
    x = np.broadcast_to(R * st, r.shape + st.shape)
    a = np.broadcast_to(alpha, x.shape)
    gg = np.broadcast_to(g, x.shape)
    xs = np.ascontiguousarray(np.maximum(x, R_FLOOR))
    value = np.empty(xs.shape)
    for g_value in np.unique(gg):
        q, hw = _node_table(eta, float(g_value))
        sel = gg == g_value
        if HAVE_NUMBA and xs.size >= 64:
            part = np.empty(int(sel.sum()))
            single_rd_kernel(np.ascontiguousarray(xs[sel]), _level(xs[sel]), q, hw, part)
        else:
            lev = _level(xs[sel])
            part = np.sum(np.exp(-xs[sel][:, None] * q[lev]) * hw[lev], axis=-1)
        value[sel] = a[sel] * part / xs[sel]                 # optical units
    floor = x < R_FLOOR
    if np.any(floor):
        disk = _optical_cumulative(np.full(int(floor.sum()), R_FLOOR), a[floor], gg[floor], eta)
        value[floor] = disk / (math.pi * R_FLOOR ** 2)
    return (value.reshape(x.shape) * np.broadcast_to(st * st, x.shape))


def single_cumulative(r, sigma_a, sigma_s, g, eta):
    """∫0^r 2 pi r' Rd_ss dr' (dimensionless), shape r.shape + C."""
    st, alpha, g, eta = _prepare(sigma_a, sigma_s, g, eta)
    r = np.asarray(r, dtype=np.float64)
    R = r.reshape(r.shape + (1,) * st.ndim)
    x = np.broadcast_to(R * st, r.shape + st.shape)
    return _optical_cumulative(np.ascontiguousarray(x), np.broadcast_to(alpha, x.shape),
                               np.broadcast_to(g, x.shape), eta)


def single_total(sigma_a, sigma_s, g, eta):
    """Total single-scattering reflectance alpha 2 pi ∫ p(-mu) Ft(mu) mu/(1+mu) dmu (exact quadrature)."""
    st, alpha, g, eta = _prepare(sigma_a, sigma_s, g, eta)
    mu_c = _critical_mu(eta)
    mu = mu_c + (1.0 - mu_c) * _M * _M                 # sqrt onset of transmission at mu_c
    w = 2.0 * (1.0 - mu_c) * _M * _MW
    f = (1.0 - fresnel_reflectance(eta, mu)) * mu / (1.0 + mu) * w
    integral = np.sum(_hg_backward(mu, g[..., None]) * f, axis=-1)
    return alpha * 2.0 * math.pi * integral
