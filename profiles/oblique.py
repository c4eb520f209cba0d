"""Oblique incidence: how much more a semi-infinite medium reflects when light arrives at an angle
than under the normal beam its profiles are tabulated for (bpy-free).

The tables (every model, and single scattering) are for a beam along the inward normal. Light at
an angle enters shallower: the single-scattering events lie nearer the surface and their light gets
out more easily, and the first diffusion sources lie higher. Against the slab Monte Carlo
(``tests/reference/slab_mc.simulate_slab(..., mu0=)``, eta = 1, g = 0) the total reflectance of a
skin-like medium at an inside cosine 0.5 is 1.16 / 1.28 / 1.34 x the normal beam's (R / G / B),
most of it single scattering (docs/accuracy.md §8). Per unit of light entering:

* **single scattering** (exact, Chandrasekhar's single-scattering integral of a collimated beam):
  R_s(mu0) = alpha ∫ p(cos Theta) mu / (mu0 + mu) (1 - Fr(mu)) dOmega over the exit hemisphere,
  cos Theta = sqrt(1 - mu0^2) sqrt(1 - mu^2) cos phi - mu0 mu, Henyey-Greenstein p; the albedo
  cancels in R_s(mu0) / R_s(1), so the ratio is a function of g and eta only;
* **multiple scattering**: the classical dipole fed by the extended source e^{-sigma_t' z / mu0}
  along the refracted beam, whose total is (alpha'/2) (1 + e^{-4 A s / 3}) / (1 + s mu0) with
  s = sqrt(3 (1 - alpha')), **less the single scattering of the same reduced, isotropic medium**
  (the light the extended source scatters once, which diffusion counts as diffused): the ratio of
  that difference at mu0 and at 1. The same construction as Thin Parts' slab ratios
  (``profiles.slab``); against the Monte Carlo's multiple-scattering ratios within 0.03
  (tests/test_oblique.py; in a development run a skin-like blue channel 1.20 against 1.19 at
  mu0 = 0.5, a translucent red channel 0.91 against 0.92 at 0.23 — multiple scattering changes
  little, and at high albedo falls);
* **entry**: the Fresnel transmittance of the boundary at the outside angle, 1 - Fr(mu), against
  the diffuse transmittance c = 1 - 2 C1(1/eta) that the prepass's radiometry assumes for every
  light (docs/prepass.md §5; 1 at eta = 1), and Snell's law from the outside cosine to the inside one.

``factors(kind, ..., mu)`` gives the product per channel for outside cosines mu, for the prepass's
per-sample correction (the sample's mean incident cosine from two Cycles bakes, docs/accuracy.md
§8). ``diffuse=True`` divides it by its average over directions, 2 ∫ F(mu) mu dmu (a lit sphere's,
or uniform light's): the artist-input layers' colour then holds on average over a lit convex
part, and the factor only redistributes between normal and grazing light.
"""
import functools
import math

import numpy as np

from . import _validate as V
from .fresnel import exit_normalisation, fresnel_reflectance, jensen_A

KINDS = ("multiple", "single")
MU_FLOOR = 0.02         # outside cosines below are taken as this (grazing light: the ratios' limit)
_MU_NODES = 65          # the ratios are tabulated in the outside cosine, linear interpolation
_X, _XW = np.polynomial.legendre.leggauss(64)
_X = 0.5 * (_X + 1.0)   # exit cosines on (0, 1)
_XW = 0.5 * _XW
_P, _PW = np.polynomial.legendre.leggauss(48)
_P = 0.5 * math.pi * (_P + 1.0)     # azimuths on (0, pi) (the integrand is even in phi)
_PW = 0.5 * math.pi * _PW


def inside_cosine(eta, mu):
    """The refracted beam's cosine to the inward normal for an outside cosine mu (Snell)."""
    eta = V.eta_value(eta)
    mu = np.clip(np.asarray(mu, np.float64), 0.0, 1.0)
    return np.sqrt(np.clip(1.0 - (1.0 - mu * mu) / (eta * eta), 0.0, 1.0))


def entry_ratio(eta, mu):
    """(1 - Fr) at the outside cosine mu over the diffuse transmittance c = 1 - 2 C1(1/eta) (Fresnel
    is the same both ways through the boundary, so the inside cosine's reflectance serves)."""
    eta = V.eta_value(eta)
    mu_t = inside_cosine(eta, np.maximum(mu, MU_FLOOR))
    return (1.0 - fresnel_reflectance(eta, mu_t)) / exit_normalisation(eta)


def _hg(cos, g):
    return (1.0 - g * g) / (4.0 * math.pi * (1.0 + g * g - 2.0 * g * cos) ** 1.5)


def _single_total(mu0, g, eta):
    """R_s(mu0) / alpha: the exit-hemisphere integral (quadrature), mu0 (K,) inside cosines."""
    mu0 = np.asarray(mu0, np.float64)[:, None, None]
    mu = _X[None, :, None]
    cos = np.sqrt(1.0 - mu0 * mu0) * np.sqrt(1.0 - mu * mu) * np.cos(_P)[None, None, :] - mu0 * mu
    exit_ = (1.0 - fresnel_reflectance(eta, _X))[None, :, None]
    integrand = _hg(cos, g) * mu / (mu0 + mu) * exit_
    return 2.0 * np.einsum("kxp,x,p->k", integrand, _XW, _PW)


def _reduced_single(mu0, eta):
    """The reduced isotropic medium's single scattering over alpha'/2: ∫ mu (1 - Fr) / (mu0 + mu) dmu."""
    mu0 = np.asarray(mu0, np.float64)[:, None]
    exit_ = 1.0 - fresnel_reflectance(eta, _X)
    return np.sum(_XW * _X * exit_ / (mu0 + _X), axis=1)


@functools.lru_cache(maxsize=128)
def _single_table(g, eta):
    mu = np.linspace(0.0, 1.0, _MU_NODES)
    mu_t = inside_cosine(eta, np.maximum(mu, MU_FLOOR))
    ratio = _single_total(mu_t, g, eta) / _single_total(np.array([1.0]), g, eta)[0]
    return ratio * entry_ratio(eta, mu)


def _multiple_ratio(alpha_prime, eta, mu_t):
    """Extended-source dipole less reduced single scattering, at mu_t over at 1 (per channel)."""
    s = np.sqrt(3.0 * (1.0 - alpha_prime))[..., None]
    image = 1.0 + np.exp(-4.0 * jensen_A(eta) * s / 3.0)
    mu_t = np.asarray(mu_t, np.float64).reshape(-1)
    ms = image / (1.0 + s * mu_t[None, :]) - _reduced_single(mu_t, eta)[None, :]
    normal = image / (1.0 + s) - _reduced_single(np.array([1.0]), eta)
    return ms / np.where(normal > 0, normal, 1.0)


def factors(kind, mu, eta, alpha_prime=None, g=0.0, diffuse=False):
    """(len(mu), C): the light a table should give out at outside cosine mu over what the prepass
    gives it (the normal beam's profile, the diffuse entry transmittance), per channel.

    kind "single": a single-scattering table (g per channel, or one g); kind "multiple": a
    diffusion table of reduced albedo alpha_prime (C,). Both include the entry Fresnel ratio.
    mu is clipped to [MU_FLOOR, 1]. diffuse: divided by the factor's average over directions."""
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {KINDS} (got {kind!r})")
    eta = V.eta_value(eta)
    mu = np.clip(np.asarray(mu, np.float64).reshape(-1), MU_FLOOR, 1.0)
    if not np.all(np.isfinite(mu)):
        raise ValueError("mu: must be finite")
    grid = np.linspace(0.0, 1.0, _MU_NODES)
    if kind == "single":
        g = np.atleast_1d(V.g_array(g)).astype(np.float64)
        table = np.stack([_single_table(float(gc), eta) for gc in g])
    else:
        if alpha_prime is None:
            raise ValueError("alpha_prime: needed for kind 'multiple'")
        a = np.atleast_1d(np.asarray(alpha_prime, np.float64))
        if np.any(~np.isfinite(a)) or np.any((a < 0) | (a > 1)):
            raise ValueError(f"alpha_prime: expected reduced albedos in [0, 1] (got {alpha_prime!r})")
        table = _multiple_ratio(a, eta, inside_cosine(eta, np.maximum(grid, MU_FLOOR))) * entry_ratio(eta, grid)
    if diffuse:
        table = table / diffuse_average(table)[:, None]
    return np.stack([np.interp(mu, grid, row) for row in table], axis=1)


def diffuse_average(table):
    """2 ∫ F(mu) mu dmu of rows tabulated on the factors' grid (uniform light's cosine-weighted mean)."""
    grid = np.linspace(0.0, 1.0, _MU_NODES)
    x, w = np.polynomial.legendre.leggauss(32)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    return np.array([2.0 * np.sum(w * x * np.interp(x, grid, row)) for row in np.atleast_2d(table)])


# -- the exit: single scattering's radiance is not Lambertian -------------------------------------

EXIT_MU0 = 2.0 / 3.0    # outside incidence cosine the exit shape is taken at: a lit convex part's
#                         irradiance-weighted mean, ∫ mu0 · mu0 dmu0 / ∫ mu0 dmu0 over its lit side
EXIT_DEGREE = 4         # the shape as a quartic in the outside exit cosine (the node group evaluates it)


def exit_shape(mu, g, eta, mu0=EXIT_MU0):
    """(len(mu), C): single scattering's exit radiance at outside cosines mu over the Lambertian
    radiance of the same exitance (M / pi), for a beam at outside cosine mu0, azimuth-averaged.

    A collimated beam scattered once in a semi-infinite medium leaves, per unit solid angle,
    L(mu) ∝ (1 - Fr(mu')) p̄(mu0', mu') / (mu0' + mu') (mu', mu0' the inside cosines, p̄ the
    Henyey-Greenstein phase function averaged over the azimuth): grazing exits see a longer path
    near the surface. Normalised so that its cosine-weighted mean 2 ∫ k mu dmu is 1 (the same
    exitance). At eta = 1, g = 0 it is 1 / (4 (mu0 + mu) r(mu0)) with r(mu0) = (1 - mu0 ln(1 + 1/mu0)) / 2."""
    eta = V.eta_value(eta)
    g = np.atleast_1d(V.g_array(g)).astype(np.float64)
    mu = np.clip(np.asarray(mu, np.float64).reshape(-1), 0.0, 1.0)
    mu0_t = float(inside_cosine(eta, max(float(mu0), MU_FLOOR)))

    def radiance(outside):
        inside = inside_cosine(eta, outside)[:, None, None]
        cos = math.sqrt(1.0 - mu0_t * mu0_t) * np.sqrt(1.0 - inside * inside) * np.cos(_P)[None, None, :] \
            - mu0_t * inside
        phase = np.einsum("xcp,p->xc", _hg(cos, g[None, :, None]), _PW) / math.pi
        return (1.0 - fresnel_reflectance(eta, inside[:, 0, 0]))[:, None] * phase / (mu0_t + inside[:, :, 0])

    mean = 2.0 * np.einsum("xc,x->c", radiance(_X), _XW * _X)
    return radiance(mu) / mean[None, :]


def h_function(albedo, mu):
    """(len(mu), C) Chandrasekhar's H-function of isotropic scattering at single-scattering albedos
    ``albedo`` (C,) in [0, 1]: H(mu) = 1 / (1 - (w/2) mu ∫_0^1 H(mu') / (mu + mu') dmu'), its fixed
    point on the 64 Gauss nodes with each iterate scaled to the known moment ∫ H = (2/w)(1 - sqrt(1 - w))
    (that converges in a few tens of iterations, also at w = 1 where the plain iteration crawls),
    then at mu; H(1) = 2.9078 at w = 1 (as tabulated), 1.2513 at w = 0.5."""
    w = np.clip(np.atleast_1d(np.asarray(albedo, np.float64)), 0.0, 1.0)
    mu = np.clip(np.asarray(mu, np.float64).reshape(-1), 0.0, 1.0)
    kernel = _XW[None, :] / (_X[:, None] + _X[None, :])             # (nodes, nodes)
    with np.errstate(divide="ignore", invalid="ignore"):
        moment = np.where(w > 0, 2.0 / np.where(w > 0, w, 1.0) * (1.0 - np.sqrt(1.0 - w)), 1.0)
    h = np.ones((len(w), len(_X)))
    for _ in range(_H_ITERATIONS):
        h = 1.0 / (1.0 - 0.5 * w[:, None] * _X[None, :] * (h @ kernel.T))
        h *= (moment / (h @ _XW))[:, None]
    at = _XW[None, :] / (mu[:, None] + _X[None, :])                   # (len(mu), nodes)
    return 1.0 / (1.0 - 0.5 * w[None, :] * mu[:, None] * (at @ h.T))


_H_ITERATIONS = 50


def multiple_exit_shape(mu, alpha_prime, eta, mu0=EXIT_MU0):
    """(len(mu), C): multiple scattering's exit radiance at outside cosines mu over the Lambertian
    radiance of the same exitance, for a beam at outside cosine mu0, in the reduced isotropic medium
    of albedo alpha_prime (C,) (similarity: g folded into sigma_s').

    Chandrasekhar's diffuse reflection of a semi-infinite isotropic medium is
    (w/4) H(mu) H(mu0) / (mu + mu0); its single-scattering term is (w/4) / (mu + mu0), so multiple
    scattering leaves with L(mu) ∝ (H(mu) H(mu0) - 1) / (mu + mu0): limb-darkened at high albedo
    (1.05x head-on, 0.86x at mu = 0.2 for w = 0.999), limb-brightened at low albedo (the low orders
    are single scattering's shape). At eta > 1 the inside cosines and (1 - Fr) of the exit, as
    ``exit_shape`` (the boundary's internal reflection is not in it). Normalised so that its
    cosine-weighted mean 2 ∫ k mu dmu is 1; 1 where the medium has no multiple scattering."""
    eta = V.eta_value(eta)
    alpha = np.clip(np.atleast_1d(np.asarray(alpha_prime, np.float64)), 0.0, 1.0)
    mu = np.clip(np.asarray(mu, np.float64).reshape(-1), 0.0, 1.0)
    mu0_t = float(inside_cosine(eta, max(float(mu0), MU_FLOOR)))
    h0 = h_function(alpha, [mu0_t])[0]

    def radiance(outside):
        inside = inside_cosine(eta, outside)
        h = h_function(alpha, inside)
        return (1.0 - fresnel_reflectance(eta, inside))[:, None] * (h * h0[None, :] - 1.0) / (mu0_t + inside)[:, None]

    mean = 2.0 * np.einsum("xc,x->c", radiance(_X), _XW * _X)
    some = mean > 1e-12
    shape = radiance(mu) / np.where(some, mean, 1.0)[None, :]
    return np.where(some[None, :], shape, 1.0)


def exit_polynomial(g, eta, mu0=EXIT_MU0, degree=EXIT_DEGREE, alpha_prime=None):
    """(degree + 1, C) coefficients c_k of sum_k c_k mu^k fitted to ``exit_shape`` (or, with
    ``alpha_prime``, ``multiple_exit_shape``; g is then unused) over the exit hemisphere (least
    squares weighted by mu, the exitance's measure), c_0 then set so that the polynomial's own
    cosine-weighted mean is exactly 1: the exitance the prepass gathered is kept; within 3.1 % of
    the shape for mu >= 0.1 at g <= 0.8, eta 1-1.4 (tests/test_oblique.py)."""
    x = _X
    shape = exit_shape(x, g, eta, mu0) if alpha_prime is None else multiple_exit_shape(x, alpha_prime, eta, mu0)
    basis = np.stack([x ** k for k in range(degree + 1)], axis=1)
    weight = np.sqrt(_XW * x)[:, None]
    coefficients = np.linalg.lstsq(basis * weight, shape * weight, rcond=None)[0]
    mean = 2.0 * np.einsum("xk,x,kc->c", basis, _XW * x, coefficients)
    coefficients[0] += 1.0 - mean           # 2 ∫ c_0 mu dmu = c_0
    return coefficients
