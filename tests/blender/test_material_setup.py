"""setup_material: fresh scenes, user nodes kept, every preset, and refusals that change nothing."""
import importlib
import re

import bpy
import pytest

from .conftest import ADDON_MODULE
from .helpers import (assert_refused, core, fresh_object, group_node, linked_library_material, module, snapshot,
                      surface_source)


@pytest.fixture
def api(swiss_sss):
    return module("api")


def test_setup_on_a_fresh_scene_creates_and_connects(api):
    obj = fresh_object()
    with bpy.context.temp_override(object=obj, active_object=obj):
        assert bpy.ops.swiss_sss.setup_material(preset="skin") == {'FINISHED'}
    material = obj.active_material
    assert material is not None and material.swiss_sss.enabled
    assert surface_source(material) == group_node(material)
    assert material.cycles.emission_sampling == 'NONE'
    assert material.swiss_sss.sss3.enabled and material.swiss_sss.specular2.weight == pytest.approx(0.3)


def test_setup_keeps_the_users_nodes(api):
    obj = fresh_object()
    material = bpy.data.materials.new("UserMaterial")
    obj.data.materials.append(material)
    tree = module("compat").ensure_node_tree(material)
    principled = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    texture = tree.nodes.new("ShaderNodeTexNoise")
    tree.links.new(texture.outputs["Color"], principled.inputs["Base Color"])
    before = {(n.name, n.bl_idname) for n in tree.nodes}
    user_links = {(l.from_node.name, l.to_node.name) for l in tree.links}
    api.setup_material(obj, preset="marble")
    after = {(n.name, n.bl_idname) for n in tree.nodes}
    assert before < after and len(after - before) == 1
    assert ("Noise Texture", principled.name) in {(l.from_node.name, l.to_node.name) for l in tree.links}
    assert surface_source(material) == group_node(material)
    assert group_node(material)["swiss_sss_previous_surface"][0] == principled.name
    assert user_links - {(l.from_node.name, l.to_node.name) for l in tree.links} == {(principled.name, "Material Output")}
    api.restore_previous_surface(material)
    assert surface_source(material) == principled


def test_every_preset_sets_up_valid_settings(api):
    validation = core("settings")
    catalogue = api.preset_catalogue()
    assert {"skin", "marble", "milk", "ketchup", "apple", "jade", "wax"} <= set(catalogue)
    assert {"measured_skin1", "measured_marble", "measured_wholemilk"} <= set(catalogue)
    obj = fresh_object()
    for key in catalogue:
        material = api.setup_material(obj, preset=key)
        settings = api.read_settings(material)
        assert validation.validate(settings) == [], key
        assert group_node(material).node_tree is not None, key
        assert surface_source(material) == group_node(material), key
    assert len(api.group_nodes(obj.active_material)) == 1


def test_measured_preset_is_converted_to_scene_units(api, swiss_sss):
    profiles = importlib.import_module(ADDON_MODULE + ".profiles")
    skin = profiles.presets.MEASURED["skin1"]
    bpy.context.scene.unit_settings.scale_length = 1.0  # 1 unit = 1 m: coefficients × 1000
    material = api.setup_material(fresh_object(), preset="measured_skin1")
    layer = material.swiss_sss.sss1
    assert layer.input_mode == 'PHYSICAL'
    assert tuple(layer.sigma_a) == pytest.approx(tuple(1000.0 * v for v in skin["sigma_a"]), rel=1e-6)
    assert material.swiss_sss.ior == pytest.approx(skin["eta"])
    bpy.context.scene.unit_settings.scale_length = 0.001  # 1 unit = 1 mm
    api.apply_preset(material, "measured_skin1")
    assert tuple(layer.sigma_s_prime) == pytest.approx(tuple(skin["sigma_s_prime"]), rel=1e-6)


BAD_SETTINGS = [
    ({"sss1": {"scatter_radius": (0.0, 1.0, 1.0)}}, "scatter_radius must be > 0"),
    ({"sss1": {"scatter_radius": (-1.0, 1.0, 1.0)}}, "scatter_radius must be > 0"),
    ({"sss1": {"radius_scale": 0.0}}, "radius_scale must be a length > 0"),
    ({"sss1": {"scatter_color": (1.2, 0.5, 0.5)}}, "scatter_color must be within [0, 1]"),
    ({"diffuse_color": (-0.1, 0.5, 0.5)}, "diffuse_color must be within [0, 1]"),
    ({"ior": 0.8}, "ior must be within"),
    ({"ior": 3.5}, "ior must be within"),
    ({"sss1": {"input_mode": "PHYSICAL", "sigma_a": (-1.0, 0.0, 0.0)}}, "sigma_a must be >= 0"),
    ({"no_such_setting": 1}, "unknown setting"),
]


@pytest.mark.parametrize("changes, message", BAD_SETTINGS)
def test_bad_input_is_refused_and_changes_nothing(api, changes, message):
    material = api.setup_material(fresh_object(), preset="skin")
    before = snapshot(material)
    with pytest.raises(api.SwissSSSError, match=re.escape(message)):
        api.configure(material, changes)
    assert snapshot(material) == before
    obj = bpy.context.active_object
    with bpy.context.temp_override(object=obj, material=material):
        import json
        assert_refused(bpy.ops.swiss_sss.configure, re.escape(message), settings=json.dumps(changes))
    assert snapshot(material) == before


def test_bad_input_at_setup_creates_nothing(api):
    obj = fresh_object()
    materials = len(bpy.data.materials)
    with pytest.raises(api.SwissSSSError, match="scatter_radius must be > 0"):
        api.setup_material(obj, preset="skin", settings={"sss2": {"scatter_radius": (1.0, 0.0, 1.0)}})
    assert obj.active_material is None and len(bpy.data.materials) == materials


def test_material_used_by_several_objects_is_refused(api):
    first, second = fresh_object("First"), fresh_object("Second")
    shared = bpy.data.materials.new("Shared")
    first.data.materials.append(shared)
    second.data.materials.append(shared)
    module("compat").ensure_node_tree(shared)
    before = snapshot(shared)
    with pytest.raises(api.SwissSSSError, match="used by 2 objects"):
        api.setup_material(first, preset="skin")
    with bpy.context.temp_override(object=first, active_object=first):
        assert_refused(bpy.ops.swiss_sss.setup_material, "used by 2 objects", preset="skin")
    assert snapshot(shared) == before and not shared.swiss_sss.enabled
    api.setup_material(first, preset="skin", allow_shared=True)
    assert shared.swiss_sss.enabled


def test_linked_library_material_is_refused(api, tmp_path):
    linked = linked_library_material(tmp_path)
    assert linked.library is not None
    obj = fresh_object()
    obj.data.materials.append(linked)
    before = (len(bpy.data.node_groups), linked.swiss_sss.enabled)
    with pytest.raises(api.SwissSSSError, match="linked from library .* read-only"):
        api.setup_material(obj, preset="skin")
    with pytest.raises(api.SwissSSSError, match="read-only"):
        api.configure(linked, {"ior": 1.4})
    with bpy.context.temp_override(object=obj, active_object=obj):
        assert_refused(bpy.ops.swiss_sss.setup_material, "read-only", preset="skin")
    assert (len(bpy.data.node_groups), linked.swiss_sss.enabled) == before


def test_switching_off_gives_the_output_back_and_on_takes_it_again(api):
    obj = fresh_object()
    material = bpy.data.materials.new("UserMaterial")
    obj.data.materials.append(material)
    tree = module("compat").ensure_node_tree(material)
    principled = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    api.setup_material(obj, preset="wax")
    material.swiss_sss.enabled = False
    assert surface_source(material) == principled
    assert len(api.group_nodes(material)) == 1  # kept for later, never deleted
    material.swiss_sss.enabled = True
    assert surface_source(material) == group_node(material)


def test_a_hand_made_output_link_survives_edits(api):
    obj = fresh_object()
    material = api.setup_material(obj, preset="wax")
    tree = material.node_tree
    emission = tree.nodes.new("ShaderNodeEmission")
    output = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    tree.links.new(emission.outputs[0], output.inputs["Surface"])
    material.swiss_sss.sss1.weight = 0.3
    assert surface_source(material) == emission
