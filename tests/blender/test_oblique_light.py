"""Oblique Light through the real Cycles bakes: the incidence bake gives the sun's cosine, and the
single-scattering component grows as the Monte Carlo-checked factor says (tests/test_oblique.py);
through a real render: single scattering leaves with its exit shape."""
import math

import bpy
import pytest
import numpy as np

from .helpers import (add_camera, add_slab, add_sun, attribute, core, empty_scene, module, positions, render_tiny,
                      swiss, write_sss_attributes)


def lit_slab(degrees, oblique, refined=False):
    empty_scene()
    add_camera((0.0, 0.0, 1.0), ortho=True)
    add_sun(rotation=(math.radians(degrees), 0.0, 0.0))
    slab = add_slab(0.3, 24)
    material = swiss(slab, "QD", single_weight=1.0)
    module("api").configure(material, {"oblique_light": oblique})
    if refined:        # samples finer than the mesh: its edges halved (prepass_samples.sample)
        module("api").configure(material, {"illumination_source": "MANUAL", "illumination_density": 2.0})
    report = module("prepass").bake_prepass(objects=[slab], samples=4, write_cache_files=False)
    centre = np.linalg.norm(positions(slab)[:, :2], axis=1) < 0.05        # away from the edges
    return slab, material, report["objects"]["Slab"], centre


@pytest.mark.parametrize("refined", [False, True])
def test_the_incidence_bake_measures_the_suns_cosine_and_raises_single_scattering(swiss_sss, refined):
    """A sun 60 degrees from the normal: B / 2T of the two bakes is cos 60 = 0.5 (Cycles' Toon
    diffuse of size 1 weighs the hemisphere without the cosine, on every Blender version); the
    single-scattering and the diffusion components are the normal-incidence gather times their
    tables' factors at 0.5 (the layer is artist input: divided by their averages over directions).
    Samples that refine the mesh: the incidence bake reads the mesh itself, carried to them."""
    oblique = core("_physics").oblique
    results = {}
    for on in (False, True):
        slab, material, info, centre = lit_slab(60.0, on, refined)
        results[on] = {c: attribute(slab, c)[centre].mean(axis=0) for c in ("sss1_front", "sss1_single")}
        if on:
            np.testing.assert_allclose(info["incidence_mean"], 0.5, atol=0.01)
            assert (info["refinements"] > 0) == refined
            assert info["incidence_bake"] == ("evaluated mesh" if refined else "samples")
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


def _seen_with_an_exit_shape(layer, component, value):
    """{(Oblique Light on, view degrees): mean pixel} of a plane whose ``component`` attribute is
    ``value`` (the other SSS weights 0, no diffuse or specular), seen by an orthographic camera
    head-on (mu = 1) and from 60 degrees (mu = 0.5); and the last material's settings."""
    seen = {}
    for on in (False, True):
        for degrees in (0.0, 60.0):
            scene = empty_scene()
            bpy.ops.mesh.primitive_plane_add(size=4.0)
            plane = bpy.context.active_object
            material = module("api").setup_material(plane, settings={
                "sss1": layer, "diffuse_weight": 0.0, "specular1": {"weight": 0.0}, "specular2": {"weight": 0.0},
                "oblique_light": on})
            write_sss_attributes(plane, {component: tuple(value)})
            tilt = math.radians(degrees)
            camera = add_camera((0.0, -3.0 * math.sin(tilt), 3.0 * math.cos(tilt)), (tilt, 0.0, 0.0), ortho=True)
            camera.data.ortho_scale = 0.5
            pixels = render_tiny(scene, samples=1, size=8)
            seen[on, degrees] = pixels[..., :3].reshape(-1, 3).mean(axis=0)
    return seen, module("api").read_settings(material)


def _assert_the_shape(seen, value, coefficients):
    for degrees, mu in ((0.0, 1.0), (60.0, 0.5)):
        shape = sum(c * mu ** k for k, c in enumerate(coefficients))
        np.testing.assert_allclose(seen[True, degrees], value * shape, rtol=2e-3)
        np.testing.assert_allclose(seen[False, degrees], value, rtol=2e-3)


def test_single_scattering_leaves_with_its_exit_shape(swiss_sss):
    """The node group multiplies the single-scattering result by its exit shape at the view cosine
    (profiles.oblique.exit_shape, a quartic, node_values.exit_coefficients): a plane of known
    single-scattering attributes seen head-on (mu = 1) and from 60 degrees (mu = 0.5) renders
    value x shape(mu) with Oblique Light on (grazing exits brighter), the value itself with it off."""
    value = np.array([0.1, 0.3, 0.2])
    seen, settings = _seen_with_an_exit_shape({"weight": 0.0, "back_weight": 0.0, "single_weight": 1.0},
                                              "sss1_single", value)
    _assert_the_shape(seen, value, module("node_values").exit_coefficients(settings))
    assert np.all(seen[True, 60.0] > seen[True, 0.0])


def test_multiple_scattering_leaves_with_its_layers_exit_shape(swiss_sss):
    """The same for a diffusion component: sss1_front × the layer's multiple-scattering exit shape
    (profiles.oblique.multiple_exit_shape at the layer's reduced albedo, node_values.
    layer_exit_coefficients) at the view cosine with Oblique Light on, the value itself with it off;
    a high-albedo layer is limb-darkened (head-on brighter than at 60 degrees)."""
    value = np.array([0.3, 0.2, 0.1])
    seen, settings = _seen_with_an_exit_shape({"weight": 1.0, "back_weight": 0.0, "single_weight": 0.0,
                                               "scatter_color": (0.95, 0.9, 0.8)}, "sss1_front", value)
    coefficients = module("node_values").layer_exit_coefficients(settings, "sss1")
    _assert_the_shape(seen, value, coefficients)
    assert not np.allclose(coefficients[1:], 0.0)
    assert seen[True, 0.0][0] > seen[True, 60.0][0]
