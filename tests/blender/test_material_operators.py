"""The material operators as a user meets them: Set Up's Keep Settings keeps the material's settings,
a preset (or the checkbox) on a material that was never set up, the shared-material refusal and
its way out (invoke asks; headless, invoke falls back to execute), and the panel's messages."""
import importlib
import re
import types

import bpy
import pytest

from .conftest import ADDON_MODULE
from .helpers import (RecordingLayout, assert_refused, core, draw_panel, fresh_object, group_node,
                      linked_library_material, module, panel_labels, snapshot, surface_source)


@pytest.fixture
def api(swiss_sss):
    return module("api")


def flat(settings, prefix=""):
    """A nested settings dict as {dotted key: value}, floats rounded to float32 precision."""
    out = {}
    for key, value in settings.items():
        if isinstance(value, dict):
            out.update(flat(value, prefix + key + "."))
        elif isinstance(value, (tuple, list)):
            out[prefix + key] = tuple(round(float(v), 6) for v in value)
        elif isinstance(value, float):
            out[prefix + key] = round(value, 6)
        else:
            out[prefix + key] = value
    return out


def user_material(obj, name="UserMaterial"):
    material = bpy.data.materials.new(name)
    obj.data.materials.append(material)
    module("compat").ensure_node_tree(material)
    return material


def shared_material():
    first, second = fresh_object("First"), fresh_object("Second")
    shared = user_material(first, "Shared")
    second.data.materials.append(shared)
    return first, second, shared


def test_keep_settings_keeps_the_materials_settings(api):
    obj = fresh_object()
    material = user_material(obj)
    material.swiss_sss.ior = 1.5
    material.swiss_sss.sss1.weight = 0.4
    assert not api.group_nodes(material)
    with bpy.context.temp_override(object=obj, active_object=obj):
        assert bpy.ops.swiss_sss.setup_material(preset='NONE') == {'FINISHED'}
    settings = material.swiss_sss
    assert settings.enabled and settings.ior == pytest.approx(1.5) and settings.sss1.weight == pytest.approx(0.4)
    assert surface_source(material) == group_node(material)
    assert group_node(material).inputs["IOR"].default_value == pytest.approx(1.5)
    # Tuned after set-up, Set Up again (the default preset is Keep Settings): kept, one group node.
    api.configure(material, {"ior": 1.45, "sss2": {"enabled": True}})
    with bpy.context.temp_override(object=obj, active_object=obj):
        assert bpy.ops.swiss_sss.setup_material() == {'FINISHED'}
    assert settings.ior == pytest.approx(1.45) and settings.sss2.enabled
    assert len(api.group_nodes(material)) == 1
    # A preset still replaces them.
    with bpy.context.temp_override(object=obj, active_object=obj):
        assert bpy.ops.swiss_sss.setup_material(preset="skin") == {'FINISHED'}
    assert settings.ior == pytest.approx(api.preset_settings("skin")["ior"])
    # The panel button does not remember that preset (nor allow_shared): it starts from Keep again.
    properties = bpy.ops.swiss_sss.setup_material.get_rna_type().properties
    assert properties["preset"].is_skip_save and properties["allow_shared"].is_skip_save


def test_keep_settings_validates_them_and_refuses_without_changes(api):
    obj = fresh_object()
    material = user_material(obj)
    material.swiss_sss.sss1.radius_scale = 0.0  # the property allows 0, validation does not
    before = snapshot(material)
    with bpy.context.temp_override(object=obj, active_object=obj):
        assert_refused(bpy.ops.swiss_sss.setup_material, re.escape("radius_scale must be a length > 0"))
    assert snapshot(material) == before and not api.group_nodes(material)


def test_keep_settings_on_an_object_without_material_uses_the_defaults(api):
    obj = fresh_object()
    with bpy.context.temp_override(object=obj, active_object=obj):
        assert bpy.ops.swiss_sss.setup_material() == {'FINISHED'}
    validation = core("settings")
    assert flat(api.read_settings(obj.active_material)) == flat(validation.merged(validation.DEFAULTS,
                                                                                  {"enabled": True}))


def test_keep_settings_on_a_never_touched_material_gives_the_defaults(api):
    """One PropertyGroup serves all three layers and both speculars, so the bare properties would
    read as three enabled layers and two speculars: what was never set comes from the defaults,
    what the user set is kept."""
    validation = core("settings")
    expected = flat(validation.merged(validation.DEFAULTS, {"enabled": True}))
    obj = fresh_object()
    material = user_material(obj)
    with bpy.context.temp_override(object=obj, active_object=obj):
        assert bpy.ops.swiss_sss.setup_material(preset='NONE') == {'FINISHED'}
    assert flat(api.read_settings(material)) == expected
    assert not material.swiss_sss.sss2.enabled and material.swiss_sss.specular2.weight == 0.0
    other = user_material(fresh_object("Other"), "Touched")
    other.swiss_sss.sss3.enabled = False           # set, but to what the default is anyway
    other.swiss_sss.sss2.scatter_color = (0.2, 0.3, 0.4)
    with bpy.context.temp_override(object=bpy.data.objects["Other"],
                                   active_object=bpy.data.objects["Other"]):
        assert bpy.ops.swiss_sss.setup_material() == {'FINISHED'}
    got = flat(api.read_settings(other))
    assert got["sss2.scatter_color"] == (0.2, 0.3, 0.4) and got["sss2.enabled"] is False
    assert {k: v for k, v in got.items() if k != "sss2.scatter_color"} == \
        {k: v for k, v in expected.items() if k != "sss2.scatter_color"}


def test_preset_on_a_material_never_set_up_sets_it_up(api):
    obj = fresh_object()
    material = user_material(obj)
    principled = surface_source(material)
    with bpy.context.temp_override(object=obj, active_object=obj, material=material):
        assert bpy.ops.swiss_sss.apply_preset(preset="marble") == {'FINISHED'}
    assert material.swiss_sss.enabled
    assert flat(api.read_settings(material)) == flat(api.preset_settings("marble"))
    assert surface_source(material) == group_node(material)
    assert group_node(material)["swiss_sss_previous_surface"][0] == principled.name
    assert material.cycles.emission_sampling == 'NONE'
    # The API does the same; on a set-up material it only replaces the settings.
    other = user_material(fresh_object("Other"), "Other")
    api.apply_preset(other, "wax")
    assert surface_source(other) == group_node(other)
    nodes_before = len(other.node_tree.nodes)
    api.apply_preset(other, "skin")
    assert len(other.node_tree.nodes) == nodes_before and other.swiss_sss.sss3.enabled


def test_preset_on_a_shared_material_never_set_up_is_refused(api):
    first, _, shared = shared_material()
    before = snapshot(shared)
    with pytest.raises(api.SwissSSSError, match="used by 2 objects"):
        api.apply_preset(shared, "skin")
    with bpy.context.temp_override(object=first, active_object=first, material=shared):
        assert_refused(bpy.ops.swiss_sss.apply_preset, "used by 2 objects.*Allow Shared Material", preset="skin")
    assert snapshot(shared) == before and not shared.swiss_sss.enabled
    # allow_shared sets it up for all of them; then presets apply as before.
    api.apply_preset(shared, "wax", allow_shared=True)
    assert shared.swiss_sss.enabled and surface_source(shared) == group_node(shared)
    api.apply_preset(shared, "skin")
    assert shared.swiss_sss.sss3.enabled


def test_shared_refusal_names_the_option_and_invoke_falls_back_to_execute(api):
    first, _, shared = shared_material()
    before = snapshot(shared)
    with bpy.context.temp_override(object=first, active_object=first):
        # Headless there is no dialog: INVOKE_DEFAULT runs execute, which refuses.
        with pytest.raises(RuntimeError, match="Allow Shared Material"):
            bpy.ops.swiss_sss.setup_material('INVOKE_DEFAULT')
        assert_refused(bpy.ops.swiss_sss.setup_material, "used by 2 objects")
    assert snapshot(shared) == before
    with bpy.context.temp_override(object=first, active_object=first):
        assert bpy.ops.swiss_sss.setup_material('INVOKE_DEFAULT', allow_shared=True) == {'FINISHED'}
    assert shared.swiss_sss.enabled and surface_source(shared) == group_node(shared)


def test_a_linked_refusal_does_not_mention_sharing(api, tmp_path):
    obj = fresh_object()
    obj.data.materials.append(linked_library_material(tmp_path))
    with bpy.context.temp_override(object=obj, active_object=obj):
        with pytest.raises(RuntimeError) as caught:
            bpy.ops.swiss_sss.setup_material()
    assert "read-only" in str(caught.value) and "Allow Shared" not in str(caught.value)


class _OperatorRecorder(RecordingLayout):
    """RecordingLayout that keeps the property holder each operator() button returns."""

    def __init__(self, log, buttons):
        super().__init__(log)
        self.buttons = buttons

    def __getattr__(self, name):
        if name == "operator":
            def operator(idname, **kwargs):
                button = types.SimpleNamespace(idname=idname, text=kwargs.get("text"), preset=None)
                self.buttons.append(button)
                return button
            return operator
        if name in {"row", "column", "box", "split"}:
            return lambda *args, **kwargs: _OperatorRecorder(self.log, self.buttons)
        return super().__getattr__(name)


def _buttons(material):
    log, buttons = [], []
    context = types.SimpleNamespace(material=material, engine="CYCLES", scene=bpy.context.scene,
                                    object=bpy.context.object)
    bpy.types.SWISS_SSS_PT_material.draw(types.SimpleNamespace(layout=_OperatorRecorder(log, buttons)), context)
    return panel_labels(log), buttons


def test_panel_says_when_the_material_is_not_set_up(api):
    ui = importlib.import_module(ADDON_MODULE + ".ui")
    obj = fresh_object()
    material = user_material(obj)
    material.swiss_sss.enabled = True  # the header checkbox: settings only, no node group
    assert not api.group_nodes(material)
    labels = panel_labels(draw_panel("SWISS_SSS_PT_material", material, bpy.context.scene))
    assert ui.NOT_SET_UP in labels
    api.setup_material(obj)
    labels = panel_labels(draw_panel("SWISS_SSS_PT_material", material, bpy.context.scene))
    assert ui.NOT_SET_UP not in labels


def test_panel_offers_set_up_for_all_on_a_shared_material(api):
    _, _, shared = shared_material()
    labels, buttons = _buttons(shared)
    assert any("Used by 2 objects" in text for text in labels), labels
    for_all = [b for b in buttons if b.text == "Set Up for All 2 Objects"]
    assert len(for_all) == 1 and for_all[0].idname == "swiss_sss.setup_material" and for_all[0].allow_shared
    api.setup_material(shared, allow_shared=True)
    labels, buttons = _buttons(shared)
    assert not any("Used by" in text for text in labels) and not any(b.text and "for All" in b.text
                                                                     for b in buttons)
