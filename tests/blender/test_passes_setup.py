"""setup_passes: the AOVs and Cycles passes of the components the scene's S(wi)SS materials use."""
import bpy
from .helpers import fresh_object, module, three_layer_scene


def _state(view_layer):
    names = ("use_pass_emit", "use_pass_diffuse_direct", "use_pass_diffuse_indirect", "use_pass_diffuse_color",
             "use_pass_glossy_direct", "use_pass_glossy_indirect", "use_pass_glossy_color", "use_pass_z",
             "use_pass_ambient_occlusion", "use_pass_normal")
    return {n: getattr(view_layer, n) for n in names}, [(a.name, a.type) for a in view_layer.aovs]


def test_only_what_the_materials_use_and_idempotent(swiss_sss):
    api = module("api")
    obj = fresh_object()
    api.setup_material(obj, preset="skin", settings={"specular1": {"weight": 0.0}, "specular2": {"weight": 0.0},
                                                      "diffuse_weight": 0.0})
    view_layer = bpy.context.view_layer
    report = module("passes").setup_passes(bpy.context.scene)
    flags, aovs = _state(view_layer)
    assert "specular1" not in report["components"] and "sss1_front" in report["components"]
    assert flags["use_pass_emit"] and flags["use_pass_diffuse_color"]
    assert not flags["use_pass_glossy_direct"] and not flags["use_pass_glossy_color"]
    names = [name for name, _ in aovs]
    assert "sss_combined" in names and "sss1_front" in names
    assert not {"specular1", "specular2", "diffuse"} & set(names)
    assert all(kind == 'COLOR' for _, kind in aovs)
    before = _state(view_layer)
    again = module("passes").setup_passes(bpy.context.scene)
    assert again["passes_enabled"] == [] and again["aovs_added"] == []
    assert _state(view_layer) == before


def test_user_passes_and_aovs_are_kept(swiss_sss):
    three_layer_scene()
    view_layer = bpy.context.view_layer
    view_layer.use_pass_z = view_layer.use_pass_ambient_occlusion = True
    mine = view_layer.aovs.add()
    mine.name, mine.type = "my_mask", 'VALUE'
    clash = view_layer.aovs.add()
    clash.name, clash.type = "diffuse", 'COLOR'
    assert bpy.ops.swiss_sss.setup_passes() == {'FINISHED'}
    flags, aovs = _state(view_layer)
    assert flags["use_pass_z"] and flags["use_pass_ambient_occlusion"]
    assert flags["use_pass_glossy_direct"] and flags["use_pass_diffuse_direct"] and flags["use_pass_emit"]
    assert ("my_mask", 'VALUE') in aovs
    assert [name for name, _ in aovs].count("diffuse") == 1
    expected = {"sss1_front", "sss1_back", "sss1_single", "sss2_front", "sss3_back", "sss_combined", "diffuse",
                "specular1", "specular2", "my_mask"}
    assert {name for name, _ in aovs} == expected


def test_no_material_changes_nothing(swiss_sss):
    view_layer = bpy.context.view_layer
    before = _state(view_layer)
    report = module("passes").setup_passes(bpy.context.scene)
    assert report["components"] == () and _state(view_layer) == before
