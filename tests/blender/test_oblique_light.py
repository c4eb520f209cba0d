"""Oblique Light through the real Cycles bakes: the incidence bake gives the sun's cosine, and the
single-scattering component grows as the Monte Carlo-checked factor says (tests/test_oblique.py)."""
import math

import numpy as np

from .helpers import add_camera, add_slab, add_sun, attribute, core, empty_scene, module, positions, swiss


def lit_slab(degrees, oblique):
    empty_scene()
    add_camera((0.0, 0.0, 1.0), ortho=True)
    add_sun(rotation=(math.radians(degrees), 0.0, 0.0))
    slab = add_slab(0.3, 24)
    material = swiss(slab, "QD", single_weight=1.0)
    module("api").configure(material, {"oblique_light": oblique})
    report = module("prepass").bake_prepass(objects=[slab], samples=4, write_cache_files=False)
    centre = np.linalg.norm(positions(slab)[:, :2], axis=1) < 0.05        # away from the edges
    return slab, material, report["objects"]["Slab"], centre


def test_the_incidence_bake_measures_the_suns_cosine_and_raises_single_scattering(swiss_sss):
    """A sun 60 degrees from the normal: B / 2T of the two bakes is cos 60 = 0.5 (Cycles' Toon
    diffuse of size 1 weighs the hemisphere without the cosine, on every Blender version); the
    single-scattering and the diffusion components are the normal-incidence gather times their
    tables' factors at 0.5 (the layer is artist input: divided by their averages over directions)."""
    oblique = core("_physics").oblique
    results = {}
    for on in (False, True):
        slab, material, info, centre = lit_slab(60.0, on)
        results[on] = {c: attribute(slab, c)[centre].mean(axis=0) for c in ("sss1_front", "sss1_single")}
        if on:
            np.testing.assert_allclose(info["incidence_mean"], 0.5, atol=0.01)
            assert set(info["oblique_factor"]) == {"sss1", "sss1_single"}
        else:
            assert "incidence_mean" not in info
    settings = module("api").read_settings(material)
    medium = module("prepass").table_media(settings, module("tables").material_luts(material, settings))
    eta = medium["sss1"][2]
    g = np.broadcast_to(medium["sss1_single"][3], (3,))
    single = np.array([oblique.factors("single", [0.5], eta, g=g[c], diffuse=True)[0, 0] for c in range(3)])
    sa, ssp = np.asarray(medium["sss1"][0]), np.asarray(medium["sss1"][1])
    diffusion = np.array([oblique.factors("multiple", [0.5], eta, alpha_prime=[ssp[c] / (sa[c] + ssp[c])],
                                          diffuse=True)[0, 0] for c in range(3)])
    np.testing.assert_allclose(results[True]["sss1_single"] / results[False]["sss1_single"], single, rtol=0.02)
    np.testing.assert_allclose(results[True]["sss1_front"] / results[False]["sss1_front"], diffusion, rtol=0.02)
    assert np.all(single > 1.0)                          # oblique light: more single scattering
