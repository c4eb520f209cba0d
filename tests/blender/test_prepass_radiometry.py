"""Prepass radiometry: a large slab under a normal sun gives E·R_tot/π per unit weight (docs/prepass.md),
for every model; a half-shadowed slab follows the half-plane edge response of profiles.rd."""
import math

import bpy
import numpy as np
import pytest

from .test_material_setup import module

SUN = 3.0          # W/m², normal incidence: E = SUN, bake B = E/π
MFP = 0.005        # mean free path (m) of the test layer: the 0.3 m slab is 60 mean free paths wide
ALBEDO = (0.3, 0.5, 0.7)


def empty_scene(world=False):
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    scene.world = None if not world else scene.world
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    scene.render.resolution_x = scene.render.resolution_y = 32
    return scene


def add_camera(location=(0.0, 0.0, 1.0), rotation=(0.0, 0.0, 0.0), ortho=False):
    bpy.ops.object.camera_add(location=location, rotation=rotation)
    camera = bpy.context.active_object
    if ortho:
        camera.data.type = 'ORTHO'
    bpy.context.scene.camera = camera
    return camera


def add_sun(strength=SUN, rotation=(0.0, 0.0, 0.0)):
    bpy.ops.object.light_add(type='SUN', rotation=rotation)
    sun = bpy.context.active_object
    sun.data.energy = strength
    sun.data.angle = 0.0
    return sun


def add_slab(size, cuts, name="Slab", location=(0.0, 0.0, 0.0)):
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=cuts, y_subdivisions=cuts, size=size, location=location)
    slab = bpy.context.active_object
    slab.name = name
    return slab


def swiss(obj, model="DIPOLE", albedo=ALBEDO, mfp=MFP, **layer1):
    api = module("api")
    sss1 = {"model": model, "scatter_color": albedo, "scatter_radius": (1.0, 1.0, 1.0), "radius_scale": mfp,
            "weight": 1.0, "back_weight": 0.0, "single_weight": 0.0}
    sss1.update(layer1)
    material = api.setup_material(obj, settings={"sss1": sss1, "specular1": {"weight": 0.0}}, allow_shared=True)
    api.bake_profiles(material)
    return material


def attribute(obj, name):
    data = obj.data.color_attributes[name].data
    values = np.empty(len(data) * 4, np.float32)
    data.foreach_get("color", values)
    return values.reshape(-1, 4)[:, :3]


def positions(obj):
    co = np.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def rd_total(material, layer="sss1"):
    api = module("api")
    import importlib
    profiles = importlib.import_module(api.__name__.rsplit(".", 2)[0] + ".profiles")
    model, sigma_a, sigma_s_prime, eta, near = api.layer_profile(api.read_settings(material), layer)
    assert not near                      # these tests use no single scattering: no near-source correction
    return np.asarray(profiles.rd_total(model, sigma_a, sigma_s_prime, eta), float), profiles, \
        (model, sigma_a, sigma_s_prime, eta)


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
        assert slab["swiss_sss_prepass_hash"] == module("state").prepass_hash(module("api").read_settings(material))
    for a, b in (("BETTER_DIPOLE", "DIPOLE"), ("QD", "DIPOLE")):
        assert not np.allclose(totals[a], totals[b], rtol=0.02)            # the check means something
        np.testing.assert_allclose(values[a] / values[b], totals[a] / totals[b], rtol=0.02)


def test_shadow_edge_follows_the_half_plane_response(swiss_sss):
    prepass, pm = module("prepass"), module("prepass_math")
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
