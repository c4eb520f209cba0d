"""The generated node group: idempotent, version-stamped, only the present components, AOVs."""
import json

import bpy
import pytest
from .helpers import core, fresh_object, group_node, input_values, module


@pytest.fixture
def api(swiss_sss):
    return module("api")


@pytest.fixture
def nodes(swiss_sss):
    return module("nodes")


def _groups(nodes):
    return [g for g in bpy.data.node_groups if g.get(nodes.SIGNATURE_KEY) is not None]


def test_regenerating_twice_gives_one_group(api, nodes):
    obj = fresh_object()
    material = api.setup_material(obj, preset="skin")
    api.setup_material(obj, preset="skin")
    components = core("settings").group_structure(api.read_settings(material))
    assert nodes.ensure_group(components) is nodes.ensure_group(components)
    groups = _groups(nodes)
    assert len(groups) == 1, [g.name for g in groups]
    assert groups[0][nodes.VERSION_KEY] == nodes.GROUP_VERSION
    assert len(api.group_nodes(material)) == 1


def test_full_group_is_named_swiss_and_old_versions_are_rebuilt_in_place(api, nodes):
    group = nodes.ensure_group(nodes.ALL_COMPONENTS)
    assert group.name == nodes.GROUP_NAME
    group[nodes.VERSION_KEY] = 0
    group.nodes.new("ShaderNodeEmission")  # a stray node that the rebuild must drop
    rebuilt = nodes.ensure_group(nodes.ALL_COMPONENTS)
    assert rebuilt is group and rebuilt[nodes.VERSION_KEY] == nodes.GROUP_VERSION
    assert len(_groups(nodes)) == 1


def test_components_that_are_off_produce_no_nodes(api, nodes):
    obj = fresh_object()
    material = api.setup_material(obj, preset="skin")
    api.configure(material, {"sss2": {"enabled": False}, "sss3": {"weight": 0.0},
                             "specular2": {"weight": 0.0}, "sss1": {"single_weight": 0.0}})
    group = group_node(material).node_tree
    attributes = {n.attribute_name for n in group.nodes if n.bl_idname == "ShaderNodeAttribute"}
    # the UV route flag (prepass.md §6), the part attributes of a thin part's exit (material.md §3)
    assert attributes == {"sss1_front", nodes.PREPASS_FLAG, nodes.UV_ROUTE_FLAG, nodes.TRANSMITTANCE_ATTRIBUTE,
                          nodes.THIN_EXIT_ATTRIBUTE}
    aovs = sorted(n.aov_name for n in group.nodes if n.bl_idname == "ShaderNodeOutputAOV")
    assert aovs == sorted(["sss1_front", "sss_combined", "specular1"])
    assert sum(n.type == "BSDF_GLOSSY" for n in group.nodes) == 1
    assert sum(n.bl_idname == "ShaderNodeSubsurfaceScattering" for n in group.nodes) == 1
    assert not any(n.bl_idname == "ShaderNodeBsdfDiffuse" for n in group.nodes)


def test_every_component_has_its_contract_aov(api, nodes):
    group = nodes.ensure_group(nodes.ALL_COMPONENTS)
    aovs = sorted(n.aov_name for n in group.nodes if n.bl_idname == "ShaderNodeOutputAOV")
    assert aovs == sorted(nodes.AOV_NAMES)
    subsurface = [n for n in group.nodes if n.bl_idname == "ShaderNodeSubsurfaceScattering"]
    assert len(subsurface) == 3 and all(n.falloff == 'RANDOM_WALK' for n in subsurface)


@pytest.mark.parametrize("glossiness, roughness", [(1.0, 0.0), (0.0, 1.0)])
def test_glossiness_mapping_end_points(nodes, glossiness, roughness):
    assert nodes.glossiness_to_roughness(glossiness) == pytest.approx(roughness, abs=1e-3)  # the 1 − g floor of 1e-4 leaves 4e-4


def test_glossiness_mapping_is_monotonic(nodes):
    values = [nodes.glossiness_to_roughness(g / 20) for g in range(21)]
    assert all(a > b for a, b in zip(values, values[1:]))


def test_api_and_operator_give_identical_node_values(api):
    changes = {"ior": 1.45, "live_preview": True, "diffuse_weight": 0.25, "diffuse_color": (0.2, 0.3, 0.4),
               "sss1": {"weight": 0.4, "back_weight": 0.2, "scatter_color": (0.7, 0.5, 0.3)},
               "specular1": {"glossiness": 0.8, "ior": 1.6}}
    by_api = api.setup_material(fresh_object("ByApi"), preset="wax")
    api.configure(by_api, changes)
    by_operator_object = fresh_object("ByOperator")
    with bpy.context.temp_override(object=by_operator_object, active_object=by_operator_object):
        assert bpy.ops.swiss_sss.setup_material(preset="wax") == {'FINISHED'}
    by_operator = by_operator_object.active_material
    with bpy.context.temp_override(object=by_operator_object, material=by_operator):
        assert bpy.ops.swiss_sss.configure(settings=json.dumps(changes)) == {'FINISHED'}
    assert api.read_settings(by_api) == api.read_settings(by_operator)
    assert group_node(by_api).node_tree == group_node(by_operator).node_tree
    assert input_values(group_node(by_api)) == input_values(group_node(by_operator))
    assert input_values(group_node(by_api))["Diffuse Weight"] == pytest.approx(0.25)


def test_property_edits_update_node_values_live(api, nodes):
    material = api.setup_material(fresh_object(), preset="marble")
    material.swiss_sss.specular1.glossiness = 0.3
    material.swiss_sss.sss1.weight = 0.6
    values = input_values(group_node(material))
    assert values["Specular 1 Glossiness"] == pytest.approx(0.3)
    assert values["SSS1 Weight"] == pytest.approx(0.6)
    material.swiss_sss.diffuse_weight = 0.5  # a structure change: the group gains a diffuse part
    assert "diffuse" in group_node(material).node_tree[nodes.SIGNATURE_KEY].split()
    assert input_values(group_node(material))["Diffuse Weight"] == pytest.approx(0.5)


def test_textures_linked_into_group_sockets_survive_edits(api):
    material = api.setup_material(fresh_object(), preset="skin", settings={"diffuse_weight": 0.5})
    tree = material.node_tree
    node = group_node(material)
    noise = tree.nodes.new("ShaderNodeTexNoise")
    for socket in ("Diffuse Color", "SSS1 Tint", "Specular 1 Color"):
        tree.links.new(noise.outputs["Color"], next(s for s in node.inputs if s.name == socket))
    api.configure(material, {"diffuse_weight": 0.7, "sss1": {"weight": 0.3}})
    material.swiss_sss.specular1.glossiness = 0.2
    linked = {l.to_socket.name for l in tree.links if l.from_node == noise}
    assert linked == {"Diffuse Color", "SSS1 Tint", "Specular 1 Color"}
    assert input_values(group_node(material))["Diffuse Weight"] == pytest.approx(0.7)


@pytest.mark.parametrize("glossiness, roughness", [(0.9, 0.159), (0.8, 0.291), (0.7, 0.413), (0.5, 0.635)])
def test_glossiness_mapping_documented_values(nodes, glossiness, roughness):
    assert nodes.glossiness_to_roughness(glossiness) == pytest.approx(roughness, abs=5e-4)


@pytest.mark.parametrize("first, second", [("skin", "marble"), ("marble", "skin"), ("jade", "wax")])
def test_switching_component_sets_leaves_no_stale_input_values(api, nodes, first, second):
    """A group node moved to the group of another component set must not keep the old group's
    values on sockets that now mean something else (Blender maps values by socket identifier):
    every unlinked input is either the value the settings give it or the new group's default."""
    obj = fresh_object()
    material = api.setup_material(obj, preset=first)
    api.apply_preset(material, second)
    node = group_node(material)
    components = core("settings").group_structure(api.read_settings(material))
    assert node.node_tree.get(nodes.SIGNATURE_KEY) == " ".join(components)
    wanted = api.node_values(material, api.read_settings(material))
    defaults = {item.identifier: item.default_value for item in node.node_tree.interface.items_tree
                if getattr(item, "in_out", None) == 'INPUT' and hasattr(item, "default_value")}
    for socket in node.inputs:
        if not hasattr(socket, "default_value") or socket.is_linked:
            continue
        value = tuple(socket.default_value) if hasattr(socket.default_value, "__len__") else (socket.default_value,)
        if socket.name in wanted:
            expected = wanted[socket.name]
            expected = tuple(expected) if hasattr(expected, "__len__") else (expected,)
        else:
            default = defaults[socket.identifier]
            expected = tuple(default) if hasattr(default, "__len__") else (default,)
        assert value[:len(expected)] == pytest.approx(expected[:len(value)], abs=1e-6), socket.name
        if socket.name.endswith(" Tint"):
            assert value[:3] == pytest.approx((1.0, 1.0, 1.0)), socket.name   # a layer is never blacked out
