"""Special functions without scipy (Blender ships numpy only).

``erfcx(x) = exp(x^2) erfc(x)``, the scaled complementary error function. Quantized diffusion needs
it for the extended-source depth weights (d'Eon & Irving 2011; PHYSICS.md §4 step 3): the product
``exp(a) * erfc(b)`` overflows long before its value does.
"""
import math

import numpy as np


_INV_SQRT_PI = 1.0 / math.sqrt(math.pi)
# Below this, exp(x^2) * erfc(x) is exact to ~1e-13 relative in double precision (erfc(25) ~ 1e-273
# is still a normal number); above it the asymptotic series is exact to ~3e-13.
_ERFCX_SWITCH = 25.0


_erfc_ufunc = np.frompyfunc(math.erfc, 1, 1)


def erfcx(x):
    """Vectorised exp(x^2) erfc(x) (numpy); above _ERFCX_SWITCH the asymptotic series of
    Abramowitz & Stegun 7.1.23: 1/(x sqrt(pi)) * sum (-1)^m (2m-1)!! / (2x^2)^m."""
    x = np.asarray(x, dtype=np.float64)
    out = np.empty_like(x)
    small = x < _ERFCX_SWITCH
    xs = np.maximum(x[small], -26.0)
    out[small] = np.exp(xs * xs) * _erfc_ufunc(xs).astype(np.float64)
    xl = x[~small]
    inv2 = 1.0 / (xl * xl)
    out[~small] = _INV_SQRT_PI / xl * (1.0 - inv2 * (0.5 - inv2 * (0.75 - inv2 * (1.875 - inv2 * 6.5625))))
    return out
