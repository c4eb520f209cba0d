"""The compositor recombination on real Cycles renders (4.5 and 5.3), with known SSS values.

The SSS components come from colour attributes written here (the prepass route: FLOAT_COLOR point
attributes named after the AOV contract plus ``sss_prepass`` = 1), so the passes carry known values
whatever the prepass does. Checks: unit weights give Combined back over the object; a weight of 2
on sss1_back adds that component once more; the File Output EXR holds every contract layer; the
bpy-free regrade tool gives the compositor's result; build_compositor is idempotent and keeps the
user's own compositor nodes.
"""
import glob
import os

import bpy
import numpy as np
import pytest

from .helpers import KNOWN_SSS, core, module, three_layer_scene

OpenEXR = pytest.importorskip("OpenEXR")


def render_exr(scene, path):
    """Render a still as multilayer EXR; {channel name: (H, W)} over all parts."""
    module("compat").set_multilayer_exr(scene.render.image_settings)
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    return core("exr").read_channels(path)


def stack(channels, layer):
    return np.stack([channels[layer + "." + c] for c in "RGB"], axis=-1)


def compositor_snapshot(scene):
    tree = module("compat").scene_compositor_tree(scene, create=False)
    nodes = sorted((n.name, n.bl_idname, n.get("swiss_sss")) for n in tree.nodes)
    links = sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name, l.to_socket.identifier)
                   for l in tree.links)
    group = bpy.data.node_groups[core("recombine").GROUP_NAME]
    inside = (len(group.nodes), len(group.links), [i.name for i in group.interface.items_tree])
    return nodes, links, inside, len(bpy.data.node_groups)


def test_recombination_matches_combined_and_regrades(swiss_sss, tmp_path):
    template = core("recombine")
    regrade = core("regrade")
    scene, _ = three_layer_scene()
    scene.render.film_transparent = True  # the Image must carry Combined's alpha
    assert bpy.ops.swiss_sss.setup_passes() == {'FINISHED'}
    components_dir = os.path.join(str(tmp_path), "components")
    assert bpy.ops.swiss_sss.build_compositor(file_output_dir=components_dir) == {'FINISHED'}
    channels = render_exr(scene, os.path.join(str(tmp_path), "unit.exr"))
    layer, passes = core("exr").read_passes(os.path.join(str(tmp_path), "unit.exr"))
    combined, composite = stack(channels, layer + ".Combined"), stack(channels, "Composite.Combined")
    on_object = passes["sss_combined"][..., :3].sum(axis=-1) > 0
    assert on_object.sum() > 50
    relative = np.abs(composite - combined)[on_object].sum(-1) / combined[on_object].sum(-1)
    print("recombination: mean relative error over the object {:.2e}, max abs {:.2e}".format(
        relative.mean(), np.abs(composite - combined).max()))
    assert relative.mean() <= 1e-3
    np.testing.assert_array_equal(channels["Composite.Combined.A"], channels[layer + ".Combined.A"])
    assert channels[layer + ".Combined.A"].min() < 0.5  # the sky is transparent
    # The SSS components carry the known attribute values × weight (AOVs), seen through the speculars.
    aov = stack(channels, layer + ".sss1_back")
    np.testing.assert_allclose(aov[16, 16], 0.25 * np.array(KNOWN_SSS["sss1_back"]), atol=1e-6)

    files = glob.glob(os.path.join(components_dir, "*.exr"))
    assert len(files) == 1, files
    written = core("exr").layers_of(core("exr").read_channels(files[0]))[""]
    for name in template.FILE_OUTPUT_LAYERS:
        assert name in written and {"R", "G", "B"} <= set(written[name]), (name, sorted(written))
    for name in ("sss1_front", "sss1_back", "sss1_single", "sss2_front", "sss3_back", "sss_combined", "diffuse"):
        assert np.abs(np.stack([written[name][c] for c in "RGB"], -1)).max() > 0, name

    unit = regrade.regrade(passes)
    regrade_error = np.abs(unit["Image"][..., :3] - composite).max()
    np.testing.assert_array_equal(unit["Image"][..., 3], channels["Composite.Combined.A"])
    assert regrade_error <= 1e-4
    layer_of = lambda name: np.stack([written[name][c] for c in "RGB"], -1)  # noqa: E731
    for name in ("sss1_back", "sss_combined", "diffuse", "specular", "specular1", "specular2", "rest"):
        np.testing.assert_allclose(unit[name], layer_of(name), atol=1e-6, err_msg=name)
    # On the cube the two glossy layers share out the specular; elsewhere it is other objects' glossy.
    split = layer_of("specular1") + layer_of("specular2")
    assert np.all(split <= layer_of("specular") + 1e-6)
    np.testing.assert_allclose(split[16, 16], layer_of("specular")[16, 16], rtol=1e-5)
    assert layer_of("specular1")[16, 16].min() > 0 and layer_of("specular2")[16, 16].min() > 0

    group_node = next(n for n in module("compat").scene_compositor_tree(scene).nodes
                      if n.get("swiss_sss") == "recombine")
    group_node.inputs[template.weight_socket("sss1_back")].default_value = 2.0
    channels2 = render_exr(scene, os.path.join(str(tmp_path), "back2.exr"))
    composite2 = stack(channels2, "Composite.Combined")
    emission = stack(channels, layer + "." + ("Emission" if "Emission" in {
        core("exr").split_name(k)[1] for k in channels} else "Emit"))
    sss_combined = stack(channels, layer + ".sss_combined")
    transmitted = np.divide(emission, sss_combined, out=np.zeros_like(emission), where=sss_combined != 0)
    np.testing.assert_allclose(composite2 - composite, aov * transmitted, atol=2e-6)
    assert (aov * transmitted).max() > 0.05
    _, passes2 = core("exr").read_passes(os.path.join(str(tmp_path), "back2.exr"))
    graded = regrade.regrade(passes2, {"sss1_back": (2.0, (1.0, 1.0, 1.0, 1.0))})
    regrade_error2 = np.abs(graded["Image"][..., :3] - composite2).max()
    print("regrade vs compositor: {:.2e} (unit), {:.2e} (sss1_back x2)".format(regrade_error, regrade_error2))
    assert regrade_error2 <= 1e-4


def test_setup_and_build_twice_give_the_same_tree_and_keep_user_nodes(swiss_sss, tmp_path):
    scene, _ = three_layer_scene()
    compat = module("compat")
    tree = compat.scene_compositor_tree(scene)
    user_rgb = tree.nodes.new("CompositorNodeRGB")
    user_rgb.name = "user colour"
    user_blur = tree.nodes.new("CompositorNodeBlur")
    user_blur.name = "user blur"
    tree.links.new(user_rgb.outputs[0], user_blur.inputs[0])
    bpy.context.view_layer.use_pass_z = True
    for _ in range(2):
        bpy.ops.swiss_sss.setup_passes()
        bpy.ops.swiss_sss.build_compositor(file_output_dir=str(tmp_path))
        if _ == 0:
            first = compositor_snapshot(scene)
    assert compositor_snapshot(scene) == first
    assert tree.nodes.get("user colour") and tree.nodes.get("user blur")
    assert any(l.from_node == user_rgb and l.to_node == user_blur for l in tree.links)
    assert bpy.context.view_layer.use_pass_z
    out_node, out_socket = compat.scene_output_socket(tree)
    assert out_socket.links[0].from_node.get("swiss_sss") == "recombine"
    assert sum(1 for n in tree.nodes if n.get("swiss_sss")) == 3


def test_deleted_nodes_of_ours_are_rebuilt(swiss_sss, tmp_path):
    three_layer_scene()
    scene = bpy.context.scene
    bpy.ops.swiss_sss.setup_passes()
    bpy.ops.swiss_sss.build_compositor(file_output_dir=str(tmp_path))
    first = compositor_snapshot(scene)
    tree = module("compat").scene_compositor_tree(scene)
    for role in ("render_layers", "file_output"):
        tree.nodes.remove(next(n for n in tree.nodes if n.get("swiss_sss") == role))
    bpy.ops.swiss_sss.build_compositor()
    nodes, links, inside, groups = compositor_snapshot(scene)
    assert sorted((n[1], str(n[2])) for n in nodes) == sorted((n[1], str(n[2])) for n in first[0])
    assert len(links) == len(first[1]) and inside == first[2] and groups == first[3]
    file_output = next(n for n in tree.nodes if n.get("swiss_sss") == "file_output")
    assert module("compat").file_output_directory(file_output).startswith("//")  # a new node: the default
