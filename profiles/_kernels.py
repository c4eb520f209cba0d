"""numba kernels for the hot loops of LUT baking; each mirrors a numpy implementation exactly.

Used only when numba is available (``_jit.HAVE_NUMBA``); the numpy code in models.py and single.py
is the reference and the fallback, and the tests check both give the same numbers.
"""
import math

import numpy as np

from ._jit import njit

# Serial on purpose: a LUT bake is ~1e5-1e6 exponentials (a few ms on one core). numba's parallel
# barrier made it 4x slower whenever the other core was busy (measured: 6.4 vs 27.7 ns per term),
# and inside Blender the other cores belong to the UI and Cycles.


@njit
def qd_rd_kernel(r, stp, v, w, out):
    """out[j, c] = stp_c^2 sum_k W[k, c] G2(v[k, c], stp_c r_j): QD Gaussians in optical units."""
    inv_2pi = 1.0 / (2.0 * math.pi)
    for j in range(r.shape[0]):
        for c in range(stp.shape[0]):
            x = r[j] * stp[c]
            x2 = x * x
            acc = 0.0
            for k in range(v.shape[0] - 1, -1, -1):      # widest first; stop once e^{-x^2/2v} < e^{-60}
                e = x2 / (2.0 * v[k, c])
                if e > 60.0:
                    break
                acc += w[k, c] * math.exp(-e) / v[k, c]
            out[j, c] = acc * inv_2pi * stp[c] * stp[c]


@njit
def single_rd_kernel(x, level, q, hw, out):
    """out[j] = ∫ e^{-x_j q} h(q) dq with the node row of x_j's scale level (single.py)."""
    for j in range(x.shape[0]):
        acc = 0.0
        lv = level[j]
        for i in range(q.shape[1]):
            acc += math.exp(-x[j] * q[lv, i]) * hw[lv, i]
        out[j] = acc


@njit
def qd_cumulative_kernel(r, stp, v, w, out):
    """out[j, c] = sum_k W[k, c] (1 - exp(-(stp_c r_j)^2 / (2 v[k, c]))): QD energy within r_j."""
    for j in range(r.shape[0]):
        for c in range(stp.shape[0]):
            x = r[j] * stp[c]
            x2 = x * x
            acc = 0.0
            for k in range(v.shape[0]):
                if w[k, c] != 0.0:
                    acc += w[k, c] * -math.expm1(-x2 / (2.0 * v[k, c]))
            out[j, c] = acc


@njit
def _point_flux(r2, z, s):
    rho = math.sqrt(r2 + z * z)
    if rho < 1e-300:
        rho = 1e-300
    return z * (1.0 + s * rho) * math.exp(-s * rho) / (4.0 * math.pi * rho * rho * rho)


@njit
def slab_radial_kernel(s, zb, d, r, z0, weights, pairs, tolerance, R, T):
    """R[j], T[j] = sum over the depth nodes k (weights[k]) of the finite slab's image series at
    radius r[j] (profiles.slab._radial_optical, its numpy loop, per radius): pair 0, then +-1, +-2,
    ... until a step adds at most ``tolerance`` of the sum on both faces, or ``pairs``."""
    period = 2.0 * (d + 2.0 * zb)
    for j in range(r.shape[0]):
        r2 = r[j] * r[j]
        acc_R = 0.0
        acc_T = 0.0
        for i in range(pairs + 1):
            step_R = 0.0
            step_T = 0.0
            mag_R = 0.0
            mag_T = 0.0
            for k in range(z0.shape[0]):
                sr = 0.0
                st = 0.0
                for sign in (1, -1):
                    if i == 0 and sign == -1:
                        break
                    m = i * sign
                    zr = m * period + z0[k]
                    zv = m * period - z0[k] - 2.0 * zb
                    sr += _point_flux(r2, zr, s) - _point_flux(r2, zv, s)
                    st += _point_flux(r2, d - zr, s) - _point_flux(r2, d - zv, s)
                step_R += weights[k] * sr
                step_T += weights[k] * st
                mag_R += weights[k] * abs(sr)
                mag_T += weights[k] * abs(st)
            acc_R += step_R
            acc_T += step_T
            if i > 0 and mag_R <= tolerance * abs(acc_R) and mag_T <= tolerance * max(abs(acc_T), 1e-300):
                break
        R[j] = acc_R
        T[j] = acc_T
