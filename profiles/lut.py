"""Baked radial lookup tables: Rd(r) per channel on a grid uniform in sqrt(r).

A LUT is what the illumination-map gather and the Blender node group consume, so evaluating it is
one square root, one index and a linear blend per channel (:func:`lut_lookup`, numba-callable).

Range and resolution come from the profile and a tolerance ``tol`` (relative to each channel's
total reflectance):

* ``r_max`` is the smallest radius outside which every channel has at most ``tol`` of its energy
  (from the exact cumulative energy of the model, never from samples of Rd); what lies outside is
  stored as ``energy_left_out``.
* the number of nodes doubles (65, 129, ... up to 16385) until the interpolation error, measured at
  every mid-point as ∫ 2 pi r |Rd_lut - Rd| dr, is at most ``tol`` in every channel.

Nodes are r_k = r_max (k / (n-1))^2: dense near the source where the profiles are steep, sparse in
the exponential tail. The exact cumulative energy is stored beside the values and interpolated with
cubic Hermite polynomials whose slopes (2 pi r Rd) are exact: that gives the energy inside a disk,
which the prepass needs for a sample's own footprint (DESIGN.md §6).
"""
import math
import warnings

import numpy as np

from . import _validate as V
from ._jit import HAVE_NUMBA, njit, prange
from . import models as M
from . import qd as Q
from . import single as S
from .validity import ValidityWarning, validity

N_START = 65
N_MAX = 16385


class LUT:
    """Per-channel radial profile table (see module docstring). Call it on radii: ``lut(r) -> (N, C)``."""

    def __init__(self, model, r_max, values, cumulative, total, energy_left_out, tolerance,
                 interpolation_error, params, warnings_=()):
        self.model = model
        self.r_max = float(r_max)
        self.values = np.ascontiguousarray(values, dtype=np.float64)
        self.cumulative = np.ascontiguousarray(cumulative, dtype=np.float64)
        self.total = np.asarray(total, dtype=np.float64)
        self.energy_left_out = np.asarray(energy_left_out, dtype=np.float64)
        self.tolerance = float(tolerance)
        self.interpolation_error = np.asarray(interpolation_error, dtype=np.float64)
        self.params = dict(params)
        self.warnings = list(warnings_)

    @property
    def n(self):
        return self.values.shape[0]

    @property
    def channels(self):
        return self.values.shape[1]

    @property
    def r(self):
        k = np.arange(self.n, dtype=np.float64) / (self.n - 1)
        return self.r_max * k * k

    @property
    def valid(self):
        return not self.warnings

    def __call__(self, r):
        r = np.asarray(r, dtype=np.float64)
        out = np.empty(r.shape + (self.channels,))
        flat = np.ascontiguousarray(r.ravel())
        if HAVE_NUMBA and flat.size >= 256:
            lut_eval_into(self.values, self.r_max, flat, out.reshape(-1, self.channels))
        else:
            out.reshape(-1, self.channels)[:] = _eval_numpy(self.values, self.r_max, flat)
        return out

    def energy_within(self, r):
        """∫0^r 2 pi r' Rd dr' per channel (cubic Hermite in sqrt(r) with exact slopes); total beyond r_max."""
        r = np.asarray(r, dtype=np.float64)
        flat = r.ravel()
        n1 = self.n - 1
        u = np.sqrt(np.clip(flat, 0.0, self.r_max) / self.r_max) * n1
        i = np.minimum(u.astype(np.int64), n1 - 1)
        t = (u - i)[:, None]
        grid = self.r
        # dC/du = 2 pi r Rd(r) dr/du, r = r_max (u/n1)^2  =>  dr/du = 2 sqrt(r r_max) / n1
        slope = 2.0 * math.pi * grid[:, None] * self.values * (2.0 * np.sqrt(grid * self.r_max) / n1)[:, None]
        c0, c1 = self.cumulative[i], self.cumulative[i + 1]
        m0, m1 = slope[i], slope[i + 1]
        h00 = 2 * t ** 3 - 3 * t ** 2 + 1
        h10 = t ** 3 - 2 * t ** 2 + t
        h01 = -2 * t ** 3 + 3 * t ** 2
        h11 = t ** 3 - t ** 2
        val = h00 * c0 + h10 * m0 + h01 * c1 + h11 * m1
        lo = np.minimum(c0, c1)
        hi = np.maximum(c0, c1)
        val = np.clip(val, lo, hi)                    # cumulative energy is monotone
        val = np.where((flat > self.r_max)[:, None], self.total, val)
        return val.reshape(r.shape + (self.channels,))

    def reshaped(self, values, total=None, trim=True):
        """A table holding ``values`` (n, C, on this table's grid) instead, scaled so that its energy
        (the exact integral of its own interpolant, linear in sqrt(r)) is ``total`` (default this
        table's) in every channel that has any. With ``trim`` its range ends where every channel has
        all but this table's tolerance of its energy (the values resampled onto the shorter grid):
        a narrower shape costs the gather's traversal less. For profiles.slab.slab_tables."""
        values = np.maximum(np.asarray(values, dtype=np.float64), 0.0)
        if values.shape != self.values.shape:
            raise ValueError("values: expected the table's shape {}".format(self.values.shape))
        r_max = self.r_max
        cumulative = _interpolant_energy(values, r_max)
        if trim:
            have = cumulative[-1]
            enough = np.all((cumulative >= (1.0 - self.tolerance) * have[None, :]) | (have[None, :] <= 0), axis=1)
            end = int(np.argmax(enough)) if np.any(enough) else self.n - 1
            end = min(self.n - 1, max(end + 1, 2))
            if end < self.n - 1:
                r_new = self.r[end]
                k = np.arange(self.n) / (self.n - 1)
                at = np.sqrt(r_new * k * k / r_max) * (self.n - 1)        # positions on the old u grid
                i = np.minimum(at.astype(np.int64), self.n - 2)
                f = (at - i)[:, None]
                values = values[i] * (1.0 - f) + values[i + 1] * f
                r_max = r_new
                cumulative = _interpolant_energy(values, r_max)
        target = self.total if total is None else np.broadcast_to(np.asarray(total, np.float64), self.total.shape)
        have = cumulative[-1]
        scale = np.where(have > 0, target / np.where(have > 0, have, 1.0), 0.0)
        return LUT(self.model, r_max, values * scale, cumulative * scale, np.where(have > 0, target, 0.0),
                   np.zeros_like(self.total), self.tolerance, self.interpolation_error, self.params, self.warnings)

    def as_image_rows(self):
        """(2, n, C) float32: row 0 Rd(r_k), row 1 the cumulative energy (for float lookup textures)."""
        return np.stack([self.values, self.cumulative]).astype(np.float32)

    def __repr__(self):
        return (f"LUT(model={self.model!r}, n={self.n}, r_max={self.r_max:.6g}, "
                f"total={np.array2string(self.total, precision=4)}, tolerance={self.tolerance:g})")


def _interpolant_energy(values, r_max):
    """(n, C) the cumulative energy 2 pi ∫0^r_k Rd r dr of a table's own interpolant (linear in
    u = sqrt(r / r_max) (n - 1)): per segment a quartic in u, so 3-point Gauss is exact."""
    n1 = values.shape[0] - 1
    x, w = np.polynomial.legendre.leggauss(3)
    t = 0.5 * (x + 1.0)
    u = np.arange(n1)[:, None] + t[None, :]
    r = r_max * (u / n1) ** 2
    drdu = 2.0 * r_max * u / n1 ** 2
    rd = values[:-1, None, :] * (1.0 - t)[None, :, None] + values[1:, None, :] * t[None, :, None]
    pieces = np.einsum("k,skc->sc", 0.5 * w, 2.0 * np.pi * (r * drdu)[:, :, None] * rd)
    return np.concatenate([np.zeros((1, values.shape[1])), np.cumsum(pieces, axis=0)])


def _eval_numpy(values, r_max, r):
    n1 = values.shape[0] - 1
    u = np.sqrt(np.maximum(r, 0.0) / r_max) * n1
    i = np.minimum(u.astype(np.int64), n1 - 1)
    f = (u - i)[:, None]
    out = values[i] * (1.0 - f) + values[i + 1] * f
    out[u > n1] = 0.0
    return out


@njit(inline="always")
def lut_lookup(values, scale, r, c):
    """Rd(r) of channel c; ``scale = (n-1)/sqrt(r_max)``. Zero beyond r_max. numba-callable."""
    n1 = values.shape[0] - 1
    u = math.sqrt(r) * scale
    if u >= n1:
        return 0.0
    i = int(u)
    f = u - i
    return values[i, c] + (values[i + 1, c] - values[i, c]) * f


@njit(parallel=True)
def lut_eval_into(values, r_max, r, out):
    """out[j, c] = Rd(r[j]) for every channel: the bulk lookup (parallel)."""
    scale = (values.shape[0] - 1) / math.sqrt(r_max)
    channels = values.shape[1]
    for j in prange(r.shape[0]):
        for c in range(channels):
            out[j, c] = lut_lookup(values, scale, r[j], c)


# --------------------------------------------------------------------------------------------------

def _profile_functions(model, sigma_a, sigma_s_prime, eta, g, tolerance, near_source=False):
    """(rd(r), cumulative(r), total) closures for one model, r of shape (N,) -> (N, C)."""
    if model == "single":
        g = V.g_array(g)
        sigma_s = np.asarray(sigma_s_prime, dtype=np.float64) / (1.0 - g)
        args = (sigma_a, sigma_s, g, eta)
        return (lambda r: S.rd_single(r, *args), lambda r: S.single_cumulative(r, *args),
                S.single_total(*args))
    rd, cum, tot = M.PROFILE[model]
    if model == "qd":
        stp, V_, W_ = Q._qd_setup(sigma_a, sigma_s_prime, eta, tolerance)     # Gaussians built once
        if not near_source:
            return (lambda r: Q.qd_rd_table(r, stp, V_, W_), lambda r: Q.qd_cumulative_table(r, stp, V_, W_),
                    W_.sum(axis=0))
        alpha = M.coefficients(sigma_a, sigma_s_prime)[3]
        return (lambda r: M._qd_corrected(Q.qd_rd_table(r, stp, V_, W_), stp, alpha, eta, r, False, tolerance, g,
                                          near_source),
                lambda r: M._qd_corrected(Q.qd_cumulative_table(r, stp, V_, W_), stp, alpha, eta, r, True,
                                          tolerance, g, near_source),
                M.qd_total(sigma_a, sigma_s_prime, eta, tolerance=tolerance, near_source=near_source, g=g))
    return (lambda r: rd(r, sigma_a, sigma_s_prime, eta), lambda r: cum(r, sigma_a, sigma_s_prime, eta),
            tot(sigma_a, sigma_s_prime, eta))


def _radius_for_energy(cumulative, total, fraction, r_scale):
    """Smallest r (per channel) with cumulative(r) >= fraction * total, by bisection in log r."""
    lo = np.full(total.shape, 1e-7) * r_scale
    hi = np.full(total.shape, 1e8) * r_scale          # far beyond any power-law tail at tolerance >= 1e-8
    target = fraction * total
    while np.any(hi / lo > 1.001):                    # r_max to 0.1 %: ~24 steps
        mid = np.sqrt(lo * hi)
        c = np.diagonal(cumulative(mid))             # channel k evaluated at its own radius mid[k]
        inside = c >= target
        hi = np.where(inside, mid, hi)
        lo = np.where(inside, lo, mid)
    return hi


def bake_lut(model, sigma_a, sigma_s_prime, eta, tolerance=1e-3, g=0.0, r_limit=None, near_source=False):
    """Bake a per-channel LUT of ``model``'s Rd(r) (see module docstring).

    model: one of MODELS, or ``"single"`` for single scattering (then sigma_s = sigma_s' / (1 - g)).
    sigma_a, sigma_s_prime: per-channel coefficients (1/length), shape (C,) or scalar.
    tolerance: energy left out and interpolation error, each relative to the channel's total.
    r_limit: optional cap on r_max (the geometry scale); energy beyond it is reported as left out.
    near_source: qd only, the near-source correction (near_source.py, its (scale, weight) measured per
    channel's alpha', eta and g: near_source_fit.py): True or "shape" for coefficients from the albedo
    inversion (artist input), "total" for physical input.
    g: the phase function's mean cosine per channel (physical input); single scattering uses it, and
    the near-source correction's parameters depend on it.
    """
    model = V.model_name(model, V.MODELS + ("single",))
    near_source = V.near_source_flag(model, near_source)
    sa, ssp = V.coefficients(np.atleast_1d(sigma_a), np.atleast_1d(sigma_s_prime))[:2]
    if sa.ndim != 1:
        raise ValueError("sigma_a: expected a scalar or a 1-D array of channels")
    eta = V.eta_value(eta)
    tolerance = V.tolerance_value(tolerance)
    if r_limit is not None:
        r_limit = float(V.positive_array("r_limit", r_limit))
    messages = validity(model, sa, ssp, eta)
    for msg in messages:
        warnings.warn(f"bake_lut({model}): {msg}", ValidityWarning, stacklevel=2)

    rd, cumulative, total = _profile_functions(model, sa, ssp, eta, g, tolerance, near_source)
    total = np.asarray(total, dtype=np.float64)
    stp = sa + ssp
    scale = 1.0 / max(float(np.min(stp[stp > 0])) if np.any(stp > 0) else 1.0, 1e-300)
    lit = total > 0
    if not np.any(lit):
        r_max = scale
    else:
        radii = _radius_for_energy(cumulative, np.where(lit, total, 1.0), 1.0 - tolerance, scale)
        r_max = float(np.max(np.where(lit, radii, 0.0)))
    if r_limit is not None:
        r_max = min(r_max, r_limit)

    n = N_START
    k = np.arange(n) / (n - 1)
    r_nodes = r_max * k * k
    values = rd(r_nodes)
    while True:
        km = (np.arange(n - 1) + 0.5) / (n - 1)
        r_mid = r_max * km * km
        v_mid = rd(r_mid)
        lerp = 0.5 * (values[:-1] + values[1:])
        dr = np.diff(r_nodes)
        err = np.sum(2.0 * np.pi * r_mid[:, None] * np.abs(lerp - v_mid) * dr[:, None], axis=0)
        rel_err = np.where(lit, err / np.where(lit, total, 1.0), 0.0)
        if np.all(rel_err <= tolerance) or n >= N_MAX:
            break
        merged = np.empty((2 * n - 1,) + values.shape[1:])
        merged[0::2] = values
        merged[1::2] = v_mid
        values = merged
        n = 2 * n - 1
        k = np.arange(n) / (n - 1)
        r_nodes = r_max * k * k
    if np.any(rel_err > tolerance):
        messages.append(f"LUT resolution capped at {N_MAX} nodes: interpolation error "
                        f"{float(np.max(rel_err)):.2g} exceeds the tolerance")
    cum_nodes = np.minimum(cumulative(r_nodes), total)
    cum_nodes = np.maximum.accumulate(cum_nodes, axis=0)
    left_out = np.maximum(total - cum_nodes[-1], 0.0)
    params = {"sigma_a": sa.tolist(), "sigma_s_prime": ssp.tolist(), "eta": eta, "g": float(np.mean(g)),
              "r_limit": r_limit, "near_source": near_source}
    return LUT(model, r_max, np.maximum(values, 0.0), cum_nodes, total, left_out, tolerance, rel_err,
               params, messages)
