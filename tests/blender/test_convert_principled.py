"""Convert from Principled BSDF (issue 13 item 4): values, Cycles' radius conventions, textures, look.

The radius conventions are Cycles' (docs/comparison.md §2): Random Walk reads Radius × Scale as the
mean free path on 5.3 and as 4π × it before; Christensen–Burley as 4π × d with d = ℓ / s(A). A
converted material must give back those mean free paths, keep the original untouched, wire the
Principled's textures, and on geometry many mean free paths thick render like the Principled
(Burley: the same diffusion physics, within the noise; Random Walk: within the measured 10 % gap
between a random walk and diffusion on a curved surface, docs/prepass.md / issue 15).
"""
import math
import os

import bpy
import numpy as np
import pytest

from .helpers import core, empty_scene, module, snapshot


def principled(name="Skin", method='RANDOM_WALK', base=(0.8, 0.45, 0.35), radius=(1.0, 0.35, 0.2), scale=0.005,
               roughness=0.45, ior=1.4, level=0.5, coat=0.0, anisotropy=0.0):
    material = bpy.data.materials.new(name)
    module("compat").ensure_node_tree(material)
    node = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    node.subsurface_method = method
    inputs = {s.name: s for s in node.inputs}        # by name, also the inputs the method hides
    inputs["Base Color"].default_value = tuple(base) + (1.0,)
    inputs["Subsurface Weight"].default_value = 1.0
    inputs["Subsurface Radius"].default_value = radius
    inputs["Subsurface Scale"].default_value = scale
    inputs["Subsurface Anisotropy"].default_value = anisotropy
    inputs["Roughness"].default_value = roughness
    inputs["IOR"].default_value = ior
    inputs["Specular IOR Level"].default_value = level
    inputs["Coat Weight"].default_value = coat
    inputs["Coat Roughness"].default_value = 0.1
    inputs["Coat IOR"].default_value = 1.6
    return material, node


def sphere(material):
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.1, segments=48, ring_count=24)
    obj = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    obj.data.materials.append(material)
    return obj


def mfp(settings):
    layer = settings["sss1"]
    return np.array(layer["scatter_radius"]) * layer["radius_scale"]


@pytest.mark.parametrize("method", ['RANDOM_WALK', 'BURLEY'])
def test_the_principled_values_become_the_layer_and_speculars(swiss_sss, method):
    api, compat, nodes = module("api"), module("compat"), module("nodes")
    preview_fit = __import__(api.__name__.rsplit(".", 2)[0] + ".profiles.preview_fit", fromlist=["x"])
    empty_scene()
    material, node = principled(method=method, level=0.35, coat=0.4, anisotropy=0.3)
    obj = sphere(material)
    before = snapshot(material)
    new, notes = api.convert_principled(obj)
    assert snapshot(material)[:3] == before[:3] and material.use_fake_user   # the original: untouched, kept
    assert obj.material_slots[0].material == new and new.name == "Skin S(wi)SS" and new != material
    assert api.is_swiss_material(new)
    settings = api.read_settings(new)
    length = np.array((1.0, 0.35, 0.2)) * 0.005
    base = np.array((0.8, 0.45, 0.35))
    if method == 'RANDOM_WALK':
        wanted = length / compat.RANDOM_WALK_RADIUS_PER_MFP
        colour = preview_fit.rendered_reflectance(base, 1.4, preview_fit.CYCLES_RW_REFLECTANCE[compat.RANDOM_WALK_TABLE])
    else:
        wanted = length / (4 * math.pi) * (1.9 - base + 3.5 * (base - 0.8) ** 2)
        colour = base
    assert np.allclose(mfp(settings), wanted, rtol=1e-5)
    assert np.allclose(settings["sss1"]["scatter_color"], colour, atol=1e-5)
    assert settings["sss1"]["weight"] == settings["sss1"]["back_weight"] == 1.0 and settings["diffuse_weight"] == 0.0
    # the coat is the top specular; the base specular below it, weight 2 × Specular IOR Level
    coat, base_specular = settings["specular1"], settings["specular2"]
    assert coat["weight"] == pytest.approx(0.4) and coat["ior"] == pytest.approx(1.6)
    assert nodes.glossiness_to_roughness(coat["glossiness"]) == pytest.approx(0.1, abs=1e-5)
    assert base_specular["weight"] == pytest.approx(0.7) and base_specular["ior"] == pytest.approx(1.4)
    assert nodes.glossiness_to_roughness(base_specular["glossiness"]) == pytest.approx(0.45, abs=1e-5)
    assert settings["ior"] == pytest.approx(1.4)
    enabled = next(s for s in node.inputs if s.name == "Subsurface Anisotropy").enabled
    assert any("Anisotropy 0.3" in n for n in notes) == enabled      # reported where the method uses it


def _render(scene, path, seed=1, samples=16):
    scene.cycles.samples, scene.cycles.seed = samples, seed
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    channels = core("exr").read_channels(path)
    names = {name.rpartition(".")[2]: name for name in channels}
    return np.stack([channels[names[c]] for c in "RGBA"], axis=-1).astype(np.float64)


def _scene():
    scene = empty_scene(world=True)
    scene.render.resolution_x = scene.render.resolution_y = 32
    scene.render.film_transparent = True
    scene.cycles.use_adaptive_sampling = False
    module("compat").set_single_exr(scene.render.image_settings)
    bpy.ops.object.camera_add(location=(0.0, -0.45, 0.0), rotation=(math.pi / 2, 0.0, 0.0))
    scene.camera = bpy.context.active_object
    bpy.ops.object.light_add(type='AREA', location=(0.3, -0.3, 0.3))
    light = bpy.context.active_object
    light.data.energy, light.data.size = 8.0, 0.3
    light.rotation_euler = (0.9, 0.0, 0.8)
    return scene


def test_textures_feed_the_scatter_map_glossiness_and_normal(swiss_sss, tmp_path):
    api = module("api")
    scene = _scene()
    material, node = principled(method='BURLEY', roughness=0.3)
    tree = material.node_tree
    checker = tree.nodes.new("ShaderNodeTexChecker")
    tree.links.new(checker.outputs["Color"], node.inputs["Base Color"])
    value = tree.nodes.new("ShaderNodeValue")
    value.outputs[0].default_value = 0.6                      # a "texture" of roughness 0.6 (the socket says 0.3)
    tree.links.new(value.outputs[0], node.inputs["Roughness"])
    bump = tree.nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value = 0.0               # the geometry's own normal: no change
    tree.links.new(bump.outputs["Normal"], node.inputs["Normal"])
    obj = sphere(material)
    new, _notes = api.convert_principled(obj)
    group = api.group_nodes(new)[0]
    checker_copy = new.node_tree.nodes[checker.name]
    assert group.inputs["SSS1 Scatter Map"].links[0].from_node == checker_copy
    assert "Diffuse Color" not in group.inputs              # Subsurface Weight 1: no diffuse lobe
    assert group.inputs["Normal"].links[0].from_node == new.node_tree.nodes[bump.name]
    assert group.inputs["Specular 1 Glossiness"].links[0].from_node.bl_idname == "ShaderNodeMath"
    api.bake_prepass(samples=1, write_cache_files=False)
    linked = _render(scene, os.path.join(str(tmp_path), "linked.exr"))
    # the roughness and normal links taken off, the glossiness input holding the Python mapping of 0.6:
    # the same render (the nodes compute the mapping); the mapping of the socket's 0.3 differs
    for name in ("Specular 1 Glossiness", "Normal"):
        for link in list(group.inputs[name].links):
            new.node_tree.links.remove(link)
    to_glossiness = core("principled").roughness_to_glossiness
    group.inputs["Specular 1 Glossiness"].default_value = to_glossiness(0.6)
    unlinked = _render(scene, os.path.join(str(tmp_path), "unlinked.exr"))
    mask = unlinked[..., 3] > 0.5
    mean = unlinked[..., :3][mask].mean()
    difference = np.abs(linked[..., :3] - unlinked[..., :3])[mask].max() / mean
    group.inputs["Specular 1 Glossiness"].default_value = to_glossiness(0.3)
    other = _render(scene, os.path.join(str(tmp_path), "other.exr"))
    print("roughness through the conversion nodes vs the mapped value: max difference / mean", difference,
          "vs another roughness", np.abs(other[..., :3] - unlinked[..., :3])[mask].max() / mean)
    assert difference < 1e-3 < np.abs(other[..., :3] - unlinked[..., :3])[mask].max() / mean
    group.inputs["Specular 1 Glossiness"].default_value = to_glossiness(0.6)
    # a real bump changes the render: the Normal input reaches the shading
    bump_copy = new.node_tree.nodes[bump.name]
    bump_copy.inputs["Strength"].default_value = 1.0
    noise = new.node_tree.nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = 300.0
    new.node_tree.links.new(noise.outputs["Fac"], bump_copy.inputs["Height"])
    new.node_tree.links.new(bump_copy.outputs["Normal"], group.inputs["Normal"])
    bumped = _render(scene, os.path.join(str(tmp_path), "bumped.exr"))
    assert np.abs(bumped[..., :3] - unlinked[..., :3])[mask].mean() / unlinked[..., :3][mask].mean() > 0.01


# Random Walk: the gap between a walk and diffusion on a curved surface, measured 5-9 % on 4.5 and
# 5.3 and up to 13 % in blue on 4.2's walk (docs/prepass.md, Convert from Principled). Burley: its
# exit is Lambertian, S(wi)SS's has each component's own angular shape (Oblique Light's exit
# shapes, docs/accuracy.md §8.2), which moves the sphere's mean by up to 3 % on top of the
# mapping's 1.1 % (measured 1.008 / 1.025 / 1.033 on 5.3)
@pytest.mark.parametrize("method, tolerance", [('BURLEY', 0.045), ('RANDOM_WALK', 0.15)])
def test_the_converted_look_matches_on_a_thick_sphere(swiss_sss, tmp_path, method, tolerance):
    api = module("api")
    scene = _scene()
    material, _node = principled(method=method, scale=0.004)
    obj = sphere(material)
    reference = _render(scene, os.path.join(str(tmp_path), "principled.exr"), samples=32)
    api.convert_principled(obj)
    api.bake_prepass(samples=4, write_cache_files=False)
    converted = _render(scene, os.path.join(str(tmp_path), "swiss.exr"), samples=32)
    mask = reference[..., 3] > 0.5
    ratio = converted[..., :3][mask].mean(axis=0) / reference[..., :3][mask].mean(axis=0)
    print(method, "converted / Principled mean per channel", ratio)
    assert np.all(np.abs(ratio - 1.0) < tolerance)


def test_a_material_without_principled_is_refused_and_nothing_changes(swiss_sss):
    api = module("api")
    empty_scene()
    material = bpy.data.materials.new("Plain")
    module("compat").ensure_node_tree(material)
    for node in [n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled"]:
        material.node_tree.nodes.remove(node)
    obj = sphere(material)
    count = len(bpy.data.materials)
    with pytest.raises(api.SwissSSSError, match="no Principled BSDF"):
        api.convert_principled(obj)
    assert len(bpy.data.materials) == count and obj.material_slots[0].material == material
