"""Comparison metrics between a model profile and the Monte Carlo reference (annulus averages)."""
import numpy as np

R_RANGE = (0.05, 30.0)      # mfp: where diffusion profiles are compared (PHYSICS.md §8a, §10)


def mc_annulus_energy(case):
    """Energy per annulus (single + multiple) of an MC case: Rd_i * pi (r_{i+1}^2 - r_i^2)."""
    e = case["edges"]
    area = np.pi * (e[1:] ** 2 - e[:-1] ** 2)
    return (case["rd_single"] + case["rd_multiple"]) * area, area


def model_annulus_energy(profiles, model, case, include_single=True, tolerance=1e-3, near_source=False):
    """Exact annulus energies of ``model`` (+ exact single scattering) from closed-form cumulatives."""
    alpha, eta, g = case["albedo"], case["eta"], case["g"]
    sa, ss = 1.0 - alpha, alpha                        # the MC's units: sigma_t = 1, albedo = sigma_s / sigma_t
    ssp = ss * (1.0 - g)                               # similarity (g = 0: sigma_s' = sigma_s)
    e = case["edges"]
    if model == "qd":
        cum = profiles.models.qd_cumulative(e, sa, ssp, eta, tolerance=tolerance, near_source=near_source, g=g)
    else:
        cum = profiles.rd_cumulative(model, e, sa, ssp, eta)
    if include_single:
        cum = cum + profiles.single_cumulative(e, sa, ss, g, eta)
    return np.diff(cum)


def shape_error(model_energy, mc_energy, edges, r_range=R_RANGE):
    """Energy-weighted mean |model/MC - 1| of the unit-energy-normalised profiles over r_range.

    With p = energy fractions over the annuli inside r_range this is sum |p_model - p_mc|.
    """
    inside = (edges[:-1] >= r_range[0] * 0.999) & (edges[1:] <= r_range[1] * 1.001)
    pm = model_energy[inside] / model_energy[inside].sum()
    pc = mc_energy[inside] / mc_energy[inside].sum()
    return float(np.sum(np.abs(pm - pc)))


def absolute_error(model_energy, mc_energy, edges, r_range=R_RANGE):
    """Energy-weighted mean |model/MC - 1| without normalisation (includes the total's error)."""
    inside = (edges[:-1] >= r_range[0] * 0.999) & (edges[1:] <= r_range[1] * 1.001)
    return float(np.sum(np.abs(model_energy[inside] - mc_energy[inside])) / mc_energy[inside].sum())


SHAPE_EDGES = np.concatenate([[0.0], np.geomspace(0.05, 100.0, 32)])   # annuli of radial shapes, mean free paths


def misplaced(shape, reference, area):
    """The share of the light a radial profile puts in the wrong annuli: half the L1 distance of
    the two profiles' energies per annulus (``shape``, ``reference`` per unit area, ``area`` the
    annuli's), each normalised to 1; 0 is the same shape, 1 disjoint."""
    a, b = np.asarray(shape) * area, np.asarray(reference) * area
    return 0.5 * float(np.abs(a / a.sum() - b / b.sum()).sum())


def trapezoid(y, x, axis=-1):
    """The trapezoid rule (numpy >= 2 names it trapezoid; the 1.26 of Blender 4.5's Python only has trapz)."""
    rule = getattr(np, "trapezoid", None) or np.trapz
    return rule(y, x, axis=axis)
