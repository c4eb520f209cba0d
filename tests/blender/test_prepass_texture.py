"""Texture-driven scatter colour (issue 13 item 3): a layer's Scatter Map with its Pre-Scatter share.

A plane under a sun (uniform light), its SSS1 Scatter Map a hard red/white edge at x = 0 (a
procedural texture on Object coordinates). With the map's ratio m = T / C to the colour C that the
layer's profile gives a flat region, and pre = Pre-Scatter, the prepass gathers m^pre × E and the
node group multiplies the exit by m^(1 − pre). Closed form (``prepass_math.edge_response``, the
profile integrated over a half-plane): V(x) = E/π [m_red^pre edge(−x) + m_white^pre edge(x)] ×
m(x)^(1 − pre). So pre = 1 bleeds the colour along the profile, pre = 0 is a hard edge, and far from
the edge every split renders T × E/π (the artist colour is what a flat region renders).
"""
import math
import os

import bpy
import numpy as np
import pytest

from .helpers import MFP, SUN, add_camera, add_sun, core, empty_scene, module, rd_total

OpenEXR = pytest.importorskip("OpenEXR")
SIZE = 0.3
COLOUR = (0.8, 0.8, 0.8)
RED, WHITE = (0.8, 0.25, 0.15), (0.8, 0.8, 0.8)


def textured_plane(pre):
    api = module("api")
    scene = empty_scene()
    add_camera((0.0, 0.0, 0.3))
    add_sun()
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=64, y_subdivisions=64, size=SIZE)
    plane = bpy.context.active_object
    plane.name = "Plane"
    sss1 = {"model": "DIPOLE", "scatter_color": COLOUR, "scatter_radius": (1.0, 1.0, 1.0), "radius_scale": MFP,
            "weight": 1.0, "back_weight": 0.0, "single_weight": 0.0, "pre_scatter": pre}
    # Oblique Light off: the references are the normal-beam formulas (docs/prepass.md §5)
    material = api.setup_material(plane, settings={"sss1": sss1, "specular1": {"weight": 0.0}, "oblique_light": False},
                                  allow_shared=True)
    api.configure(material, {"illumination_source": "MANUAL", "illumination_density": 2.0})
    api.bake_profiles(material)
    tree = material.node_tree
    coordinates = tree.nodes.new("ShaderNodeTexCoord")
    split = tree.nodes.new("ShaderNodeSeparateXYZ")
    step = tree.nodes.new("ShaderNodeMath")
    step.operation = 'GREATER_THAN'
    step.inputs[1].default_value = 0.0
    mix = tree.nodes.new("ShaderNodeMix")
    mix.data_type = 'RGBA'
    mix.inputs[6].default_value = RED + (1.0,)
    mix.inputs[7].default_value = WHITE + (1.0,)
    tree.links.new(coordinates.outputs["Object"], split.inputs[0])
    tree.links.new(split.outputs[0], step.inputs[0])
    tree.links.new(step.outputs[0], mix.inputs[0])
    group = api.group_nodes(material)[0]
    tree.links.new(mix.outputs[2], group.inputs["SSS1 Scatter Map"])
    return scene, plane, material


def expected(material, x, pre):
    _total, profiles, (model, sigma_a, sigma_s_prime, eta) = rd_total(material)
    rd = lambda r: profiles.rd(model, r, sigma_a, sigma_s_prime, eta)
    total = np.asarray(profiles.rd_total(model, sigma_a, sigma_s_prime, eta), float)
    m_red, m_white = np.array(RED) / total, np.array(WHITE) / total
    edge = lambda s: core("prepass_math").edge_response(rd, 60 * MFP, s)
    # the red strip [-SIZE/2, 0] and the white strip [0, SIZE/2], each the difference of two half-planes
    red, white = edge(x + SIZE / 2) - edge(x), edge(x) - edge(x - SIZE / 2)
    gathered = SUN / math.pi * (m_red ** pre * red + m_white ** pre * white)
    exit_factor = np.where((x > 0)[:, None], m_white, m_red) ** (1.0 - pre)
    return gathered, gathered * exit_factor, SUN / math.pi * total


def render_row(scene, path):
    aov = bpy.context.view_layer.aovs.add()
    aov.name, aov.type = "sss1_front", 'COLOR'
    scene.cycles.samples = 1
    scene.cycles.filter_width = 0.01
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):
        settings.media_type = 'MULTI_LAYER_IMAGE'
    settings.file_format = 'OPEN_EXR_MULTILAYER'
    settings.color_depth = '32'
    scene.render.resolution_x = scene.render.resolution_y = 64
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    with OpenEXR.File(path, separate_channels=True) as exr:
        channels = {n: np.array(c.pixels) for p in exr.parts for n, c in p.channels.items()}
    image = np.stack([channels["ViewLayer.sss1_front.{}".format(c)] for c in "RGB"], axis=-1)
    width = 2 * scene.camera.location.z * math.tan(scene.camera.data.angle / 2)
    x = (np.arange(64) + 0.5) / 64 * width - width / 2
    return x, image[32]


def vertex_row(plane):
    co = np.array([v.co[:] for v in plane.data.vertices])
    data = plane.data.color_attributes["sss1_front"].data
    values = np.empty(len(data) * 4, np.float32)
    data.foreach_get("color", values)
    row = np.abs(co[:, 1] - co[np.argmin(np.abs(co[:, 1])), 1]) < 1e-9
    order = np.argsort(co[row, 0])
    return co[row, 0][order], values.reshape(-1, 4)[row, :3][order]


@pytest.mark.parametrize("pre", [1.0, 0.5, 0.0])
def test_the_scatter_map_bleeds_before_the_gather_and_tints_after(swiss_sss, tmp_path, pre):
    prepass = module("prepass")
    scene, plane, material = textured_plane(pre)
    prepass.bake_prepass(objects=[plane], samples=1, write_cache_files=False)
    x, values = vertex_row(plane)
    gathered, _rendered, plateau = expected(material, x, pre)
    near = np.abs(x) < SIZE / 2 - 2 * MFP        # the border vertices carry half the area (a rim)
    error = np.max(np.abs(values[near] - gathered[near]) / plateau, axis=0)
    print("pre", pre, "prepass vs closed form / plateau", error)
    assert np.all(error < 0.03)
    px, row = render_row(scene, os.path.join(str(tmp_path), "pre{}.exr".format(pre)))
    _gathered, rendered, plateau = expected(material, px, pre)
    pixel = px[1] - px[0]
    keep = (np.abs(px) < 8 * MFP) & (np.abs(px) > pixel)       # the pixel across the edge straddles it
    error = np.max(np.abs(row[keep] - rendered[keep]) / plateau, axis=0)
    print("pre", pre, "render vs closed form / plateau", error)
    assert np.all(error < 0.04)
    everywhere = np.abs(px) > pixel
    error = np.max(np.abs(row[everywhere] - rendered[everywhere]) / plateau, axis=0)
    print("pre", pre, "whole row vs closed form / plateau", error)
    assert np.all(error < 0.04)

    # one mean free path into the white side, blue: the bleed of pre-scatter against the hard edge
    one = np.argmin(np.abs(px - MFP))
    hard = WHITE[2] * SUN / math.pi
    print("pre", pre, "blue 1 mfp into the white side / hard edge", row[one, 2] / hard)
    if pre == 1.0:
        assert row[one, 2] / hard < 0.9
    if pre == 0.0:
        assert abs(row[one, 2] / hard - 1.0) < 0.02


def test_pre_scatter_and_the_maps_texture_make_the_prepass_stale(swiss_sss, tmp_path):
    """The split and the texture feeding a pre-scatter map change what is gathered: the stale state
    and the cache key see both (a cache made with another texture is not reused)."""
    prepass, scene_state, api = module("prepass"), module("scene_state"), module("api")
    scene, plane, material = textured_plane(0.5)
    prepass.bake_prepass(objects=[plane], samples=1, use_cache=True, cache_dir=str(tmp_path))
    assert scene_state.prepass_state(material, scene=scene) == "DONE"
    mix = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeMix")
    mix.inputs[6].default_value = (0.2, 0.8, 0.2, 1.0)                    # green instead of red
    assert scene_state.prepass_state(material, scene=scene) == "STALE"
    assert scene_state.results_not_current(scene)
    report = prepass.bake_prepass(objects=[plane], samples=1, use_cache=True, cache_dir=str(tmp_path))
    assert not report["objects"]["Plane"].get("from_cache")                # computed again, not the red cache
    assert scene_state.prepass_state(material, scene=scene) == "DONE"
    api.configure(material, {"sss1": {"pre_scatter": 0.2}})
    assert scene_state.prepass_state(material, scene=scene) == "STALE"
    api.configure(material, {"sss1": {"pre_scatter": 0.0}})               # post only: the texture no longer counts
    prepass.bake_prepass(objects=[plane], samples=1, write_cache_files=False)
    mix.inputs[6].default_value = (0.9, 0.1, 0.1, 1.0)
    assert scene_state.prepass_state(material, scene=scene) == "DONE"


def test_an_unlinked_scatter_map_changes_nothing(swiss_sss):
    """Without a texture the map input holds the reference colour: the ratio is 1 at any split."""
    api = module("api")
    scene, plane, material = textured_plane(0.3)
    group = api.group_nodes(material)[0]
    for link in list(group.inputs["SSS1 Scatter Map"].links):
        material.node_tree.links.remove(link)
    api.sync(material)
    assert tuple(group.inputs["SSS1 Scatter Map"].default_value)[:3] == \
        tuple(group.inputs["SSS1 Map Reference"].default_value)[:3]
    assert module("scatter_maps").scatter_maps(material, api.read_settings(material)) == {}


def test_a_flat_region_renders_the_maps_colour_at_every_split(swiss_sss, tmp_path):
    """A uniform map T over the whole plane: the render is T / C times the render without a map,
    whatever Pre-Scatter is (the albedo inversion stays that of the layer's colour C)."""
    prepass, api = module("prepass"), module("api")
    rows = {}
    for pre in (None, 0.0, 0.5, 1.0):
        scene, plane, material = textured_plane(0.5 if pre is None else pre)
        group = api.group_nodes(material)[0]
        socket = group.inputs["SSS1 Scatter Map"]
        for link in list(socket.links):
            material.node_tree.links.remove(link)
        if pre is not None:
            rgb = material.node_tree.nodes.new("ShaderNodeRGB")
            rgb.outputs[0].default_value = RED + (1.0,)
            material.node_tree.links.new(rgb.outputs[0], socket)
        prepass.bake_prepass(objects=[plane], samples=1, write_cache_files=False)
        rows[pre] = render_row(scene, os.path.join(str(tmp_path), "flat{}.exr".format(pre)))[1]
    _total, profiles, (model, sigma_a, sigma_s_prime, eta) = rd_total(material)
    reference = np.asarray(profiles.rd_total(model, sigma_a, sigma_s_prime, eta), float)
    for pre in (0.0, 0.5, 1.0):
        ratio = rows[pre] / rows[None]
        print("pre", pre, "flat map / no map", ratio.mean(axis=0), "T / C", np.array(RED) / reference)
        assert np.all(np.abs(ratio / (np.array(RED) / reference) - 1.0) < 0.01)
