"""The near-source correction's parameters, measured per reduced albedo, eta and g.

near_source.py's family kappa = 1 - w exp(-2 s sigma_t' (d_r + z)) has pbrt-v3's kappa at s = w = 1.
Against the project's Monte Carlo that one member removes too much light at low albedo (QD alone is
better below alpha' ~ 0.6) and, in forward-scattering media (g = 0.8), removes it too close to the
source. The tables below hold one scale s per g and, per grid node (alpha' x eta x g), the weight w
chosen against the MC (tests/data kinds "stress" and "aniso_grid") by tools/gen_near_source_fit.py,
which printed them (tests/test_profiles_near_source.py checks they are still what the data give),
for two fits:

  "shape"  the smallest shape error of QD + correction + exact single scattering (unit-energy
           profiles): for coefficients from the albedo inversion (artist input), whose total the
           inversion sets, so that only the shape is left to get right;
  "total"  the smallest shape + absolute error: for physical input, whose coefficients fix the
           total, which diffusion overestimates (PHYSICS.md §8d) and the correction lowers.

Between nodes log2 s is interpolated linearly in g, and w in log10(1 - alpha'), eta and g;
outside the grid the nearest edge holds. The hold-out cases (kind "holdout", none of the grid's
alpha', eta or g) check the interpolation; docs/physics.md §2.2 has the figures.

Per channel: a material whose red channel has alpha' = 0.999 and blue 0.4 gets a near-full
correction in red and little or none in blue.
"""
import functools
import math

import numpy as np

from ._validate import NEAR_SOURCE_FITS

FITS = NEAR_SOURCE_FITS                            # "shape", "total": the values near_source= accepts
ALBEDOS = (0.3, 0.5, 0.7, 0.9, 0.99, 0.999)       # reduced albedo alpha'
ETAS = (1.0, 1.3, 1.5)
GS = (0.0, 0.5, 0.8, 0.9)
# LOG2_SCALE[fit][g], WEIGHT[fit][g][eta][alpha'] (printed by tools/gen_near_source_fit.py)
LOG2_SCALE = {
    'shape': (-0.3333, 0.0, -0.6667, -1.3333),
    'total': (-2.3333, 0.0, -0.6667, -1.3333),
}
WEIGHT = {
    'shape': (
        ((0.0, 0.0, 0.03, 0.44, 0.74, 0.85),
         (0.0, 0.0, 0.38, 0.65, 0.8, 0.87),
         (0.0, 0.0, 0.44, 0.87, 0.69, 0.74)),
        ((1.0, 1.0, 1.0, 0.97, 0.99, 0.98),
         (0.87, 0.87, 1.0, 1.0, 0.92, 0.87),
         (0.19, 0.61, 0.96, 1.0, 0.92, 0.74)),
        ((1.0, 0.77, 0.71, 0.72, 0.75, 0.73),
         (0.19, 0.59, 0.81, 0.83, 0.73, 0.73),
         (0.0, 0.41, 0.8, 0.92, 0.78, 0.7)),
        ((0.45, 0.49, 0.59, 0.63, 0.61, 0.62),
         (0.0, 0.44, 0.73, 0.75, 0.69, 0.66),
         (0.0, 0.32, 0.77, 0.83, 0.75, 0.72)),
    ),
    'total': (
        ((0.63, 0.58, 0.52, 0.5, 0.51, 0.49),
         (0.64, 0.52, 0.41, 0.32, 0.34, 0.29),
         (0.61, 0.49, 0.37, 0.4, 0.16, 0.16)),
        ((1.0, 0.99, 0.92, 0.92, 0.97, 0.97),
         (0.71, 0.77, 0.92, 0.95, 0.9, 0.85),
         (0.56, 0.61, 0.88, 0.96, 0.91, 0.73)),
        ((0.56, 0.6, 0.65, 0.69, 0.74, 0.72),
         (0.14, 0.54, 0.75, 0.82, 0.73, 0.73),
         (0.0, 0.42, 0.72, 0.91, 0.76, 0.69)),
        ((0.24, 0.43, 0.54, 0.62, 0.61, 0.61),
         (0.0, 0.4, 0.71, 0.74, 0.69, 0.65),
         (0.0, 0.31, 0.71, 0.82, 0.74, 0.72)),
    ),
}
# ENERGY[g][eta][alpha']: the "total" fit's factor on the corrected multiple scattering (energy())
ENERGY = (
    ((1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
     (1.0, 1.0, 1.0, 1.0, 1.0088, 1.0),
     (1.0, 1.0, 1.0, 1.0766, 1.0, 1.0)),
    ((1.2631, 1.1739, 1.0898, 1.0333, 1.0155, 1.0136),
     (1.0466, 1.0615, 1.0964, 1.0818, 1.0351, 1.0234),
     (1.0, 1.0, 1.086, 1.1138, 1.0469, 1.0218)),
    ((1.5261, 1.32, 1.2116, 1.1283, 1.0893, 1.0794),
     (1.0692, 1.1541, 1.2057, 1.178, 1.09, 1.0779),
     (1.0, 1.0614, 1.1822, 1.2229, 1.1115, 1.0868)),
    ((1.5283, 1.3684, 1.2827, 1.212, 1.1509, 1.1458),
     (1.0796, 1.1866, 1.3333, 1.284, 1.1907, 1.1717),
     (1.0, 1.0813, 1.311, 1.3517, 1.2396, 1.2093)),
)

_X = -np.log10(1.0 - np.array(ALBEDOS))            # increasing


def _bracket(grid, value):
    """(index, fraction) of ``value`` in an increasing grid, clamped to its ends."""
    value = min(max(value, grid[0]), grid[-1])
    i = min(int(np.searchsorted(grid, value, side="right")) - 1, len(grid) - 2)
    return i, (value - grid[i]) / (grid[i + 1] - grid[i])


def params(alpha_prime, eta, g=0.0, fit="shape"):
    """(scale, weight) of the near-source correction for one channel."""
    if fit not in FITS:
        raise ValueError(f"near_source: expected one of {FITS}, got {fit!r}")
    return _params(float(alpha_prime), float(eta), float(g), fit)


def _node_interpolation(alpha_prime, eta, g):
    """[(weight, (ig, ie, ia))]: the grid nodes around (alpha', eta, g) and their multilinear weights
    (log10(1 - alpha'), eta, g; clamped to the grid's edges); with the g bracket (ig, fg)."""
    x = -math.log10(max(1.0 - min(alpha_prime, 1.0), 1.0 - ALBEDOS[-1]))
    ia, fa = _bracket(_X, x)
    ie, fe = _bracket(ETAS, eta)
    ig, fg = _bracket(GS, max(g, 0.0))
    nodes = []
    for dg, cg in ((0, 1.0 - fg), (1, fg)):
        for de, ce in ((0, 1.0 - fe), (1, fe)):
            for da, ca in ((0, 1.0 - fa), (1, fa)):
                c = cg * ce * ca
                if c:
                    nodes.append((c, (ig + dg, ie + de, ia + da)))
    return nodes, (ig, fg)


@functools.lru_cache(maxsize=4096)          # a LUT bake asks for the same channel at every refinement
def _params(alpha_prime, eta, g, fit):
    nodes, (ig, fg) = _node_interpolation(alpha_prime, eta, g)
    scales, weights = LOG2_SCALE[fit], WEIGHT[fit]
    ls = (1.0 - fg) * scales[ig] + fg * scales[ig + 1]
    wt = sum(c * weights[i][j][k] for c, (i, j, k) in nodes)
    return 2.0 ** ls, min(max(wt, 0.0), 1.0)


def energy(alpha_prime, eta, g=0.0, fit="shape"):
    """The factor on the multiple scattering of QD with the correction, for one channel: 1 for the
    "shape" fit (the albedo inversion sets the total); for "total" (physical input) the ratio of the
    Monte Carlo's multiple scattering to the corrected diffusion's, measured per grid node with that
    node's (scale, weight) (ENERGY) and interpolated as the weights are. It carries what no
    near-source correction can (one that only removes light): diffusion's total at g > 0, where the
    similarity relation sigma_s' = (1 - g) sigma_s leaves forward-scattering media 8-40 % too dark,
    and its overestimate at low albedo."""
    if fit not in FITS:
        raise ValueError(f"near_source: expected one of {FITS}, got {fit!r}")
    if fit != "total":
        return 1.0
    return _energy(float(alpha_prime), float(eta), float(g))


@functools.lru_cache(maxsize=4096)
def _energy(alpha_prime, eta, g):
    nodes, _ = _node_interpolation(alpha_prime, eta, g)
    return float(sum(c * ENERGY[i][j][k] for c, (i, j, k) in nodes))


def _isotropic(fit):
    def at(alpha_prime, eta):
        return params(alpha_prime, eta, 0.0, fit)
    return at


# params at g = 0 per fit (hashable, one object each: the inversion caches curves by them);
# artist input has no anisotropy
ISOTROPIC = {fit: _isotropic(fit) for fit in FITS}
