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

**Calibration of the albedo.** Cycles' random walk does not reflect exactly ``A``: rendered under a
uniform white environment, a thick slab reflects 3–18 % less (``CYCLES_RW_REFLECTANCE``, measured
with Cycles itself on Blender 4.5 and 5.3 at four IORs) and never more than about 0.90, where
walks longer than Cycles' 256-step limit are cut off. With a calibration table the fit inverts the
measured curve: the node's Color is the ``A`` whose rendered reflectance equals ``T`` (up to that
ceiling), and ``reflectance_error`` says what is left, as rendered minus wanted.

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


# Rendered total reflectance of Cycles' Random Walk (Subsurface Scattering node, g = 0) against its
# Color A, per IOR of the node: a 2 m thick, 100 m wide slab with mean free path 1 cm under a
# uniform white world, orthographic camera, 16×16 px × 64 samples (noise < 0.002), Blender 4.5.15
# and 5.3.0 (CPU). Reproduced by tests/blender/test_material_preview.py on the pinned 4.5.17 and 5.3.1.
CYCLES_RW_ALBEDO = (0.0, 0.05, 0.1, 0.2, 0.35, 0.5, 0.65, 0.8, 0.9, 0.95, 0.99, 1.0)
CYCLES_RW_REFLECTANCE = {
    "4.5": {1.01: (0.0, 0.0388, 0.0783, 0.1608, 0.2952, 0.4411, 0.5971, 0.7689, 0.8794, 0.8932, 0.8932, 0.8932),
            1.3: (0.0, 0.0399, 0.0804, 0.1644, 0.3000, 0.4464, 0.6024, 0.7724, 0.8823, 0.8962, 0.8962, 0.8962),
            1.5: (0.0, 0.0407, 0.0818, 0.1669, 0.3038, 0.4509, 0.6067, 0.7756, 0.8845, 0.8980, 0.8980, 0.8980),
            2.0: (0.0, 0.0421, 0.0845, 0.1718, 0.3117, 0.4598, 0.6149, 0.7817, 0.8883, 0.9018, 0.9018, 0.9018)},
    "5.3": {1.01: (0.0, 0.0393, 0.0789, 0.1608, 0.2932, 0.4370, 0.5912, 0.7563, 0.8559, 0.8854, 0.8942, 0.8932),
            1.3: (0.0, 0.0405, 0.0810, 0.1644, 0.2980, 0.4425, 0.5964, 0.7601, 0.8589, 0.8880, 0.8967, 0.8962),
            1.5: (0.0, 0.0412, 0.0824, 0.1669, 0.3017, 0.4467, 0.6008, 0.7632, 0.8608, 0.8900, 0.8984, 0.8980),
            2.0: (0.0, 0.0426, 0.0851, 0.1718, 0.3097, 0.4557, 0.6088, 0.7694, 0.8646, 0.8931, 0.9020, 0.9018)},
}


def rendered_reflectance(albedo, ior, table):
    """Cycles' rendered total reflectance for node Color ``albedo`` (3,), bilinear in (IOR, A)."""
    iors = np.array(sorted(table))
    ior = float(np.clip(ior, iors[0], iors[-1]))
    upper = int(np.clip(np.searchsorted(iors, ior), 1, len(iors) - 1))
    w = (ior - iors[upper - 1]) / (iors[upper] - iors[upper - 1])
    curve = (1 - w) * np.array(table[iors[upper - 1]]) + w * np.array(table[iors[upper]])
    return np.interp(np.asarray(albedo, float), CYCLES_RW_ALBEDO, curve)


def calibrated_albedo(total, ior, table):
    """The node Color whose rendered reflectance is ``total`` (3,), capped at Cycles' ceiling."""
    albedos = np.linspace(0.0, 1.0, 1001)
    reflectance = rendered_reflectance(albedos, ior, table)
    envelope = np.maximum.accumulate(reflectance)
    rising = np.concatenate([[True], np.diff(envelope) > 1e-9])  # keep the strictly increasing part
    return np.interp(np.asarray(total, float), envelope[rising], albedos[rising])


@dataclass(frozen=True)
class PreviewFit:
    """Per-channel Random Walk parameters fitted to one baked profile; arrays of shape (3,)."""

    albedo: np.ndarray          # Cycles Subsurface *Color*, surface albedo in [0, 1]
    mfp: np.ndarray             # mean free path ℓ in scene units (before Cycles' radius convention)
    total: np.ndarray           # total reflectance of the baked profile (before clamping)
    mean_distance: np.ndarray   # mean scatter distance of the baked profile, scene units
    cdf_error: np.ndarray       # max |E_lut(r)/T − E_burley(r)/T| over the table, per channel
    reflectance_error: np.ndarray  # Cycles' rendered reflectance minus total (0 without calibration)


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


def profile_moments(r, values=None, cumulative=None, total=None):
    """(cumulative (n, 3), total (3,), mean distance (3,)) of a radial profile table.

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
    mean_distance = np.where(has_energy, first_moment / np.where(has_energy, within, 1.0), 0.0)
    return cumulative, total, mean_distance


def fit_moments(total, mean_distance, ior=1.3, calibration=None, min_mfp=0.0):
    """Random Walk (albedo, mfp) for a profile's total reflectance and mean distance, (3,) each.

    calibration: one of CYCLES_RW_REFLECTANCE's tables, or None to use A = clamp(total, 0, 1).
    """
    total = np.asarray(total, dtype=float)
    mean_distance = np.asarray(mean_distance, dtype=float)
    if calibration is None:
        albedo = np.clip(total, 0.0, 1.0)
        reflectance_error = np.zeros(3)
    else:
        albedo = calibrated_albedo(total, ior, calibration)
        reflectance_error = rendered_reflectance(albedo, ior, calibration) - total
    mfp = np.maximum(mean_distance * burley_shape_factor(albedo) / BURLEY_MEAN_DISTANCE_PER_D, min_mfp)
    return albedo, mfp, reflectance_error


def fit_random_walk(r, values=None, cumulative=None, total=None, ior=1.3, calibration=None):
    """Fit Cycles Random Walk (albedo, mean free path) to a radial profile table (see profile_moments)."""
    cumulative, total, mean_distance = profile_moments(r, values, cumulative, total)
    r = np.asarray(r, dtype=float)
    albedo, mfp, reflectance_error = fit_moments(total, mean_distance, ior, calibration,
                                                 min_mfp=MIN_MFP_FRACTION * r[-1])
    within = cumulative[-1]
    has_energy = within > 1e-12
    d = mfp / burley_shape_factor(albedo)
    lut_cdf = cumulative / np.where(has_energy, within, 1.0)[None, :]
    cdf_error = np.where(has_energy, np.max(np.abs(lut_cdf - burley_cumulative(r, d)), axis=0), 0.0)
    return PreviewFit(albedo=albedo, mfp=mfp, total=total, mean_distance=mean_distance, cdf_error=cdf_error,
                      reflectance_error=reflectance_error)


def fit_lut(lut, ior=1.3, calibration=None):
    """fit_random_walk on a profiles.bake_lut result (uses its cumulative table and total)."""
    return fit_random_walk(lut.r, cumulative=lut.cumulative, total=lut.total, ior=ior, calibration=calibration)
