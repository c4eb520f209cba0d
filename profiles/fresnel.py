"""Fresnel terms for a smooth dielectric boundary, exact for any relative index eta > 0.

eta is n_medium / n_outside (1.3 for skin in air). ``mu`` is the cosine to the normal measured
inside the medium. The Fresnel moments C1 = ∫0^1 Fr mu dmu and C2 = ∫0^1 Fr mu^2 dmu are computed by
Gauss-Legendre quadrature, not by the d'Eon-Irving polynomial fits, which jump at eta = 1 and blow
up above 2.5 (PHYSICS.md §1.1, §8a). With eta > 1 the integral is split at the critical cosine and
the remaining piece is mapped with mu = mu_c + (1 - mu_c) t^2, which removes the square-root onset
of transmission at the critical angle, so 64 nodes give ~1e-12.
"""
import functools
import math

import numpy as np

from ._validate import eta_value

_T, _W = np.polynomial.legendre.leggauss(64)
_T = 0.5 * (_T + 1.0)        # nodes on [0, 1]
_W = 0.5 * _W


def fresnel_reflectance(eta, mu):
    """Unpolarised Fresnel reflectance for light inside the medium hitting the boundary at cosine mu.

    Total internal reflection (eta > 1 beyond the critical angle) gives 1; eta = 1 gives 0.
    """
    eta = eta_value(eta)
    mu = np.clip(np.abs(np.asarray(mu, dtype=np.float64)), 0.0, 1.0)
    if eta == 1.0:
        return np.zeros_like(mu)
    sin2_t = eta * eta * (1.0 - mu * mu)            # Snell: sin_t = eta sin_i (out into n = 1)
    tir = sin2_t >= 1.0
    cos_t = np.sqrt(np.maximum(1.0 - sin2_t, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        rs = (eta * mu - cos_t) / (eta * mu + cos_t)
        rp = (mu - eta * cos_t) / (mu + eta * cos_t)
        fr = 0.5 * (rs * rs + rp * rp)
    fr = np.where(tir | ~np.isfinite(fr), 1.0, fr)   # mu = 0 (grazing) reflects fully
    return np.clip(fr, 0.0, 1.0)


@functools.lru_cache(maxsize=256)
def _moments(eta):
    if eta == 1.0:
        return 0.0, 0.0
    if eta > 1.0:
        mu_c = math.sqrt(1.0 - 1.0 / (eta * eta))
        mu = mu_c + (1.0 - mu_c) * _T * _T
        jac = 2.0 * (1.0 - mu_c) * _T * _W
        fr = fresnel_reflectance(eta, mu)
        c1 = mu_c ** 2 / 2.0 + float(np.sum(fr * mu * jac))
        c2 = mu_c ** 3 / 3.0 + float(np.sum(fr * mu * mu * jac))
        return c1, c2
    fr = fresnel_reflectance(eta, _T)
    return float(np.sum(fr * _T * _W)), float(np.sum(fr * _T * _T * _W))


def fresnel_moments(eta):
    """(C1, C2): first and second internal Fresnel moments at relative index eta (exact quadrature)."""
    return _moments(eta_value(eta))


def boundary_constants(eta):
    """Better-dipole / QD boundary terms (d'Eon 2012; d'Eon & Irving 2011; S(wi)SS §2, the factors of eq. (2)).

    Returns (C_phi, C_E, A) with C_phi = (1 - 2 C1)/4, C_E = (1 - 3 C2)/2, A = (1 + 3 C2)/(1 - 2 C1).
    At eta = 1: (1/4, 1/2, 1).
    """
    c1, c2 = fresnel_moments(eta)
    return (1.0 - 2.0 * c1) / 4.0, (1.0 - 3.0 * c2) / 2.0, (1.0 + 3.0 * c2) / (1.0 - 2.0 * c1)


def diffuse_reflectance(eta):
    """Internal diffuse Fresnel reflectance F_dr = 2 C1 (what Jensen et al. 2001 fit as F_dr(eta))."""
    return 2.0 * fresnel_moments(eta)[0]


def jensen_A(eta):
    """Classical-dipole boundary factor A = (1 + F_dr)/(1 - F_dr) (Jensen et al. 2001), exact F_dr."""
    fdr = diffuse_reflectance(eta)
    return (1.0 + fdr) / (1.0 - fdr)


def exit_normalisation(eta):
    """c = 1 - 2 C1(1/eta): makes the exit lobe Ft(mu)/(c pi) integrate to one (pbrt-v3 ``Sw``)."""
    return 1.0 - 2.0 * fresnel_moments(1.0 / eta_value(eta))[0]
