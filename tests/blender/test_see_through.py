"""See-Through (issue 15): what is behind an optically thin part shows through it, dimmed as the
light that crosses the medium without scattering is: (1 - F)^2 exp(-sigma_t d / cos theta_t); and a
thin part's own light leaves it as light emitted through its depth does (its exit shape).

A closed 2 mm slab of a physical medium (sigma_t d = 0.4 / 0.8 / 1.6 in R / G / B) in front of an
emitting backdrop, an orthographic camera; the prepass runs for real (it measures the thickness at
the vertices and writes the transmittance), the frame is rendered with the backdrop on and off
(the SSS results kept: plain renders off), and the difference is the light that came through:
compared with Beer-Lambert and Fresnel's closed forms. Without See-Through, on a thick part and on
an open mesh nothing comes through, and the SSS passes of the part are its own.
"""
import math
import os

import bpy
import numpy as np
import pytest

from tests.reference.metrics import trapezoid

from .helpers import add_camera, empty_scene, module, render_layers, render_tiny

OpenEXR = pytest.importorskip("OpenEXR")

THICKNESS = 0.002                           # m
SIGMA_A = (20.0, 40.0, 80.0)                # 1/m
SIGMA_S_PRIME = (180.0, 360.0, 720.0)       # g = 0: sigma_t = 200 / 400 / 800 per m, sigma_t d = 0.4 / 0.8 / 1.6
SIGMA_T = np.add(SIGMA_A, SIGMA_S_PRIME)


def _emitter(strength, z=-0.3):
    bpy.ops.mesh.primitive_plane_add(size=4.0, location=(0.0, 0.0, z))
    plane = bpy.context.active_object
    plane.name = "Backdrop"
    material = bpy.data.materials.new("Backdrop")
    material.use_nodes = True
    tree = material.node_tree
    emission = tree.nodes.new("ShaderNodeEmission")
    emission.inputs["Strength"].default_value = strength
    output = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    for link in list(output.inputs["Surface"].links):
        tree.links.remove(link)
    tree.links.new(emission.outputs[0], output.inputs["Surface"])
    plane.data.materials.append(material)
    return emission


def _part(size_z, see_through, ior, angle, closed=True):
    # a 0.2 m square grid (10 mm cells), closed into a slab by a Solidify modifier made real
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=20, y_subdivisions=20, size=0.2)
    part = bpy.context.active_object
    if closed:
        solidify = part.modifiers.new("Solidify", 'SOLIDIFY')
        solidify.thickness, solidify.offset = size_z, 0.0
        bpy.ops.object.modifier_apply(modifier=solidify.name)
    part.rotation_euler = (math.radians(angle), 0.0, 0.0)
    settings = {"ior": ior, "see_through": see_through, "oblique_light": False, "specular1": {"weight": 0.0},
                "sss1": {"input_mode": "PHYSICAL", "model": "QD", "sigma_a": SIGMA_A, "sigma_s_prime": SIGMA_S_PRIME,
                         "weight": 1.0, "back_weight": 1.0}}
    material = module("api").setup_material(part, settings=settings, allow_shared=True)
    module("api").bake_profiles(material)
    return part, material


def _scene(see_through=True, ior=1.0, angle=0.0, size_z=THICKNESS, closed=True):
    scene = empty_scene()
    add_camera(location=(0.0, 0.0, 1.0), ortho=True).data.ortho_scale = 0.05
    backdrop = _emitter(1.0)
    part, material = _part(size_z, see_through, ior, angle, closed)
    bpy.ops.object.light_add(type='SUN', rotation=(math.radians(20.0), 0.0, 0.0))
    bpy.context.active_object.data.energy = 2.0
    module("api").bake_prepass(samples=4, write_cache_files=False)
    scene.swiss_sss.plain_renders = 'OFF'       # the results stay those of the prepass above
    return scene, backdrop, part, material


def _values(part, name):
    data = part.data.color_attributes[name].data
    values = np.empty(len(data) * 4, np.float32)
    data.foreach_get("color", values)
    return values.reshape(-1, 4)[:, :3]


def _middle(part, front=False):
    """The vertices of the slab's middle (away from its rims), of its lit face only with ``front``."""
    co = np.empty(len(part.data.vertices) * 3)
    part.data.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    return (np.abs(co[:, 0]) < 0.05) & (np.abs(co[:, 1]) < 0.05) & ((co[:, 2] > 0.0) if front else True)


def _through(scene, backdrop):
    """The centre's light with the backdrop on less with it off: what came through the part."""
    backdrop.inputs["Strength"].default_value = 1.0
    lit = render_tiny(scene, samples=2, size=16)[8, 8, :3]
    backdrop.inputs["Strength"].default_value = 0.0
    dark = render_tiny(scene, samples=2, size=16)[8, 8, :3]
    return lit - dark, lit, dark


@pytest.mark.parametrize("angle", [0.0, 50.0])
def test_a_thin_part_lets_the_unscattered_light_through(swiss_sss, angle):
    scene, backdrop, part, _material = _scene(angle=angle)
    # the vertices of the flat faces have their far side 2 mm away: exp(-sigma_t d) at normal incidence
    values = _values(part, "sss_transmittance")[_middle(part)]
    np.testing.assert_allclose(values, np.tile(np.exp(-SIGMA_T * THICKNESS), (len(values), 1)), rtol=2e-3)
    through, lit, dark = _through(scene, backdrop)
    expected = np.exp(-SIGMA_T * THICKNESS / math.cos(math.radians(angle)))     # eta = 1: no refraction, no Fresnel
    np.testing.assert_allclose(through, expected, rtol=3e-3)
    assert np.all(dark > 0.0)          # the part's own scattering is still there
    assert np.all(np.isfinite(lit))


def test_the_interfaces_reflect_their_fresnel_share(swiss_sss):
    scene, backdrop, _part_obj, _material = _scene(ior=1.4)
    f0 = ((1.4 - 1.0) / (1.4 + 1.0)) ** 2
    through, _lit, _dark = _through(scene, backdrop)
    np.testing.assert_allclose(through, (1.0 - f0) ** 2 * np.exp(-SIGMA_T * THICKNESS), rtol=3e-3)


def test_nothing_comes_through_without_it_a_thick_part_or_an_open_mesh(swiss_sss):
    for case in ({"see_through": False}, {"size_z": 0.2}, {"closed": False}):
        scene, backdrop, part, _material = _scene(**case)
        through, _lit, _dark = _through(scene, backdrop)
        np.testing.assert_allclose(through, 0.0, atol=1e-6, err_msg=str(case))
        if case.get("see_through", True):
            # written, and 0 everywhere: the transparency's weight is exactly 0 (no cost in the render)
            assert np.all(_values(part, "sss_transmittance") == 0.0), case


def _e3(x):
    """The exponential integral E3 by its defining integral, E3(x) = int_0^1 exp(-x/mu) mu dmu
    (trapezoid on 200,001 points: an independent check of the Gauss-Legendre in prepass_math)."""
    mu = np.linspace(1e-9, 1.0, 200001)[:, None]
    return trapezoid(np.exp(-np.asarray(x)[None, :] / mu) * mu, mu[:, 0], axis=0)


def test_the_part_s_passes_are_its_own_and_the_beauty_adds_up(swiss_sss, tmp_path):
    """The far side seen from inside writes no SSS AOV (the part's sss1 passes equal its
    attributes x weights, as without See-Through), and Combined = Emission there (no other light)."""
    scene, backdrop, part, material = _scene()
    module("api").setup_passes(scene)
    channels = render_layers(scene, os.path.join(str(tmp_path), "passes.exr"))

    def centre(name):
        return np.array([channels["ViewLayer.{}.{}".format(name, c)][8, 8] for c in "RGB"])

    # the lit face's values (all alike in its middle: a uniform sun) x the thin part's exit shape
    # at the normal view, (1 - T0)(1 + E): its light emitted through the depth of a slab of optical
    # thickness 0.4 / 0.8 / 1.6 leaves limb-brightened, 0.66 / 0.78 / 0.88 of the Lambertian face-on
    middle = _middle(part, True)
    t0, norm = (np.median(_values(part, name)[middle], axis=0) for name in ("sss_transmittance", "sss_thin_exit"))
    tau = SIGMA_T * THICKNESS
    np.testing.assert_allclose((1.0 - t0) * (1.0 + norm), -np.expm1(-tau) / (1.0 - 2.0 * _e3(tau)), rtol=1e-3)
    np.testing.assert_allclose(centre("sss1_front"),
                               np.median(_values(part, "sss1_front")[middle], axis=0) * (1.0 - t0) * (1.0 + norm),
                               rtol=0.02)
    np.testing.assert_allclose(centre("sss_combined"), centre("sss1_front") + centre("sss1_back"), rtol=1e-5)
    through = np.exp(-SIGMA_T * THICKNESS)
    np.testing.assert_allclose(centre("Combined"), centre("sss_combined") + through, rtol=5e-3)
    for name, pixels in channels.items():
        assert np.all(np.isfinite(pixels)), name
