"""The material panel: registered, polls on Cycles only, and every draw() runs against the state."""
import types

import bpy

from .helpers import RecordingLayout, draw_panel, fresh_object, module, panel_labels


PANELS = ("SWISS_SSS_PT_material", "SWISS_SSS_PT_general", "SWISS_SSS_PT_sss1", "SWISS_SSS_PT_sss2",
          "SWISS_SSS_PT_sss3", "SWISS_SSS_PT_diffuse", "SWISS_SSS_PT_specular1", "SWISS_SSS_PT_specular2")


def test_panels_are_registered_and_cycles_only(swiss_sss):
    material = module("api").setup_material(fresh_object(), preset="skin")
    for name in PANELS:
        assert hasattr(bpy.types, name), name
        assert draw_panel(name, material, bpy.context.scene, engine="BLENDER_EEVEE_NEXT") is None, name


def test_panel_shows_staleness_and_warnings(swiss_sss):
    api = module("api")
    material = api.setup_material(fresh_object(), preset="skin")
    bpy.context.scene.camera = None
    for name in PANELS:
        assert draw_panel(name, material, bpy.context.scene) is not None, name
    labels = panel_labels(draw_panel("SWISS_SSS_PT_material", material, bpy.context.scene))
    assert "sss1 profile: missing" in labels
    assert any("No active camera" in text for text in labels)
    assert "Prepass: not run (Random Walk preview)" in labels
    api.bake_profiles(material)
    material.swiss_sss.sss2.scatter_color = (0.2, 0.2, 0.2)
    labels = panel_labels(draw_panel("SWISS_SSS_PT_material", material, bpy.context.scene))
    assert "sss1 profile: baked" in labels and "sss2 profile: stale" in labels
    ketchup = api.setup_material(fresh_object("Ketchup"), preset="measured_ketchup")
    api.bake_profiles(ketchup)
    labels = panel_labels(draw_panel("SWISS_SSS_PT_material", ketchup, bpy.context.scene))
    assert any(text.startswith("sss1: ") and "albedo" in text for text in labels), labels  # validity


def test_preset_menu_lists_artist_and_measured(swiss_sss):
    log = []
    bpy.types.SWISS_SSS_MT_presets.draw(types.SimpleNamespace(layout=RecordingLayout(log)), bpy.context)
    shown = [kwargs.get("text") for name, args, kwargs in log if name == "operator"]
    assert {"Skin", "Marble", "Milk", "Ketchup", "Apple", "Jade", "Wax", "Skin1 (measured)"} <= set(shown)
