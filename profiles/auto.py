"""The ``auto`` model: the cheapest model whose predicted error is under a tolerance.

Predicted error = energy-weighted shape error of the model (+ exact single scattering) against the
project's Monte Carlo, measured on a grid of reduced albedo x eta (tools/gen_auto_table.py prints
this table from tests/data; tests/test_profiles_auto.py checks they still agree), interpolated in
log(1 - alpha') and eta, the worst channel counting. Cost order is the LUT bake time (render-time
cost is the same for all models: one LUT lookup): dipole, better_dipole, qd, qd with the
near-source correction.
"""
import numpy as np

from . import _validate as V

ALBEDOS = (0.3, 0.5, 0.7, 0.9, 0.99, 0.999)
ETAS = (1.0, 1.3, 1.5)
SHAPE_ERROR = {
    'dipole': (
        (0.283, 0.254, 0.216, 0.16, 0.116, 0.111),
        (0.478, 0.381, 0.288, 0.202, 0.136, 0.11),
        (0.602, 0.484, 0.361, 0.291, 0.234, 0.187),
    ),
    'better_dipole': (
        (0.105, 0.155, 0.18, 0.17, 0.132, 0.126),
        (0.145, 0.18, 0.178, 0.138, 0.092, 0.081),
        (0.167, 0.202, 0.181, 0.123, 0.067, 0.051),
    ),
    'qd': (
        (0.02, 0.022, 0.017, 0.034, 0.078, 0.089),
        (0.04, 0.017, 0.027, 0.06, 0.061, 0.061),
        (0.057, 0.029, 0.032, 0.074, 0.049, 0.045),
    ),
    'qd_near_source': (
        (0.02, 0.022, 0.017, 0.019, 0.04, 0.046),
        (0.04, 0.017, 0.01, 0.011, 0.022, 0.025),
        (0.057, 0.029, 0.008, 0.008, 0.012, 0.016),
    ),
}
# (key, model, near_source) from cheapest to dearest to bake
CHOICES = (("dipole", "dipole", False), ("better_dipole", "better_dipole", False), ("qd", "qd", False),
           ("qd_near_source", "qd", True))


def predicted_error(model, sigma_a, sigma_s_prime, eta, near_source=False):
    """Predicted shape error per channel (interpolated MC comparison), shape of the coefficients."""
    V.model_name(model)
    key = "qd_near_source" if V.near_source_flag(model, near_source) else model
    sa, ssp, stp, alpha = V.coefficients(np.atleast_1d(sigma_a), np.atleast_1d(sigma_s_prime))
    eta = V.eta_value(eta)
    x_grid = np.log10(1.0 - np.array(ALBEDOS))
    x = np.log10(np.clip(1.0 - alpha, 1.0 - ALBEDOS[-1], 1.0 - ALBEDOS[0]))
    grid = np.array(SHAPE_ERROR[key])
    per_eta = np.array([np.interp(-x.ravel(), -x_grid, row) for row in grid])     # (n_eta, C)
    e = min(max(eta, ETAS[0]), ETAS[-1])
    out = np.array([np.interp(e, ETAS, per_eta[:, c]) for c in range(per_eta.shape[1])])
    return np.where(stp.ravel() > 0, out, 0.0).reshape(sa.shape)     # no medium: nothing to get wrong


def choose_model(sigma_a, sigma_s_prime, eta, tolerance=0.10):
    """(model, near_source, predicted worst-channel error): the cheapest choice predicted within
    ``tolerance``; when none is (low albedo, eta far from the measured range), the most accurate.
    """
    tolerance = V.auto_tolerance_value(tolerance)
    best = None
    for _, model, near in CHOICES:
        err = float(np.max(predicted_error(model, sigma_a, sigma_s_prime, eta, near_source=near)))
        if err <= tolerance:
            return model, near, err
        if best is None or err < best[2]:
            best = (model, near, err)
    return best


# -- Thin Parts' per-object auto: the cheapest thickness option within the tolerance ------------------

# (option, Thin Parts, Slab Shapes) from cheapest to dearest: the semi-infinite gather, Thin Parts
# with the semi-infinite shapes, Thin Parts with the slab's own shapes (the reference)
THIN_OPTIONS = (("off", False, False), ("thin_parts", True, False), ("slab_shapes", True, True))


def choose_thin_option(media, thickness, areas, tolerance=0.10, slab_shapes=True):
    """(option, {option: predicted error}, thin share): for the samples of one object's material
    (their ``thickness``, np.inf where no far side is within reach, and ``areas``) and the
    material's diffusion media (``media``: (sigma_a, sigma_s', eta) per table): "off" where its
    predicted error (profiles.slab.thin_option_errors: the RMS over the object's thin region, the
    worst channel of the worst table) is within ``tolerance``, else the most the material allows:
    Slab Shapes, or Thin Parts where ``slab_shapes`` is False. Thin share: the largest share of the
    object's area that a table's thin region covers.

    Thin Parts without Slab Shapes is not chosen in between, though its error is predicted (and
    returned): the prediction is a flat slab's, and on the curved thin parts where it was under the
    tolerance (a cylinder, a bowl, a sphere: 0.02-0.04) the truth scenes measured 1-3 points of
    relative RMSE more than with Slab Shapes (docs/accuracy.md §7); "off" where predicted within
    the tolerance measured the same or better."""
    from . import slab          # loaded where used (profiles' __init__ leaves slab out)
    tolerance = V.auto_tolerance_value(tolerance)
    errors, share = {"off": 0.0, "thin_parts": 0.0}, 0.0
    for medium in media:
        predicted, thin_share = slab.thin_option_errors(medium[0], medium[1], medium[2], thickness, areas)
        share = max(share, float(np.max(thin_share)))
        for name, e in predicted.items():
            errors[name] = max(errors[name], float(np.max(e)))
    if errors["off"] <= tolerance:
        return "off", errors, share
    return ("slab_shapes" if slab_shapes else "thin_parts"), errors, share
