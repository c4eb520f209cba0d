"""Measured scattering coefficients (Jensen, Marschner, Levoy & Hanrahan 2001, Figure 5 table).

Reduced scattering sigma_s' and absorption sigma_a in 1/mm for R, G, B, as transcribed in pbrt-v3
(src/core/medium.cpp, SubsurfaceParameterTable); eta = 1.3 except marble, which Jensen et al. list
at eta = 1.5 (PHYSICS.md §10). These are reduced coefficients: use them with g = 0.
"""

SOURCE = "Jensen et al. 2001, A Practical Model for Subsurface Light Transport, SIGGRAPH (Figure 5)"


def _m(sigma_s_prime, sigma_a, eta=1.3):
    return {"sigma_s_prime": sigma_s_prime, "sigma_a": sigma_a, "eta": eta, "g": 0.0, "unit": "mm",
            "source": SOURCE}


MEASURED = {
    "apple": _m((2.29, 2.39, 1.97), (0.0030, 0.0034, 0.046)),
    "chicken1": _m((0.15, 0.21, 0.38), (0.015, 0.077, 0.19)),
    "chicken2": _m((0.19, 0.25, 0.32), (0.018, 0.088, 0.20)),
    "cream": _m((7.38, 5.47, 3.15), (0.0002, 0.0028, 0.0163)),
    "ketchup": _m((0.18, 0.07, 0.03), (0.061, 0.97, 1.45)),
    "marble": _m((2.19, 2.62, 3.00), (0.0021, 0.0041, 0.0071), eta=1.5),
    "potato": _m((0.68, 0.70, 0.55), (0.0024, 0.0090, 0.12)),
    "skimmilk": _m((0.70, 1.22, 1.90), (0.0014, 0.0025, 0.0142)),
    "skin1": _m((0.74, 0.88, 1.01), (0.032, 0.17, 0.48)),
    "skin2": _m((1.09, 1.59, 1.79), (0.013, 0.070, 0.145)),
    "wholemilk": _m((2.55, 3.21, 3.77), (0.0011, 0.0024, 0.014)),
}
