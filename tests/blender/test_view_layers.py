"""Every view layer (issue 16 item 3, docs/compositing.md §5): passes, prepass, compositor and batch.

Two S(wi)SS cubes in two collections, each excluded from the other's view layer ("Front" renders the
left cube, "Back" the right one), one sun; a third view layer that does not render is left alone.
A batch frame with the extension's real prepass: both cubes get their results (each from the view
layer that renders it), every view layer renders with its own Recombine group, the components EXR
carries both view layers' layers under ``<view layer>.<layer>``, each Image equals its view layer's
Combined at unit weights, and the regrade tool reads either view layer.
"""

import bpy
import numpy as np
import pytest

from .helpers import core, module, tiny_cycles

pytest.importorskip("OpenEXR")


def two_layer_scene():
    scene = bpy.context.scene          # the fixture's factory scene: Cube, Light, Camera
    tiny_cycles(scene, samples=4, size=32)
    cube = bpy.data.objects["Cube"]
    api = module("api")
    cubes = {}
    for name, x in (("Left", -1.6), ("Right", 1.6)):
        collection = bpy.data.collections.new(name)
        scene.collection.children.link(collection)
        obj = cube.copy()
        obj.data = cube.data.copy()
        obj.name, obj.location, obj.scale = name, (x, 0.0, 0.0), (0.8, 0.8, 0.8)
        collection.objects.link(obj)
        cubes[name] = obj
    bpy.data.objects.remove(cube)
    for obj in cubes.values():
        obj.data.materials.clear()
        api.setup_material(obj, preset="skin")
    first = scene.view_layers[0]
    first.name = "Front"
    back = scene.view_layers.new("Back")
    idle = scene.view_layers.new("Idle")
    idle.use = False
    first.layer_collection.children["Right"].exclude = True
    back.layer_collection.children["Left"].exclude = True
    return scene, cubes, first, back, idle


def test_every_view_layer_gets_prepass_passes_and_its_own_recombine(swiss_sss, tmp_path):
    scene, cubes, front, back, idle = two_layer_scene()
    prepass_scene, scene_state = module("prepass_scene"), module("scene_state")
    assert [v.name for v in module("view_layers").rendered_view_layers(scene)] == ["Front", "Back"]
    assert [(v.name, [o.name for o in objs]) for v, objs in prepass_scene.prepass_view_layers(scene)] == [
        ("Front", ["Left"]), ("Back", ["Right"])]
    assert module("compositor").wired_view_layers(scene) == [front, back]

    out = str(tmp_path / "out")
    lines = []
    report = module("batch").render_frames(scene, [1], out, name="shot", log=lines.append,
                                           prepass_options={"samples": 2, "max_samples": 3000})
    assert report["rendered"] == [1] and not report["failed"], (report["failed"], lines[-5:])
    for name, layer in (("Left", front), ("Right", back)):     # each cube's prepass saw its own view layer
        obj = cubes[name]
        assert "sss_prepass" in obj.data.attributes, name
        assert obj[core("contract").PREPASS_SCENE_PROPERTY] == scene_state.scene_fingerprint(scene, obj, layer)
    assert scene_state.results_not_current(scene) == []
    assert idle.aovs.get("sss1_front") is not None   # passes on every view layer (the idle one too)

    files = report["files"][1]
    passes_layers = core("exr").layers_of(core("exr").read_channels(files["passes"]))
    components = core("exr").layers_of(core("exr").read_channels(files["components"]))
    assert "Idle" not in passes_layers and {"Front", "Back"} <= set(passes_layers)
    assert {"Front", "Back"} <= set(components)
    for layer in ("Front", "Back"):
        _, passes = core("exr").read_passes(files["passes"], layer, passes_layers)
        on_object = passes["sss_combined"][..., :3].sum(-1) > 0
        assert on_object.sum() > 20, layer
        image = np.stack([components[layer]["Image"][c] for c in "RGB"], -1)
        combined = passes["Combined"][..., :3]
        np.testing.assert_allclose(image, combined, atol=1e-4, err_msg=layer)
        for name in core("recombine").FILE_OUTPUT_LAYERS:
            assert name in components[layer], (layer, name)
        graded = core("regrade").regrade_file(files["passes"], str(tmp_path / "graded_{}.exr".format(layer)),
                                              {"sss1_front": (2.0, (1, 1, 1, 1))}, layer)
        assert graded["view_layer"] == layer
        regraded = core("exr").layers_of(core("exr").read_channels(str(tmp_path / "graded_{}.exr".format(layer))))
        assert np.abs(np.stack([regraded[""]["Image"][c] for c in "RGB"], -1) - combined).max() > 1e-3
    # The two view layers saw different cubes: the left one is in Front only.
    front_sss = core("exr").read_passes(files["passes"], "Front", passes_layers)[1]["sss_combined"][..., :3].sum(-1)
    back_sss = core("exr").read_passes(files["passes"], "Back", passes_layers)[1]["sss_combined"][..., :3].sum(-1)
    assert (front_sss[:, :12] > 0).sum() > 10 and (front_sss[:, 20:] > 0).sum() == 0
    assert (back_sss[:, 20:] > 0).sum() > 10 and (back_sss[:, :12] > 0).sum() == 0


def test_compositor_follows_the_view_layers(swiss_sss, tmp_path):
    scene, cubes, front, back, idle = two_layer_scene()
    compositor, compat = module("compositor"), module("compat")
    module("api").setup_passes(scene)
    first = compositor.build_compositor(scene, file_output_dir=str(tmp_path))
    assert sorted(first["view_layers"]) == ["Back", "Front"]
    tree = compat.scene_compositor_tree(scene)
    ours = lambda: sorted((n.get("swiss_sss"), n.get("swiss_sss_view_layer")) for n in tree.nodes  # noqa: E731
                          if n.get("swiss_sss"))
    before = ours()
    assert ("recombine", "Back") in before and ("recombine", "Front") in before
    compositor.build_compositor(scene, file_output_dir=str(tmp_path))
    assert ours() == before and len(tree.nodes) == len(tree.nodes)
    # The scene's output shows the asked view layer's Image.
    compositor.build_compositor(scene, view_layer=back)
    _, socket = compat.scene_output_socket(tree)
    assert socket.links[0].from_node.get("swiss_sss_view_layer") == "Back"
    # A view layer that stops rendering keeps our nodes (and its grade) but leaves the File Output,
    # which goes back to one set; one that is removed loses them.
    back.use = False
    compositor.build_compositor(scene)
    assert ("recombine", "Back") in ours() and ("recombine", "Front") in ours()
    file_output = next(n for n in tree.nodes if n.get("swiss_sss") == "file_output")
    names = [i.name for i in file_output.file_output_items] if hasattr(file_output, "file_output_items") else \
        [s.name for s in file_output.layer_slots]
    assert names == list(core("recombine").FILE_OUTPUT_LAYERS)
    scene.view_layers.remove(back)
    compositor.build_compositor(scene)
    assert not any(layer == "Back" for _role, layer in ours())


def test_exact_specular_companions_per_view_layer(swiss_sss, tmp_path):
    scene, cubes, front, back, idle = two_layer_scene()
    scene.swiss_sss.exact_specular = True
    report = module("api").setup_passes(scene)
    contract = core("contract")
    assert sorted(report["specular_layers"]) == sorted(contract.specular_view_layer_name(n)
                                                        for n in ("Front", "Back", "Idle"))
    companion = scene.view_layers[contract.specular_view_layer_name("Back")]
    assert companion.layer_collection.children["Left"].exclude
    assert not scene.view_layers[contract.specular_view_layer_name("Idle")].use     # follows its view layer
    built = module("compositor").build_compositor(scene, file_output_dir=str(tmp_path))
    assert built["view_layers"]["Front"]["exact_specular"] and built["view_layers"]["Back"]["exact_specular"]
    assert [v.name for v in module("view_layers").rendered_view_layers(scene)] == ["Front", "Back"]
    tree = module("compat").scene_compositor_tree(scene)
    rl = {n.get("swiss_sss_view_layer"): n.layer for n in tree.nodes if n.get("swiss_sss") == "render_layers_specular"}
    assert rl == {"Front": contract.specular_view_layer_name("Front"), "Back": contract.specular_view_layer_name("Back")}


def test_a_refusal_in_one_view_layer_changes_nothing_in_the_others(swiss_sss):
    scene, cubes, front, back, idle = two_layer_scene()
    back.lightgroups.add(name="ungrouped")           # refused: the name of the light in no group
    bpy.data.objects["Light"].lightgroup = "ungrouped"
    with pytest.raises(module("api").SwissSSSError, match="rename the light group"):
        module("api").bake_scene(scene, samples=1, max_samples=500)
    assert "sss_prepass" not in cubes["Left"].data.attributes   # Front's object: not computed either
    assert "sss_prepass" not in cubes["Right"].data.attributes
