"""Input checking shared by the public functions: clear ValueErrors that name the argument."""
import math

import numpy as np

MODELS = ("dipole", "better_dipole", "qd")


def model_name(model, allowed=MODELS):
    if not isinstance(model, str) or model not in allowed:
        raise ValueError(f"model: unknown model {model!r}; expected one of {', '.join(allowed)}")
    return model


def nonneg_array(name, value):
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number or array of numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite (got {value!r})")
    if np.any(arr < 0):
        raise ValueError(f"{name}: must be >= 0 (got {value!r})")
    return arr


def positive_array(name, value):
    arr = nonneg_array(name, value)
    if np.any(arr <= 0):
        raise ValueError(f"{name}: must be > 0 (got {value!r})")
    return arr


def coefficients(sigma_a, sigma_s_prime):
    """Validated, broadcast (sigma_a, sigma_s', sigma_t', alpha') arrays; alpha' = 0 where sigma_t' = 0."""
    sa = nonneg_array("sigma_a", sigma_a)
    ssp = nonneg_array("sigma_s_prime", sigma_s_prime)
    try:
        sa, ssp = np.broadcast_arrays(sa, ssp)
    except ValueError:
        raise ValueError(f"sigma_s_prime: shape {ssp.shape} does not match sigma_a's shape {sa.shape} "
                         "(one value per channel, or a scalar)") from None
    stp = sa + ssp
    with np.errstate(invalid="ignore", divide="ignore"):
        alpha = np.where(stp > 0, ssp / np.where(stp > 0, stp, 1.0), 0.0)
    return sa.astype(np.float64), ssp.astype(np.float64), stp, alpha


def eta_value(eta):
    try:
        e = float(eta)
    except (TypeError, ValueError):
        raise ValueError(f"eta: expected a number, got {eta!r}") from None
    if not math.isfinite(e) or e <= 0:
        raise ValueError(f"eta: relative index of refraction must be finite and > 0 (got {eta!r})")
    return e


def auto_tolerance_value(tolerance):
    """An auto choice's tolerance (profiles.auto): a finite number > 0."""
    try:
        t = float(tolerance)
    except (TypeError, ValueError):
        raise ValueError(f"tolerance: expected a number, got {tolerance!r}") from None
    if not math.isfinite(t) or t <= 0:
        raise ValueError(f"tolerance: must be a positive number (got {tolerance!r})")
    return t


def g_array(g):
    try:
        arr = np.asarray(g, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"g: expected a number, got {g!r}") from None
    if not np.all(np.isfinite(arr)) or np.any(np.abs(arr) >= 1):
        raise ValueError(f"g: Henyey-Greenstein anisotropy must be finite and in (-1, 1) (got {g!r})")
    return arr


def tolerance_value(tolerance):
    try:
        t = float(tolerance)
    except (TypeError, ValueError):
        raise ValueError(f"tolerance: expected a number, got {tolerance!r}") from None
    if not (1e-8 <= t <= 0.5):
        raise ValueError(f"tolerance: must be in [1e-8, 0.5] (got {tolerance!r})")
    return t


NEAR_SOURCE_FITS = ("shape", "total")


def near_source_flag(model, near_source):
    """False, or the near-source fit to use: True = "shape" (near_source_fit.py), "shape" or "total"."""
    if isinstance(near_source, (bool, np.bool_)):
        mode = "shape" if near_source else False
    elif isinstance(near_source, str) and near_source in NEAR_SOURCE_FITS:
        mode = near_source
    else:
        raise ValueError(f"near_source: expected True, False, 'shape' or 'total', got {near_source!r}")
    if mode and model != "qd":
        raise ValueError(f"near_source: the near-source correction applies to model 'qd' only, not {model!r}")
    return mode
