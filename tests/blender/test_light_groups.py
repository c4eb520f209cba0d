"""Per-light-group SSS passes (issue 16 item 2, docs/compositing.md §3b) on real prepasses and renders.

A cube with the skin preset lit by two lights in two Cycles light groups ("key" from the front
left, "rim" from behind right), no world. References are prepasses with only one light on (the
other hidden from rendering), so independent of the group bakes' isolation; tolerances are the bake
noise, measured as the difference of two bake seeds.
"""
import bpy
import numpy as np
import pytest

from .helpers import core, module, tiny_cycles

pytest.importorskip("OpenEXR")
COMPONENTS = ("sss1_front", "sss1_back", "sss2_front", "sss3_back")


def lit_scene():
    scene = bpy.context.scene            # the fixture's factory scene: Cube, Light, Camera
    tiny_cycles(scene, samples=8, size=32)
    scene.world = None
    cube = bpy.data.objects["Cube"]
    module("api").setup_material(cube, preset="skin", settings={"sss1": {"back_weight": 0.5}})
    key = bpy.data.objects["Light"]
    key.location, key.data.energy = (3.0, -3.0, 3.0), 800.0
    rim_data = bpy.data.lights.new("Rim", 'POINT')
    rim_data.energy = 1500.0
    rim = bpy.data.objects.new("Rim", rim_data)
    rim.location = (-2.0, 4.0, 1.0)
    scene.collection.objects.link(rim)
    view_layer = scene.view_layers[0]
    for name in ("key", "rim"):
        view_layer.lightgroups.add(name=name)
    key.lightgroup, rim.lightgroup = "key", "rim"
    view_layer.update()
    return scene, cube, key, rim


def values(obj, name):
    data = obj.data.color_attributes[name].data
    out = np.empty(len(data) * 4, np.float32)
    data.foreach_get("color", out)
    return out.reshape(-1, 4)[:, :3].astype(np.float64)


def prepass(samples=16):
    return module("api").bake_prepass(samples=samples, write_cache_files=False)


def test_each_group_is_the_prepass_with_only_its_light(swiss_sss, monkeypatch):
    contract = core("contract")
    scene, cube, key, rim = lit_scene()
    report = prepass()
    assert report["objects"]["Cube"]["light_groups"] == ["key", "rim"]
    groups = {g: {c: values(cube, contract.light_group_name(c, g)) for c in COMPONENTS} for g in ("key", "rim")}
    total = {c: values(cube, c) for c in COMPONENTS}
    # References: one light hidden; the noise from two bake seeds of the same reference.
    reference = {}
    for group, other in (("key", rim), ("rim", key)):
        other.hide_render = True
        reference[group] = {c: values(cube, c) for c in COMPONENTS} if prepass() else None
        monkeypatch.setattr(module("prepass_bake"), "BAKE_SEED", 5)
        prepass()
        reseeded = {c: values(cube, c) for c in COMPONENTS}
        monkeypatch.setattr(module("prepass_bake"), "BAKE_SEED", 0)
        other.hide_render = False
        for component in COMPONENTS:
            truth, got = reference[group][component], groups[group][component]
            scale = truth.mean()
            noise = np.abs(reseeded[component] - truth).mean() / scale
            error = np.abs(got - truth).mean() / scale
            print("{} {}: mean {:.4g} vs reference {:.4g}; mean abs difference {:.2%} (bake noise {:.2%})".format(
                group, component, got.mean(), truth.mean(), error, noise))
            assert scale > 0
            assert error <= 2.0 * noise + 1e-3, (group, component)
    # Their sum is the whole light (both lights are in a group: nothing is ungrouped).
    for component in COMPONENTS:
        both = groups["key"][component] + groups["rim"][component]
        relative = np.abs(both - total[component]).mean() / total[component].mean()
        print("{}: key + rim vs all lights: mean abs difference {:.2%}".format(component, relative))
        assert relative <= 0.05, component
    # The key light lights the front, the rim light the back: the split is not a scaled copy.
    assert groups["rim"]["sss1_back"].sum() / groups["rim"]["sss1_front"].sum() > \
        groups["key"]["sss1_back"].sum() / groups["key"]["sss1_front"].sum()


def test_groups_follow_the_view_layer_and_go_away(swiss_sss):
    contract = core("contract")
    scene, cube, key, rim = lit_scene()
    prepass(samples=2)
    assert contract.light_group_name("sss1_front", "rim") in cube.data.color_attributes
    material = cube.active_material
    assert any(n.get("swiss_sss_light_groups") for n in material.node_tree.nodes)
    report = module("api").setup_passes(scene)
    aovs = {a.name for a in scene.view_layers[0].aovs}
    assert {"sss1_front_key", "sss_combined_key", "sss3_back_rim", "sss_combined_rim"} <= aovs
    # The results know their light groups: a light moved to another group makes them stale.
    assert module("api").results_not_current(scene) == []
    rim.lightgroup = "key"
    assert module("api").results_not_current(scene)
    scene.swiss_sss.light_group_passes = False
    prepass(samples=2)
    assert contract.light_group_name("sss1_front", "rim") not in cube.data.color_attributes
    assert not any(n.get("swiss_sss_light_groups") for n in material.node_tree.nodes)
    assert report["components"]


def test_a_light_group_name_too_long_is_refused_unchanged(swiss_sss):
    scene, cube, key, rim = lit_scene()
    long_name = "k" * 60
    scene.view_layers[0].lightgroups.add(name=long_name)
    key.lightgroup = long_name
    before = sorted(a.name for a in scene.view_layers[0].aovs)
    with pytest.raises(module("api").SwissSSSError, match="shorten it"):
        module("api").setup_passes(scene)
    with pytest.raises(module("api").SwissSSSError, match="shorten it"):
        prepass(samples=2)
    assert sorted(a.name for a in scene.view_layers[0].aovs) == before
    assert "sss_prepass" not in cube.data.attributes


def _render(scene, path):
    module("compat").set_multilayer_exr(scene.render.image_settings)
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    return core("exr").layers_of(core("exr").read_channels(path))


def _rgb(layers, layer, name):
    return np.stack([layers[layer][name][c] for c in "RGB"], -1)


def test_compositor_regrades_one_light_groups_sss(swiss_sss, tmp_path):
    import glob
    import os
    scene, cube, key, rim = lit_scene()
    api, recombine = module("api"), core("recombine")
    scene.swiss_sss.plain_renders = 'OFF'
    prepass()
    api.setup_passes(scene)
    components_dir = str(tmp_path / "components")
    built = api.build_compositor(scene, file_output_dir=components_dir)
    assert built["view_layers"]["ViewLayer"]["light_groups"] == ["key", "rim"]
    tree = module("compat").scene_compositor_tree(scene)
    node = next(n for n in tree.nodes if n.get("swiss_sss") == "light_groups")

    unit = _render(scene, str(tmp_path / "unit.exr"))
    layer = next(n for n in unit if n not in ("Composite", ""))
    combined, composite = _rgb(unit, layer, "Combined"), _rgb(unit, "Composite", "Combined")
    assert np.abs(composite - combined).max() <= 1e-4
    written = core("exr").layers_of(core("exr").read_channels(sorted(glob.glob(os.path.join(components_dir, "*.exr")))[-1]))[""]
    layer_of = lambda name: np.stack([written[name][c] for c in "RGB"], -1)  # noqa: E731
    on_cube = layer_of("sss_combined").sum(-1) > 0
    assert on_cube.sum() > 50
    np.testing.assert_allclose(layer_of("sss_combined_key") + layer_of("sss_combined_rim"), layer_of("sss_combined"),
                               atol=1e-5)   # every light is in a group: nothing is left ungrouped
    assert np.abs(layer_of("sss_combined_ungrouped")).max() <= 1e-5

    node.inputs[recombine.weight_socket("rim")].default_value = 0.0
    graded = _render(scene, str(tmp_path / "no_rim.exr"))
    regraded = core("regrade").regrade_file(str(tmp_path / "unit.exr"), str(tmp_path / "tool.exr"),
                                            {"@rim": (0.0, (1.0, 1.0, 1.0, 1.0))})
    assert regraded["light_groups"] == ["key", "rim"]
    tool = core("exr").layers_of(core("exr").read_channels(str(tmp_path / "tool.exr")))[""]
    np.testing.assert_allclose(np.stack([tool["Image"][c] for c in "RGB"], -1), _rgb(graded, "Composite", "Combined"),
                               atol=1e-4)
    files = sorted(glob.glob(os.path.join(components_dir, "*.exr")))
    after = core("exr").layers_of(core("exr").read_channels(files[-1]))[""]
    sss_without_rim = np.stack([after["sss_combined"][c] for c in "RGB"], -1)
    with pytest.raises(core("errors").GradeError, match="no light group 'fill'"):
        core("regrade").regrade_file(str(tmp_path / "unit.exr"), str(tmp_path / "bad.exr"),
                                     {"@fill": (0.0, (1.0, 1.0, 1.0, 1.0))})

    # The reference: the rim light switched off, the prepass and render again; its SSS in the beauty.
    rim.hide_render = True
    prepass()
    reference = _render(scene, str(tmp_path / "key_only.exr"))
    emission = _rgb(reference, layer, "Emission" if "Emission" in reference[layer] else "Emit")
    relative = np.abs(sss_without_rim - emission)[on_cube].mean() / emission[on_cube].mean()
    print("SSS with the rim group at weight 0 vs the render without the rim light: mean abs difference {:.2%}; "
          "the rim's share of the SSS {:.1%}".format(relative, 1 - sss_without_rim[on_cube].mean() /
                                                    layer_of("sss_combined")[on_cube].mean()))
    assert relative <= 0.01
    # ... and the rim light's share is well above that tolerance: the test can fail.
    assert sss_without_rim[on_cube].mean() < 0.97 * layer_of("sss_combined")[on_cube].mean()


def test_the_light_in_no_group_is_its_own_set(swiss_sss, tmp_path):
    """The rim light in no group: its SSS is sss_combined_ungrouped, regraded by @ungrouped."""
    scene, cube, key, rim = lit_scene()
    rim.lightgroup = ""
    api, regrade = module("api"), core("regrade")
    scene.swiss_sss.plain_renders = 'OFF'
    assert prepass()["objects"]["Cube"]["light_groups"] == ["key"]
    api.setup_passes(scene)
    api.build_compositor(scene, file_output_dir=str(tmp_path / "components"))
    unit = _render(scene, str(tmp_path / "unit.exr"))
    layer = next(n for n in unit if n not in ("Composite", ""))
    out = regrade.regrade(core("exr").read_passes(str(tmp_path / "unit.exr"))[1], {"@ungrouped": (0.0, (1, 1, 1, 1))})
    assert np.abs(_rgb(unit, "Composite", "Combined") - _rgb(unit, layer, "Combined")).max() <= 1e-4
    rim.hide_render = True
    prepass()
    reference = _render(scene, str(tmp_path / "key_only.exr"))
    emission = _rgb(reference, layer, "Emission" if "Emission" in reference[layer] else "Emit")
    on_cube = emission.sum(-1) > 0
    relative = np.abs(out["sss_combined"] - emission)[on_cube].mean() / emission[on_cube].mean()
    share = out["sss_combined_ungrouped"][on_cube].mean()
    print("ungrouped rim at weight 0 vs the render without it: {:.2%}".format(relative))
    assert relative <= 0.01 and share == 0.0      # weighted to 0, and the rest is the key group's
    with pytest.raises(core("errors").GradeError, match="no light group 'fill'"):
        regrade.regrade_file(str(tmp_path / "unit.exr"), str(tmp_path / "bad.exr"), {"@fill": (1, (1, 1, 1, 1))})


def test_a_light_group_named_ungrouped_is_refused(swiss_sss):
    scene, cube, key, rim = lit_scene()
    scene.view_layers[0].lightgroups.add(name="ungrouped")
    rim.lightgroup = "ungrouped"
    with pytest.raises(module("api").SwissSSSError, match="rename the light group"):
        prepass(samples=2)
