"""Where each model is outside its validity (PHYSICS.md §8a): messages, never NaN.

The functions still return finite, non-negative values there; :func:`validity` says why the
numbers should not be trusted, and the bakers emit a :class:`ValidityWarning`.
"""
import numpy as np

from . import _validate as V

# Diffusion needs many scattering events before absorption: below this reduced albedo single
# scattering dominates and every diffusion model is off by tens of percent (PHYSICS.md §8a, §8d).
MIN_DIFFUSION_ALBEDO = 0.3
# The classical dipole overshoots the total by +17 % (eta 1.3) to +60 % (eta 1.5) at alpha' = 0.5.
MIN_DIPOLE_ALBEDO = 0.7
# Range of eta over which the models were checked against Monte Carlo in this project.
ETA_CHECKED = (1.0, 2.5)


class ValidityWarning(UserWarning):
    """A profile was evaluated outside the regime where its model is accurate."""


def validity(model, sigma_a, sigma_s_prime, eta):
    """List of human-readable reasons why ``model`` is inaccurate for these inputs (empty: valid)."""
    model = V.model_name(model, V.MODELS + ("single",))
    sa, ssp, stp, alpha = V.coefficients(np.atleast_1d(sigma_a), np.atleast_1d(sigma_s_prime))
    eta = V.eta_value(eta)
    out = []
    empty = np.flatnonzero(stp.ravel() == 0)
    if empty.size:
        out.append(f"channel(s) {empty.tolist()}: sigma_a = sigma_s' = 0, no medium; the profile is zero")
    if model != "single":
        low = np.flatnonzero((stp.ravel() > 0) & (alpha.ravel() < MIN_DIFFUSION_ALBEDO))
        if low.size:
            out.append(f"channel(s) {low.tolist()}: reduced albedo {np.round(alpha.ravel()[low], 4).tolist()} < "
                       f"{MIN_DIFFUSION_ALBEDO}: diffusion is invalid, single scattering dominates")
        if model == "dipole":
            mid = np.flatnonzero((alpha.ravel() >= MIN_DIFFUSION_ALBEDO) & (alpha.ravel() < MIN_DIPOLE_ALBEDO))
            if mid.size:
                out.append(f"channel(s) {mid.tolist()}: the classical dipole overestimates the total by "
                           f"17-60 % at reduced albedo < {MIN_DIPOLE_ALBEDO}; prefer better_dipole or qd")
    if not (ETA_CHECKED[0] <= eta <= ETA_CHECKED[1]):
        out.append(f"eta = {eta:g} is outside [{ETA_CHECKED[0]}, {ETA_CHECKED[1]}], the range checked "
                   "against Monte Carlo")
    return out
