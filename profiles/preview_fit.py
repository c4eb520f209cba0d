"""Fit of Cycles' own Random Walk subsurface parameters to a baked radial profile (bpy-free).

The live preview renders each S(wi)SS layer through Cycles' Subsurface Scattering node
(method Random Walk) instead of the exact prepass. This module chooses that node's two inputs per
RGB channel so that Cycles reproduces the two numbers of the baked profile that matter most:

* **total reflectance** ``T = ∫ 2πr Rd(r) dr`` → the node's *Color* (surface albedo ``A``).
  Cycles inverts ``A`` to a single-scattering albedo with the Chiang, Kutz & Burley 2016 fit so that
  the random walk's total reflectance equals ``A``; ``A`` is clamped to [0, 1] (Cycles' range).
* **mean scatter distance** ``m = ∫ r · 2πr Rd dr / T`` → the node's *Radius* (mean free path ``ℓ``).
  Cycles makes its random walk look like Christensen–Burley normalized diffusion with the same
  ``ℓ`` (Burley 2015, "diffuse surface transmission" fit, eq. 6: ``d = ℓ / s(A)``,
  ``s(A) = 1.9 − A + 3.5 (A − 0.8)²``; Cycles ``bssrdf_burley_fitting``). Burley's profile
  ``R(r) = A (e^{−r/d} + e^{−r/3d}) / (8π d r)`` has mean distance ``m = 2.5 d``, hence
  ``ℓ = m · s(A) / 2.5``.

The error of the fit is the shape the two numbers do not pin down: ``cdf_error`` is the largest
difference between the normalised cumulative energy ``E(r)/T`` of the baked profile and that of the
fitted Burley profile ``1 − e^{−r/d}/4 − 3 e^{−r/3d}/4`` (a Kolmogorov–Smirnov distance, 0 … 1),
per channel. It measures how far the preview's radial falloff is from the exact one; the total
reflectance and the mean distance match by construction (up to the clamp of ``A``). The random walk
itself matches Burley only approximately (Chiang et al. 2016 report a close visual match).

Units: ``r`` in scene units, ``Rd`` in 1/unit², ``ℓ`` in scene units.
"""
from dataclasses import dataclass

import numpy as np

BURLEY_MEAN_DISTANCE_PER_D = 2.5  # ∫ r (e^{-r/d} + e^{-r/3d}) dr / ∫ (e^{-r/d} + e^{-r/3d}) dr = 10d²/4d

# Smallest mean free path handed to Cycles, relative to the profile's range: Cycles replaces radii
# below its BSSRDF_MIN_RADIUS by a diffuse closure, which is the right limit for a black channel.
MIN_MFP_FRACTION = 1e-6


@dataclass(frozen=True)
class PreviewFit:
    """Per-channel Random Walk parameters fitted to one baked profile; arrays of shape (3,)."""

    albedo: np.ndarray          # Cycles Subsurface *Color*, surface albedo in [0, 1]
    mfp: np.ndarray             # mean free path ℓ in scene units (before Cycles' radius convention)
    total: np.ndarray           # total reflectance of the baked profile (before clamping)
    mean_distance: np.ndarray   # mean scatter distance of the baked profile, scene units
    cdf_error: np.ndarray       # max |E_lut(r)/T − E_burley(r)/T| over the table, per channel


def burley_shape_factor(albedo):
    """Burley 2015 eq. 6 (diffuse surface transmission): s(A) = 1.9 − A + 3.5 (A − 0.8)²."""
    albedo = np.asarray(albedo, dtype=float)
    return 1.9 - albedo + 3.5 * (albedo - 0.8) ** 2


def burley_cumulative(r, d):
    """Normalised energy of Burley's profile within radius r: 1 − e^{−r/d}/4 − 3e^{−r/3d}/4."""
    r = np.asarray(r, dtype=float)[:, None]
    d = np.maximum(np.asarray(d, dtype=float)[None, :], 1e-30)  # d = 0 only for black channels
    return 1.0 - 0.25 * np.exp(-r / d) - 0.75 * np.exp(-r / (3.0 * d))


def cumulative_from_values(r, values):
    """∫_0^{r_k} 2πr Rd dr by the trapezoid rule on 2πr·Rd, which stays finite at r = 0.

    At r = 0 the integrand is taken as 0 (extended-source profiles diverge like 1/r there, so the
    product 2πr·Rd tends to a finite value that the first interval's trapezoid approximates).
    """
    r = np.asarray(r, dtype=float)
    values = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore"):  # 0 · inf at r = 0, replaced on the next line
        flux = 2.0 * np.pi * r[:, None] * values
    flux[r == 0.0] = 0.0
    steps = 0.5 * (flux[1:] + flux[:-1]) * np.diff(r)[:, None]
    return np.concatenate([np.zeros((1, values.shape[1])), np.cumsum(steps, axis=0)])


def fit_random_walk(r, values=None, cumulative=None, total=None):
    """Fit Cycles Random Walk (albedo, mean free path) to a radial profile table.

    r: (n,) increasing radii starting at 0, scene units. values: (n, 3) Rd(r) in 1/unit², or
    cumulative: (n, 3) ∫_0^r 2πr' Rd dr' (preferred when the table has it: exact disk integrals).
    total: (3,) total reflectance including energy beyond r_max; defaults to cumulative[-1].
    """
    r = np.asarray(r, dtype=float)
    if r.ndim != 1 or r.size < 2 or np.any(np.diff(r) <= 0) or r[0] < 0:
        raise ValueError("r must be an increasing 1-D array of at least two radii >= 0")
    if cumulative is None:
        if values is None:
            raise ValueError("values or cumulative is required")
        cumulative = cumulative_from_values(r, values)
    cumulative = np.asarray(cumulative, dtype=float)
    if cumulative.shape != (r.size, 3) or not np.all(np.isfinite(cumulative)):
        raise ValueError("cumulative must be a finite (n, 3) array")
    within = cumulative[-1]
    total = within if total is None else np.asarray(total, dtype=float)
    if total.shape != (3,) or not np.all(np.isfinite(total)) or np.any(total < 0):
        raise ValueError("total must be three finite values >= 0")

    # Mean distance by parts: ∫ r dE = r_max E(r_max) − ∫ E dr (no 1/r at the origin).
    area_under_cumulative = np.sum(0.5 * (cumulative[1:] + cumulative[:-1]) * np.diff(r)[:, None], axis=0)
    first_moment = r[-1] * within - area_under_cumulative
    has_energy = within > 1e-12
    safe_within = np.where(has_energy, within, 1.0)
    mean_distance = np.where(has_energy, first_moment / safe_within, 0.0)

    albedo = np.clip(total, 0.0, 1.0)
    mfp = mean_distance * burley_shape_factor(albedo) / BURLEY_MEAN_DISTANCE_PER_D
    mfp = np.maximum(mfp, MIN_MFP_FRACTION * r[-1])

    d = mfp / burley_shape_factor(albedo)
    lut_cdf = cumulative / safe_within[None, :]
    cdf_error = np.where(has_energy, np.max(np.abs(lut_cdf - burley_cumulative(r, d)), axis=0), 0.0)
    return PreviewFit(albedo=albedo, mfp=mfp, total=total, mean_distance=mean_distance, cdf_error=cdf_error)


def fit_lut(lut):
    """fit_random_walk on a profiles.bake_lut result (uses its cumulative table and total)."""
    return fit_random_walk(lut.r, cumulative=lut.cumulative, total=lut.total)
