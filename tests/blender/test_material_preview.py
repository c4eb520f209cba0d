"""Live preview through Cycles' Random Walk: rendered reflectance and mean scatter distance of the
fitted node against the baked profile (the measurement behind profiles/preview_fit.py)."""
import os
import tempfile

import bpy
import numpy as np
import pytest
from .helpers import module


@pytest.fixture
def api(swiss_sss):
    return module("api")


def _render(scene, size, samples):
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.image_settings.file_format = 'OPEN_EXR'
    scene.render.image_settings.color_depth = '32'
    scene.render.filepath = os.path.join(tempfile.mkdtemp(prefix="swiss_preview_"), "frame.exr")
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(scene.render.filepath, check_existing=False)
    pixels = np.empty(size * size * 4, np.float32)
    image.pixels.foreach_get(pixels)
    bpy.data.images.remove(image)
    return pixels.reshape(size, size, 4)[..., :3]


def _slab_scene(width):
    """A 2-unit thick slab seen from above by an orthographic camera `width` units wide."""
    scene = bpy.context.scene
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    bpy.ops.mesh.primitive_cube_add(size=2.0, location=(0.0, 0.0, -1.0))
    slab = bpy.context.active_object
    slab.scale = (50.0, 50.0, 1.0)
    bpy.ops.object.camera_add(location=(0.0, 0.0, 5.0))
    camera = bpy.context.active_object
    camera.data.type = 'ORTHO'
    camera.data.ortho_scale = width
    scene.camera = camera
    return scene, slab


def _world(scene, strength):
    module("compat").ensure_node_tree(scene.world)  # use_nodes on 4.5; deprecated (always on) on 5.x
    background = next(n for n in scene.world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    background.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    background.inputs["Strength"].default_value = strength


def _preview_material(api, slab, colour, radius_scale):
    material = api.setup_material(slab, preset="marble", settings={
        "live_preview": True, "specular1": {"weight": 0.0},
        "sss1": {"scatter_color": colour, "scatter_radius": (1.0, 1.0, 1.0), "radius_scale": radius_scale}})
    api.bake_profiles(material)
    assert api.preview_parameters(material, api.read_settings(material), "sss1")[2] == "fit"
    return material


def test_preview_renders_the_profile_total_reflectance(api):
    scene, slab = _slab_scene(0.5)
    _world(scene, 1.0)  # uniform white light: a slab's radiance equals its total reflectance
    material = _preview_material(api, slab, (0.8, 0.5, 0.2), 0.01)
    total = np.array(material.swiss_sss.lut_sss1["total"])
    rendered = _render(scene, 16, 64).reshape(-1, 3).mean(axis=0)
    print("total", total, "rendered", rendered)
    np.testing.assert_allclose(rendered, total, rtol=0.03)


def test_preview_mean_scatter_distance_matches_the_profile(api):
    scene, slab = _slab_scene(0.6)
    _world(scene, 0.0)
    bpy.ops.object.light_add(type='SPOT', location=(0.0, 0.0, 1.0))
    spot = bpy.context.active_object
    spot.data.spot_size, spot.data.spot_blend, spot.data.shadow_soft_size = 0.004, 0.0, 0.0
    spot.data.energy = 1000.0
    material = _preview_material(api, slab, (0.5, 0.5, 0.5), 0.02)
    wanted = np.array(material.swiss_sss.lut_sss1["mean_distance"])
    size = 96
    exitance = _render(scene, size, 32)[..., 0]
    x = (np.arange(size) + 0.5) / size * 0.6 - 0.3
    radius = np.hypot(x[None, :], x[:, None])
    measured = float((radius * exitance).sum() / exitance.sum())
    print("mean distance: profile", wanted[0], "rendered", measured)
    assert measured == pytest.approx(wanted[0], rel=0.15)
