"""Artist input -> physical coefficients: invert a model's total diffuse reflectance.

The artist gives a scatter colour (the total diffuse reflectance per channel, what a flat, thick
slab of the material looks like under uniform light) and a scatter radius (the mean free path
1/sigma_t'). Every profile here obeys similarity scaling, so the total depends on the reduced
albedo alpha' and eta only; the inversion solves R_model(alpha') = albedo per channel by bisection
(R is monotone in alpha', which the tests check), then sigma_t' = 1/radius.
"""
import warnings

import numpy as np

from . import _validate as V
from . import models as M
from . import near_source as NS
from . import near_source_fit as NSF
from . import qd as Q
from . import single as S
from .validity import ValidityWarning

_BISECTION_STEPS = 64           # alpha' to 2^-64: far below the 1e-4 the contract asks in albedo


def _total_of_alpha(model, alpha, eta, include_single, near_source=False, exact=False):
    """Total reflectance in optical units (sigma_t' = 1) as a function of reduced albedo."""
    sa, ssp = 1.0 - alpha, alpha
    if model == "qd":
        total = Q.qd_continuous_total(alpha, eta)   # the QD bins keep this energy exactly (models._qd_terms)
        if near_source:
            # artist input has g = 0: the correction measured for isotropic media
            fit = V.near_source_flag("qd", near_source)
            at = NSF.ISOTROPIC[fit]
            total = total - (np.array([NS.removed_total(float(a), eta, 1e-3, *at(a, eta))
                                       for a in np.ravel(alpha)]).reshape(np.shape(alpha)) if exact
                             else NS.removed_total_interpolated(alpha, eta, params=at))
            if fit == "total":      # the fit's factor and radial residual on the corrected multiple scattering, as baked
                total = total * M.total_factor(np.ravel(alpha), eta, 0.0, fit).reshape(np.shape(alpha))
    else:
        total = M.PROFILE[model][2](sa, ssp, eta)
    if include_single:
        total = total + S.single_total(sa, ssp, 0.0, eta)
    return total


def albedo_from_alpha(model, alpha, eta, include_single=False):
    """Forward map: total diffuse reflectance for reduced albedo ``alpha`` (array), eta."""
    V.model_name(model)
    alpha = V.nonneg_array("alpha", alpha)
    if np.any(alpha > 1):
        raise ValueError("alpha: reduced albedo must be in [0, 1]")
    return _total_of_alpha(model, alpha, V.eta_value(eta), include_single)


def invert(model, albedo, radius, eta, include_single=False, near_source=False):
    """(sigma_a, sigma_s_prime) whose model total (plus single scattering if asked) equals ``albedo``.

    albedo: total diffuse reflectance per channel in [0, 1]; radius: mean free path 1/sigma_t' (> 0,
    in scene units). Albedos above what the model can reach at alpha' = 1 are clamped to alpha' = 1
    with a ValidityWarning (only QD's 1e-6 shortfall and single-scattering totals reach that).
    near_source (qd): the correction the coefficients will be baked with (True or "shape", the fit for
    inverted input, or "total"), so that the baked total is the albedo.
    """
    model = V.model_name(model)
    near_source = V.near_source_flag(model, near_source)
    albedo = V.nonneg_array("albedo", albedo)
    if np.any(albedo > 1.0):
        raise ValueError(f"albedo: scatter colour must be in [0, 1] (got {albedo.tolist()})")
    radius = V.positive_array("radius", radius)
    eta = V.eta_value(eta)
    albedo, radius = np.broadcast_arrays(albedo, radius)
    target = albedo.ravel()
    lo = np.zeros_like(target)
    hi = np.ones_like(target)
    top = _total_of_alpha(model, hi, eta, include_single, near_source, exact=True)
    for _ in range(_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        above = _total_of_alpha(model, mid, eta, include_single, near_source) >= target
        hi = np.where(above, mid, hi)
        lo = np.where(above, lo, mid)
    alpha = 0.5 * (lo + hi)
    if near_source and model == "qd":
        # the bisection ran on the interpolated correction; polish with the exact one (secant steps)
        a0, f0 = alpha, _total_of_alpha(model, alpha, eta, include_single, near_source, exact=True) - target
        a1 = np.clip(alpha - 1e-4, 0.0, 1.0)
        f1 = _total_of_alpha(model, a1, eta, include_single, near_source, exact=True) - target
        for _ in range(3):
            with np.errstate(invalid="ignore", divide="ignore"):
                step = np.where(f1 != f0, f1 * (a1 - a0) / (f1 - f0), 0.0)
            a0, f0 = a1, f1
            a1 = np.clip(a1 - step, 0.0, 1.0)
            f1 = _total_of_alpha(model, a1, eta, include_single, near_source, exact=True) - target
        alpha = np.where(np.abs(f1) < np.abs(f0), a1, a0)
    alpha = np.where(target <= 0.0, 0.0, alpha)
    unreachable = target > top + 1e-12
    if np.any(unreachable):
        warnings.warn(f"invert({model}): albedo {target[unreachable].tolist()} is above the model's maximum "
                      f"{float(np.min(top)):.6f}; using reduced albedo 1", ValidityWarning, stacklevel=2)
        alpha = np.where(unreachable, 1.0, alpha)
    alpha = alpha.reshape(albedo.shape)
    sigma_t = 1.0 / radius
    return (1.0 - alpha) * sigma_t, alpha * sigma_t
