"""S(wi)SS physics: diffusion profiles, single scattering, albedo inversion and baked LUTs.

bpy-free (numpy; numba where it pays, with a numpy fallback). Public contract (DESIGN.md §4):

    MODELS                                          ("dipole", "better_dipole", "qd")
    rd(model, r, sigma_a, sigma_s_prime, eta)       multiple-scattering Rd(r), 1/length^2
    rd_total(model, sigma_a, sigma_s_prime, eta)    its integral over the plane
    rd_single(r, sigma_a, sigma_s, g, eta)          single-scattering Rd(r), 1/length^2
    invert(model, albedo, radius, eta, include_single=False) -> (sigma_a, sigma_s_prime)
    bake_lut(model, sigma_a, sigma_s_prime, eta, tolerance=1e-3) -> LUT

All profiles are per unit power entering the medium, for a normally incident beam on a
semi-infinite medium with relative index eta = n_medium / n_outside.
"""
import numpy as np

from . import _validate
from ._jit import HAVE_NUMBA, NUMBA_ERROR
from .fresnel import (boundary_constants, diffuse_reflectance, exit_normalisation, fresnel_moments,
                      fresnel_reflectance)
from .auto import choose_model, choose_thin_option, predicted_error
from .inversion import albedo_from_alpha, invert
from .lut import LUT, bake_lut, lut_eval_into, lut_lookup
from .models import PROFILE as _PROFILE
from .presets import MEASURED
from . import presets
from .single import rd_single, single_cumulative, single_total
from .validity import ValidityWarning, validity

MODELS = _validate.MODELS

__all__ = [
    "MODELS", "rd", "rd_total", "reduced_scattering", "rd_cumulative", "rd_single", "rd_single_total", "single_cumulative",
    "invert", "albedo_from_alpha", "choose_model", "choose_thin_option", "predicted_error", "bake_lut", "LUT", "lut_lookup", "lut_eval_into", "validity",
    "ValidityWarning", "fresnel_reflectance", "fresnel_moments", "boundary_constants",
    "diffuse_reflectance", "exit_normalisation", "MEASURED", "presets", "HAVE_NUMBA", "NUMBA_ERROR",
]


def _options(model, near_source, g):
    model = _validate.model_name(model)
    g = _validate.g_array(g)
    fit = _validate.near_source_flag(model, near_source)
    return model, ({"near_source": fit, "g": g} if fit else {})


def rd(model, r, sigma_a, sigma_s_prime, eta, near_source=False, g=0.0):
    """Multiple-scattering radial diffuse reflectance of ``model`` (1/length^2), shape r.shape + C.

    near_source (qd only) applies photon beam diffusion's near-source correction with the
    parameters measured per channel (near_source.py, near_source_fit.py): True or "shape" for
    coefficients from the albedo inversion (whose total it sets), "total" for physical coefficients;
    g (the phase function's mean cosine, per channel) only selects those parameters: diffusion
    depends on sigma_s' alone.
    """
    model, kw = _options(model, near_source, g)
    return _PROFILE[model][0](r, sigma_a, sigma_s_prime, eta, **kw)


def rd_cumulative(model, r, sigma_a, sigma_s_prime, eta, near_source=False, g=0.0):
    """Energy within radius r, ∫0^r 2 pi r' Rd dr' (exact closed forms), shape r.shape + C."""
    model, kw = _options(model, near_source, g)
    return _PROFILE[model][1](r, sigma_a, sigma_s_prime, eta, **kw)


def rd_total(model, sigma_a, sigma_s_prime, eta, near_source=False, g=0.0):
    """Total multiple-scattering diffuse reflectance ∫ 2 pi r Rd dr (per unit entered power)."""
    model, kw = _options(model, near_source, g)
    return _PROFILE[model][2](sigma_a, sigma_s_prime, eta, **kw)


def reduced_scattering(sigma_s, g):
    """Physical input: sigma_s' = (1 - g) sigma_s (the similarity relation the diffusion models use)."""
    sigma_s = _validate.nonneg_array("sigma_s", sigma_s)
    return (1.0 - _validate.g_array(g)) * sigma_s


def rd_single_total(sigma_a, sigma_s, g, eta):
    """Total single-scattering reflectance for a normally incident beam (exact quadrature)."""
    return single_total(sigma_a, sigma_s, g, eta)
