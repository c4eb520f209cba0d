"""Prepass radiometry: a large slab under a normal sun gives E·R_tot/π per unit weight (docs/prepass.md),
for every model; a half-shadowed slab follows the half-plane edge response of profiles.rd."""
import math

import bpy
import numpy as np
import pytest
from .helpers import (MFP, SUN, add_camera, add_slab, add_sun, attribute, core, empty_scene, module, positions,
                      rd_total, swiss)


@pytest.fixture
def slab_scene(swiss_sss):
    scene = empty_scene()
    add_camera()
    add_sun()
    slab = add_slab(0.3, 31)         # 9.7 mm = 1.9 mean free paths; a 32 px camera needs no finer
    return scene, slab


SIGMA_A = (2.0, 10.0, 40.0)             # physical input (1/m): the same medium for every model,
SIGMA_S_PRIME = (198.0, 190.0, 160.0)   # so the models' totals differ


def test_uniform_slab_gives_the_documented_formula_for_every_model(slab_scene):
    prepass = module("prepass")
    scene, slab = slab_scene
    centre = np.argmin(np.linalg.norm(positions(slab), axis=1))
    values, totals = {}, {}
    for model in ("DIPOLE", "BETTER_DIPOLE", "QD"):
        material = swiss(slab, model, input_mode="PHYSICAL", sigma_a=SIGMA_A, sigma_s_prime=SIGMA_S_PRIME)
        report = prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False)
        total, _profiles, _coefficients = rd_total(material)
        expected = SUN / math.pi * total
        got = attribute(slab, "sss1_front")[centre]
        values[model], totals[model] = got, total
        print("radiometry", model, "got", got, "expected", expected, "error", got / expected - 1.0,
              report["objects"]["Slab"]["samples"], "samples")
        np.testing.assert_allclose(got, expected, rtol=0.02)
        assert slab["swiss_sss_prepass_hash"] == core("state").prepass_hash(module("api").read_settings(material))
    for a, b in (("BETTER_DIPOLE", "DIPOLE"), ("QD", "DIPOLE")):
        assert not np.allclose(totals[a], totals[b], rtol=0.02)            # the check means something
        np.testing.assert_allclose(values[a] / values[b], totals[a] / totals[b], rtol=0.02)


def test_shadow_edge_follows_the_half_plane_response(swiss_sss):
    prepass, pm = module("prepass"), core("prepass_math")
    empty_scene()
    add_camera()
    add_sun()
    slab = add_slab(0.3, 31)
    bpy.context.scene.render.resolution_x = bpy.context.scene.render.resolution_y = 256
    # A 256 px camera makes the prepass refine the 32 x 32 grid twice (samples every h = 0.3 / 124 m,
    # one at x = 0): a black occluder high above x < h / 2 casts a sharp edge (sun angle 0) half-way
    # between samples.
    edge = 0.5 * 0.3 / 124
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(edge - 0.5, 0.0, 0.2))
    occluder = bpy.context.active_object
    black = bpy.data.materials.new("Black")
    black.diffuse_color = (0, 0, 0, 1)
    module("compat").ensure_node_tree(black)
    bsdf = next(n for n in black.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    bsdf.inputs["Base Color"].default_value = (0, 0, 0, 1)
    occluder.data.materials.append(black)
    material = swiss(slab, "DIPOLE", albedo=(0.8, 0.8, 0.8))
    report = prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False)
    assert report["objects"]["Slab"]["refinements"] == 2
    co = positions(slab)
    row = np.abs(np.abs(co[:, 1]) - np.abs(co[:, 1]).min()) < 1e-6          # the row nearest y = 0
    x, values = co[row, 0], attribute(slab, "sss1_front")[row]
    order = np.argsort(x)
    x, values = x[order], values[order]
    _total, profiles, (model, sigma_a, sigma_s_prime, eta) = rd_total(material)
    rd = lambda r: profiles.rd(model, r, sigma_a, sigma_s_prime, eta)
    near = np.abs(x - edge) < 4 * MFP
    expected = SUN / math.pi * pm.edge_response(rd, 40 * MFP, x[near] - edge)
    plateau = SUN / math.pi * np.asarray(profiles.rd_total(model, sigma_a, sigma_s_prime, eta))
    error = np.max(np.abs(values[near] - expected) / plateau, axis=0)
    print("shadow edge max error / plateau", error, "at", len(expected), "points")
    assert np.all(error < 0.05)
    assert np.all(values[near][x[near] < edge - MFP].max(axis=0) > 0.01 * plateau)   # light bleeds into the shadow


def test_world_light_and_every_lamp_type_reach_the_prepass(swiss_sss):
    """A uniform world of radiance L above an open slab gives B = E/π = L, so V = L·R_tot; point,
    spot and area lamps add finite, positive light."""
    prepass, compat = module("prepass"), module("compat")
    scene = empty_scene(world=True)
    world = scene.world or bpy.data.worlds.new("World")
    scene.world = world
    compat.ensure_node_tree(world)                     # use_nodes on 4.5, always nodes on 5.x
    background = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    radiance = 0.5
    background.inputs["Color"].default_value = (radiance, radiance, radiance, 1.0)
    background.inputs["Strength"].default_value = 1.0
    add_camera()
    slab = add_slab(0.3, 31)
    material = swiss(slab, "DIPOLE", input_mode="PHYSICAL", sigma_a=SIGMA_A, sigma_s_prime=SIGMA_S_PRIME)
    prepass.bake_prepass(objects=[slab], samples=64, write_cache_files=False)
    centre = np.argmin(np.linalg.norm(positions(slab), axis=1))
    total, _profiles, _coefficients = rd_total(material)
    got = attribute(slab, "sss1_front")[centre]
    print("world light", got, "expected", radiance * total, "error", got / (radiance * total) - 1)
    np.testing.assert_allclose(got, radiance * total, rtol=0.03)
    background.inputs["Strength"].default_value = 0.0
    for kind, location in (('POINT', (0.05, 0, 0.1)), ('SPOT', (-0.05, 0, 0.1)), ('AREA', (0, 0.05, 0.1))):
        bpy.ops.object.light_add(type=kind, location=location)
        bpy.context.active_object.data.energy = 1.0
    prepass.bake_prepass(objects=[slab], samples=4, write_cache_files=False)
    values = attribute(slab, "sss1_front")
    assert np.all(np.isfinite(values)) and np.all(values[centre] > 0)
