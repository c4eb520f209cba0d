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
