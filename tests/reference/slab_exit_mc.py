"""Monte Carlo of the angles at which a slab's multiply scattered light leaves it (bpy-free).

A pencil beam at normal incidence enters a slab of optical thickness tau (sigma_t = 1), index
matched (eta = 1), isotropic scattering of single-scattering albedo ``albedo`` (weights, no
roulette below 1e-4 of the weight: cut); every photon that has scattered at least twice is tallied
when it leaves, by the cosine of its direction to the face it crosses, reflected (the lit face) or
transmitted (the far face). An independent check of core.prepass_math's thin exit (uniform
emission through the depth; tests/test_prepass_math.py) and of what the transmitted light does
(docs/accuracy.md §4.2): the radiance per bin is the tally over mu dmu.
"""
import math

import numpy as np

from profiles._jit import njit


@njit
def _run(albedo, tau, n, seed, bins):
    np.random.seed(seed)
    reflected = np.zeros(bins)
    transmitted = np.zeros(bins)
    for _ in range(n):
        z, uz, w, order = 0.0, 1.0, 1.0, 0
        while True:
            z2 = z - math.log(1.0 - np.random.random()) * uz
            if z2 < 0.0 or z2 > tau:
                if order >= 2:
                    k = min(int(abs(uz) * bins), bins - 1)
                    if z2 < 0.0:
                        reflected[k] += w
                    else:
                        transmitted[k] += w
                break
            z = z2
            w *= albedo
            if w < 1e-4:
                break
            order += 1
            uz = 2.0 * np.random.random() - 1.0
    return reflected, transmitted


def exit_radiance(albedo, tau, n_photons=1_000_000, seed=1, bins=10):
    """(mu edges (bins + 1,), reflected, transmitted): each the radiance per bin of mu over its
    Lambertian equivalent (cosine-weighted mean 1 over the bins), orders >= 2."""
    reflected, transmitted = _run(float(albedo), float(tau), int(n_photons), int(seed), int(bins))
    edges = np.linspace(0.0, 1.0, bins + 1)
    weight = 0.5 * (edges[1:] ** 2 - edges[:-1] ** 2)          # the bins' integral of mu dmu

    def shape(tally):
        radiance = tally / weight
        return radiance / (2.0 * np.sum(radiance * weight))
    return edges, shape(reflected), shape(transmitted)
