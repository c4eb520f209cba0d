"""Exact specular passes (issue 16 item 1, docs/compositing.md §3a) on real Cycles renders.

Two specular layers of very different roughness on the factory cube (the known-SSS scene of the
recombination test). References independent of the companion view layer's muting: specular 1's
light is the glossy pass of a render with specular 2's weight 0 (specular 1 is the top layer, so
its light does not change); specular 2's light is the glossy pass of a render with specular 1's
weight 0, × (1 − F1·w1) per pixel (the AOV specular1 with a white colour). Tolerances: 4 σ of
the mean over the cube, σ from seed pairs of each render (pixel-wise differences).
"""
import os

import bpy
import numpy as np
import pytest

from .helpers import core, module, three_layer_scene

OpenEXR = pytest.importorskip("OpenEXR")

SIZE, SAMPLES = 40, 32
SPECULARS = {"specular1": {"color": (1.0, 1.0, 1.0), "weight": 0.9, "glossiness": 0.35, "ior": 1.6},
             "specular2": {"color": (1.0, 1.0, 1.0), "weight": 1.0, "glossiness": 0.97, "ior": 1.8}}


def _scene():
    scene, cube = three_layer_scene()
    module("api").configure(cube.active_material, SPECULARS)
    scene.render.resolution_x = scene.render.resolution_y = SIZE
    scene.cycles.samples = SAMPLES
    return scene, cube


def _render(scene, path, seed):
    scene.cycles.seed = seed
    module("compat").set_multilayer_exr(scene.render.image_settings)
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    return core("exr").layers_of(core("exr").read_channels(path))


def _rgb(layers, layer, name):
    return np.stack([layers[layer][core("exr").SHORT_NAMES.get(name, name)][c] for c in "RGB"], -1)


def _glossy(layers, layer):
    return (_rgb(layers, layer, "GlossDir") + _rgb(layers, layer, "GlossInd")) * _rgb(layers, layer, "GlossCol")


def _mean_and_sigma(image_a, image_b, mask):
    """Mean over the mask of the pair's average, and σ of that mean from the pair's difference."""
    a, b = image_a[mask].mean(-1), image_b[mask].mean(-1)
    return 0.5 * (a.mean() + b.mean()), np.std(a - b) / 2.0 / np.sqrt(mask.sum())


def _error_over_noise(pair, reference, mask):
    """Mean squared pixel difference between the seed-pair averages, over the variance the two
    renders' noise alone gives it (estimated from each pair's difference): about 1 when the images
    agree up to noise."""
    got, truth = 0.5 * (pair[0] + pair[1]), 0.5 * (reference[0] + reference[1])
    error = ((got - truth)[mask] ** 2).mean()
    noise = (((pair[0] - pair[1]) ** 2 + (reference[0] - reference[1]) ** 2)[mask] / 4.0).mean()
    return float(error / noise)


def test_exact_specular_layers_match_renders_of_each_layer(swiss_sss, tmp_path):
    regrade = core("regrade")
    contract = core("contract")
    scene, cube = _scene()
    scene.swiss_sss.exact_specular = True
    report = module("api").setup_passes(scene)
    companion_name = contract.specular_view_layer_name(scene.view_layers[0].name)
    assert report["specular_layers"] == [companion_name]
    companion = scene.view_layers[companion_name]
    assert companion[contract.SPECULAR_MUTE_ATTRIBUTE] == 1.0 and companion.use_pass_glossy_direct
    assert module("api").build_compositor(scene, file_output_dir=str(tmp_path / "components"))["exact_specular"]

    runs = [_render(scene, str(tmp_path / "exact{}.exr".format(seed)), seed) for seed in (7, 8)]
    main = scene.view_layers[0].name
    mask = np.ones((SIZE, SIZE), bool)       # pixels wholly on the cube: the glossy colour is all ours
    for layers in runs:
        gloss, ours = _rgb(layers, main, "GlossCol"), _rgb(layers, main, "specular1") + _rgb(layers, main, "specular2")
        mask &= (gloss.min(-1) > 0) & (ours.min(-1) >= gloss.max(-1))
    assert mask.sum() > 100
    outputs = []
    for seed, layers in zip((7, 8), runs):
        passes = core("exr").read_passes(str(tmp_path / "exact{}.exr".format(seed)))[1]
        specular_passes = core("exr").read_passes(str(tmp_path / "exact{}.exr".format(seed)), companion_name)[1]
        exact = regrade.regrade(passes, None, specular_passes)
        split = regrade.regrade(passes, None, None)
        outputs.append((exact, split, passes))
    # The compositor wrote the same exact layers as the regrade tool (last render: seed 8).
    files = sorted(os.listdir(str(tmp_path / "components")))
    written = core("exr").layers_of(core("exr").read_channels(str(tmp_path / "components" / files[-1])))[""]
    for name in ("specular1", "specular2", "specular", "Image"):
        np.testing.assert_allclose(outputs[1][0][name][..., :3], np.stack([written[name][c] for c in "RGB"], -1),
                                   atol=1e-5, err_msg=name)

    # On the cube the two layers sum to the beauty's glossy; unit weights give Combined back.
    for exact, _split, passes in outputs:
        np.testing.assert_allclose((exact["specular1"] + exact["specular2"])[mask], exact["specular"][mask],
                                   rtol=1e-5, atol=1e-7)
        assert np.abs(exact["Check"]).max() <= 1e-5

    # A weight on one layer adds that layer's light once more, in the compositor and the tool.
    passes8, specular8 = outputs[1][2], core("exr").read_passes(str(tmp_path / "exact8.exr"), companion_name)[1]
    graded = regrade.regrade(passes8, {"specular1": (2.0, (1.0, 1.0, 1.0, 1.0))}, specular8)
    np.testing.assert_allclose(graded["Image"][..., :3] - outputs[1][0]["Image"][..., :3], outputs[1][0]["specular1"],
                               atol=1e-6)
    tree = module("compat").scene_compositor_tree(scene)
    group = next(n for n in tree.nodes if n.get("swiss_sss") == "recombine")
    group.inputs[core("recombine").weight_socket("specular1")].default_value = 2.0
    _render(scene, str(tmp_path / "weighted8.exr"), 8)
    group.inputs[core("recombine").weight_socket("specular1")].default_value = 1.0
    composited = _rgb(core("exr").layers_of(core("exr").read_channels(str(tmp_path / "weighted8.exr"))), "Composite",
                      "Combined")
    np.testing.assert_allclose(composited, graded["Image"][..., :3], atol=1e-5)

    # References: each layer alone, with the other's weight 0 (two seeds each).
    material = cube.active_material
    aov_specular1 = 0.5 * (outputs[0][2]["specular1"][..., :3] + outputs[1][2]["specular1"][..., :3])
    module("api").configure(material, {"specular2": {"weight": 0.0}})
    reference1 = [_glossy(_render(scene, str(tmp_path / "only1_{}.exr".format(s)), s), main) for s in (7, 8)]
    module("api").configure(material, {"specular2": {"weight": 1.0}, "specular1": {"weight": 0.0}})
    reference2 = [(1.0 - aov_specular1) * _glossy(_render(scene, str(tmp_path / "only2_{}.exr".format(s)), s), main)
                  for s in (7, 8)]
    for key, reference in (("specular1", reference1), ("specular2", reference2)):
        truth, truth_sigma = _mean_and_sigma(reference[0], reference[1], mask)
        got, got_sigma = _mean_and_sigma(outputs[0][0][key], outputs[1][0][key], mask)
        tolerance = 4.0 * np.hypot(truth_sigma, got_sigma)
        exact_ratio = _error_over_noise([o[0][key] for o in outputs], reference, mask)
        split_ratio = _error_over_noise([o[1][key] for o in outputs], reference, mask)
        split, _ = _mean_and_sigma(outputs[0][1][key], outputs[1][1][key], mask)
        print("{}: mean reference {:.5f} ± {:.5f}, exact {:.5f} ± {:.5f}, split {:.5f}; pixel error / noise: "
              "exact {:.2f}, split {:.2f}".format(key, truth, truth_sigma, got, got_sigma, split, exact_ratio,
                                                  split_ratio))
        assert abs(got - truth) <= tolerance, key
        assert exact_ratio <= 1.5, key                # per pixel, the exact layer is the reference up to noise
        assert split_ratio > 3.0, key                 # the split is not: the test can fail


def test_exact_specular_off_removes_the_companion_and_keeps_other_layers(swiss_sss, tmp_path):
    contract = core("contract")
    scene, _ = _scene()
    artist = scene.view_layers.new("Artist Layer")
    scene.swiss_sss.exact_specular = True
    module("api").setup_passes(scene)
    names = {v.name for v in scene.view_layers}
    assert {contract.specular_view_layer_name(n) for n in ("ViewLayer", "Artist Layer")} <= names
    module("api").build_compositor(scene, file_output_dir=str(tmp_path))
    tree = module("compat").scene_compositor_tree(scene)
    assert any(n.get("swiss_sss") == "render_layers_specular" for n in tree.nodes)
    # The companion follows its view layer's collection exclusion.
    collection = bpy.data.collections.new("Props")
    scene.collection.children.link(collection)
    scene.view_layers[0].layer_collection.children["Props"].exclude = True
    module("api").setup_passes(scene)
    companion = scene.view_layers[contract.specular_view_layer_name(scene.view_layers[0].name)]
    assert companion.layer_collection.children["Props"].exclude

    scene.swiss_sss.exact_specular = False
    report = module("api").setup_passes(scene)
    assert sorted(report["specular_layers_removed"]) == sorted(
        contract.specular_view_layer_name(n) for n in ("ViewLayer", "Artist Layer"))
    assert {v.name for v in scene.view_layers} == {"ViewLayer", "Artist Layer"} and artist.name == "Artist Layer"
    assert not module("api").build_compositor(scene, file_output_dir=str(tmp_path))["exact_specular"]
    assert not any(n.get("swiss_sss") == "render_layers_specular" for n in tree.nodes)
    group = next(n for n in tree.nodes if n.get("swiss_sss") == "recombine")
    assert group.inputs[core("recombine").EXACT_SPECULAR_INPUT].default_value == 0.0


def test_a_view_layer_taking_the_companion_name_is_refused_unchanged(swiss_sss):
    contract = core("contract")
    scene, _ = _scene()
    squatter = scene.view_layers.new(contract.specular_view_layer_name(scene.view_layers[0].name))
    scene.swiss_sss.exact_specular = True
    before = [(v.name, v.use_pass_emit, len(v.aovs)) for v in scene.view_layers]
    with pytest.raises(module("api").SwissSSSError, match="rename it"):
        module("api").setup_passes(scene)
    assert [(v.name, v.use_pass_emit, len(v.aovs)) for v in scene.view_layers] == before
    assert squatter.get(contract.SPECULAR_VIEW_LAYER_KEY) is None


def test_command_line_exact_specular_renders_the_companion_and_regrades(swiss_sss, tmp_path):
    cli, regrade = module("cli"), core("regrade")
    scene, cube = _scene()
    scene.cycles.samples = 4
    blend = str(tmp_path / "shot.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    out = str(tmp_path / "out")
    with pytest.raises(cli.UsageError, match="not with --no-setup"):
        cli.parse_args([blend, "--out", out, "--exact-specular", "--no-setup"])
    assert cli.main([blend, "--out", out, "--frames", "1", "--no-prepass", "--exact-specular"]) == 0
    passes_file = next(os.path.join(out, f) for f in os.listdir(out) if f.endswith("_0001.exr"))
    layers = core("exr").layers_of(core("exr").read_channels(passes_file))
    companion = core("contract").specular_view_layer_name("ViewLayer")
    assert companion in layers and "GlossDir" in layers[companion]
    report = regrade.regrade_file(passes_file, str(tmp_path / "graded.exr"), {"specular2": (0.0, (1, 1, 1, 1))})
    assert report["view_layer"] == "ViewLayer" and report["exact_specular"]
