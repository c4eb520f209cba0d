"""AOV Output nodes inside the generated group write the contract passes (measured, not assumed)."""
import os

import bpy
import numpy as np
import pytest
from .helpers import module, render_layers


OpenEXR = pytest.importorskip("OpenEXR")


def test_aovs_inside_the_group_carry_the_weighted_components(swiss_sss, tmp_path):
    api, nodes = module("api"), module("nodes")
    scene = bpy.context.scene
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    scene.cycles.samples = 2
    scene.render.resolution_x = scene.render.resolution_y = 32
    cube = bpy.data.objects["Cube"]
    # Oblique Light off: a Lambertian exit, each AOV its attribute x its weight whatever the view
    # (the exit shapes: tests/blender/test_oblique_light.py)
    material = api.setup_material(cube, preset="skin", settings={"sss1": {"weight": 0.5, "back_weight": 0.25},
                                                                 "oblique_light": False})
    scene.swiss_sss.plain_renders = 'OFF'        # the results below are written by hand: render them
    mesh = cube.data
    values = {"sss1_front": (0.25, 0.5, 1.0), "sss1_back": (0.4, 0.2, 0.1)}
    for name, colour in values.items():
        attribute = mesh.color_attributes.new(name, 'FLOAT_COLOR', 'POINT')
        attribute.data.foreach_set("color", np.tile(colour + (1.0,), len(attribute.data)).astype(np.float32))
    flag = mesh.attributes.new(nodes.PREPASS_FLAG, 'FLOAT', 'POINT')
    flag.data.foreach_set("value", np.ones(len(flag.data), np.float32))
    for name in nodes.AOV_NAMES:
        aov = bpy.context.view_layer.aovs.add()
        aov.name, aov.type = name, 'COLOR'
    channels = render_layers(scene, os.path.join(str(tmp_path), "aov.exr"))

    def centre(name):
        return np.array([channels["ViewLayer.{}.{}".format(name, c)][16, 16] for c in "RGB"])

    np.testing.assert_allclose(centre("sss1_front"), 0.5 * np.array(values["sss1_front"]), atol=1e-6)
    np.testing.assert_allclose(centre("sss1_back"), 0.25 * np.array(values["sss1_back"]), atol=1e-6)
    np.testing.assert_allclose(centre("sss2_front"), 0.0, atol=1e-7)  # no prepass result: black
    np.testing.assert_allclose(centre("sss_combined"), centre("sss1_front") + centre("sss1_back"), atol=1e-6)
    specular = centre("specular1")
    assert np.all(specular > 0) and np.all(specular < material.swiss_sss.specular1.weight)
    for name, pixels in channels.items():
        assert np.all(np.isfinite(pixels)) and np.all(pixels >= 0), name
