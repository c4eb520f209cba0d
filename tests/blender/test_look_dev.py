"""The look-dev preview (swiss_sss_addon.look_dev): Update Preview is the prepass with fewer samples,
so the preview looks like the final render and fills the same passes; Auto Update's debounce, its
refusals and its switch-off; plain headless renders compute preview results again at full quality.

The tolerances are the issue's: a preview within 5 % per channel of the final's mean over the head,
10 % on the face and on the ears separately (docs/material.md §5; tools/bench_preview.py measures
at most 1.5 %, and Cycles' Random Walk preview 1.2-16x on the ears).
"""
import os
import tempfile

import bpy
import numpy as np
import pytest

import demo                      # tools/demo.py: the demo head scene (tools/ is on the path: conftest)
import demo_figures
from .helpers import core, module

AOVS = ("sss1_front", "sss1_back", "sss1_single", "sss2_front", "sss3_back", "sss_combined")


@pytest.fixture
def api(swiss_sss):
    return module("api")


@pytest.fixture
def look_dev(swiss_sss):
    ld = module("look_dev")
    ld.uninstall()               # a clean debounce state (headless: no timer is registered anyway)
    yield ld
    ld.uninstall()


def _head(api, size=128, samples=8, preset="skin", changes=None):
    scene, head = demo.build_scene(bpy, size, samples)
    scene.render.film_transparent = True
    scene.swiss_sss.plain_renders = 'OFF'        # each render shows the results made just before it
    material = api.setup_material(head, preset=preset)
    if changes:
        api.configure(material, changes)
    api.bake_profiles(material)
    api.setup_passes(scene)
    module("compat").set_multilayer_exr(scene.render.image_settings)
    return scene, head, material


def _render(scene, name):
    scene.render.filepath = os.path.join(tempfile.mkdtemp(prefix="swiss_look_dev_"), name + ".exr")
    bpy.ops.render.render(write_still=True)
    return core("regrade").read_render(scene.render.filepath)[1]


@pytest.mark.parametrize("preset, changes", [("skin", demo.DEMO_SKIN), ("ketchup", None)], ids=["demo_skin", "ketchup"])
def test_the_preview_looks_like_the_final_render_and_fills_the_same_passes(api, preset, changes):
    contract = core("contract")
    scene, head, material = _head(api, preset=preset, changes=changes)
    report = api.update_preview()
    assert report["updated"] == [head.name] and report["quality"] == contract.PREVIEW_QUALITY
    preview_samples = report["objects"][head.name]["samples"]
    assert api.preview_quality(head) and api.results_not_current(scene) == []
    assert api.results_not_current(scene, final=True) == [(head.name, "preview-quality results (Update Preview: "
                                                                       "fewer samples)")]
    preview = _render(scene, "preview")
    final_report = api.bake_prepass(samples=16, write_cache_files=False)
    assert not api.preview_quality(head)
    # The preview really is the cheaper one: capped surface samples (the head has more here).
    assert preview_samples < final_report["objects"][head.name]["samples"]
    final = _render(scene, "final")
    present = [name for name in AOVS if name in final]          # the material's components (setup_passes)
    assert "sss_combined" in present and [name for name in AOVS if name in preview] == present
    for name in present:
        assert float(np.abs(preview[name][..., :3]).max()) > 0, name
    for region, mask in demo_figures.head_regions(final["Combined"][..., 3]).items():
        ratio = preview["Combined"][..., :3][mask].mean(axis=0) / final["Combined"][..., :3][mask].mean(axis=0)
        tolerance = 0.05 if region == "whole" else 0.10
        assert np.all(np.abs(ratio - 1.0) <= tolerance), (region, ratio)
        sss = preview["sss_combined"][..., :3][mask].mean(axis=0) / final["sss_combined"][..., :3][mask].mean(axis=0)
        assert np.all(np.abs(sss - 1.0) <= tolerance), (region, "sss_combined", sss)


def test_update_preview_leaves_current_results_and_plain_headless_renders_make_them_final(api, look_dev):
    from .helpers import tiny_cycles
    scene = bpy.context.scene
    cube = bpy.data.objects["Cube"]
    tiny_cycles(scene, samples=4, size=24)
    api.setup_material(cube, preset="skin")
    scene.swiss_sss.prepass_samples = 1
    api.bake_prepass(samples=1, write_cache_files=False)
    report = api.update_preview()                            # current final results: nothing to do
    assert report["updated"] == [] and not api.preview_quality(cube)
    assert bpy.ops.swiss_sss.update_preview() == {'FINISHED'}
    bpy.data.objects["Light"].data.energy *= 2.0              # stale now: the preview brings it current
    cache = tempfile.mkdtemp(prefix="swiss_look_dev_cache_")     # the preview never writes a cache
    report = api.bake_prepass(preview=True, samples=1, write_cache_files=True, cache_dir=cache)
    assert report["quality"] == "preview" and api.preview_quality(cube) and os.listdir(cache) == []
    api.bake_prepass(samples=1, write_cache_files=False)
    bpy.data.objects["Light"].data.energy *= 2.0
    assert api.update_preview()["updated"] == ["Cube"] and api.preview_quality(cube)
    # A plain headless render (Run the Prepass) does not render preview results: it computes them again.
    scene.swiss_sss.plain_renders = 'PREPASS'
    scene.render.filepath = os.path.join(tempfile.mkdtemp(prefix="swiss_look_dev_"), "plain.png")
    bpy.ops.render.render(write_still=True)
    assert not api.preview_quality(cube) and api.results_not_current(scene, final=True) == []
    assert module("render_guard").history[-1][1] == "prepass"


def test_auto_update_waits_for_the_edits_to_pause(look_dev):
    generation = 7
    assert not look_dev.auto_due(generation, 100.0)                  # a change: wait
    assert not look_dev.auto_due(generation, 100.0 + look_dev.AUTO_DELAY_S / 2)
    assert look_dev.auto_due(generation, 100.0 + look_dev.AUTO_DELAY_S)
    look_dev._auto["checked"] = generation                          # looked at: not again
    assert not look_dev.auto_due(generation, 200.0)
    assert not look_dev.auto_due(generation + 1, 200.0)             # the next change waits again
    assert look_dev.auto_due(generation + 1, 200.0 + look_dev.AUTO_DELAY_S)


def test_auto_update_runs_the_preview_and_says_once_what_went_wrong(api, look_dev, monkeypatch):
    from .helpers import tiny_cycles
    scene = bpy.context.scene
    cube = bpy.data.objects["Cube"]
    tiny_cycles(scene, samples=4, size=24)
    api.setup_material(cube, preset="skin")
    monkeypatch.setattr(look_dev, "AUTO_DELAY_S", 0.0)
    scene.swiss_sss.auto_preview = False
    assert look_dev.auto_update(bpy.context) is None and look_dev.auto_update(bpy.context) is None   # off
    scene.swiss_sss.auto_preview = True
    look_dev.auto_update(bpy.context)                  # the first look sees a new generation: waits
    report = look_dev.auto_update(bpy.context)
    assert report is not None and report["updated"] == ["Cube"] and api.preview_quality(cube)
    assert look_dev.last_auto()[0] == "updated"
    module("changes").scene_changed()                  # the update's own attribute writes
    for _ in range(3):
        assert look_dev.auto_update(bpy.context) is None   # nothing else changed: no second prepass
    # A refusal is said once and not retried in a loop; the next change tries again.
    calls = []

    def refuse(_context):
        calls.append(1)
        module("changes").scene_changed()            # a failed job's cleanup changes the scene too
        raise core("errors").SwissSSSError("material 'S(wi)SS': sss1.scatter_color: a bad value")

    monkeypatch.setattr(look_dev, "update_preview", refuse)
    bpy.data.objects["Light"].data.energy *= 1.5          # stale again
    module("changes").scene_changed()
    for _ in range(4):
        assert look_dev.auto_update(bpy.context) is None
    assert calls == [1] and look_dev.last_auto() == ("refused", "material 'S(wi)SS': sss1.scatter_color: a bad value")
    monkeypatch.undo()
    # An update slower than AUTO_SLOW_S switches Auto Update off and says why.
    monkeypatch.setattr(look_dev, "AUTO_DELAY_S", 0.0)
    monkeypatch.setattr(look_dev, "AUTO_SLOW_S", 0.0)
    bpy.data.objects["Light"].data.energy *= 2.0
    module("changes").scene_changed()
    look_dev.auto_update(bpy.context)
    report = look_dev.auto_update(bpy.context)
    assert report["updated"] == ["Cube"]
    assert scene.swiss_sss.auto_preview is False and look_dev.last_auto()[0] == "paused"
    assert "Update Preview" in look_dev.last_auto()[1]


def test_the_random_walk_preview_leaves_the_sss_aovs_to_the_light_it_shows(api):
    """Live Preview on: the beauty's SSS is Cycles' Random Walk (in the diffuse passes), so the S(wi)SS
    AOVs are 0, not the prepass results the object still holds (a regrade would scale light the
    beauty does not show); off: they are the prepass's again."""
    from .helpers import tiny_cycles
    scene = bpy.context.scene
    cube = bpy.data.objects["Cube"]
    tiny_cycles(scene, samples=4, size=24)
    scene.swiss_sss.plain_renders = 'OFF'
    material = api.setup_material(cube, preset="skin")
    api.setup_passes(scene)
    module("compat").set_multilayer_exr(scene.render.image_settings)
    api.bake_prepass(samples=1, write_cache_files=False)
    shown = _render(scene, "prepass")
    api.configure(material, {"live_preview": True})
    walk = _render(scene, "random_walk")
    for name in ("sss1_front", "sss2_front", "sss3_back", "sss_combined"):
        assert float(np.abs(shown[name][..., :3]).max()) > 0, name
        assert float(np.abs(walk[name][..., :3]).max()) == 0.0, name
    assert float(walk["Combined"][..., :3].max()) > 0 and np.all(np.isfinite(walk["Combined"]))
