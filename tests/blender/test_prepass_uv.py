"""UV route (docs/prepass.md §6): a coarse quad with a UV map, half-shadowed under a sun, renders the
SSS edge response from its prepass images, not the linear interpolation of its 4 vertices."""
import math
import os

import bpy
import numpy as np
from .helpers import MFP, SUN, add_camera, add_sun, core, empty_scene, module, rd_total, render_aov, swiss


OpenEXR = __import__("pytest").importorskip("OpenEXR")
SIZE = 0.3
EDGE = SIZE / 128   # Manual density 2 / mfp: the quad is refined 6 times (samples every SIZE / 64), edge between two


def half_shadowed(cuts):
    scene = empty_scene()
    add_camera((0.0, 0.0, 0.3))
    add_sun()
    if cuts:
        bpy.ops.mesh.primitive_grid_add(x_subdivisions=cuts, y_subdivisions=cuts, size=SIZE)
    else:
        bpy.ops.mesh.primitive_plane_add(size=SIZE)
    plane = bpy.context.active_object
    plane.name = "Plane"
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(EDGE - 0.5, 0.0, 0.2))   # shadows x < EDGE
    occluder = bpy.context.active_object
    occluder.visible_camera = False
    black = bpy.data.materials.new("Black")
    module("compat").ensure_node_tree(black)
    bsdf = next(n for n in black.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    bsdf.inputs["Base Color"].default_value = (0, 0, 0, 1)
    occluder.data.materials.append(black)
    material = swiss(plane, "DIPOLE", albedo=(0.8, 0.8, 0.8))
    module("api").configure(material, {"illumination_source": "MANUAL", "illumination_density": 2.0})
    return scene, plane, material


def test_a_coarse_quad_renders_the_shadow_edge_from_its_images(swiss_sss, tmp_path):
    prepass, pm, nodes = module("prepass"), core("prepass_math"), module("nodes")
    scene, plane, material = half_shadowed(0)
    report = prepass.bake_prepass(objects=[plane], samples=1, write_cache_files=False)
    info = report["objects"]["Plane"]
    print("uv route", {k: info.get(k) for k in ("route", "uv_size", "texels", "samples", "spacing", "mesh_spacing", "gather_s", "images")})
    assert info["route"] == "uv texture" and info["uv_size"] >= 32
    assert plane.data.attributes[nodes.UV_ROUTE_FLAG].data[0].value == 1.0
    image = bpy.data.images[info["images"]["sss1_front"]]
    assert image.packed_file is not None and image.colorspace_settings.name == 'Non-Color'
    coarse = render_aov(scene, os.path.join(str(tmp_path), "coarse.exr"))
    row = coarse[16]                                       # the image row through y = 0
    camera = scene.camera
    width = 2 * 0.3 * math.tan(camera.data.angle / 2)
    x = (np.arange(32) + 0.5) / 32 * width - width / 2
    _total, profiles, (model, sigma_a, sigma_s_prime, eta) = rd_total(material)
    rd = lambda r: profiles.rd(model, r, sigma_a, sigma_s_prime, eta)
    plateau = SUN / math.pi * np.asarray(profiles.rd_total(model, sigma_a, sigma_s_prime, eta))
    expected = SUN / math.pi * pm.edge_response(rd, 40 * MFP, x - EDGE)
    # Gouraud between the 4 corners (2 lit, 2 shadowed): a ramp across the whole plane.
    corners = plane.data.color_attributes["sss1_front"].data
    linear = np.array([[c.color[k] for k in range(3)] for c in corners])
    co = np.array([v.co[0] for v in plane.data.vertices])
    lit, dark = linear[co > 0].mean(axis=0), linear[co < 0].mean(axis=0)
    ramp = dark + (lit - dark) * ((x + SIZE / 2) / SIZE)[:, None]
    near = np.abs(x - EDGE) < 4 * MFP                        # the infinite half-plane holds near the edge
    error = np.max(np.abs(row - expected)[near] / plateau, axis=0)
    ramp_error = np.max(np.abs(ramp - expected)[near] / plateau, axis=0)
    # the same scene on a dense grid (vertex route) for reference
    scene, dense_plane, _material = half_shadowed(64)
    report = prepass.bake_prepass(objects=[dense_plane], samples=1, write_cache_files=False)
    assert report["objects"]["Plane"]["route"] == "vertex"
    print("dense", len(dense_plane.data.vertices), "vertices", report["objects"]["Plane"]["samples"], "samples",
          "coarse", info["samples"])
    dense = render_aov(scene, os.path.join(str(tmp_path), "dense.exr"))[16]
    dense_error = np.max(np.abs(row - dense) / plateau, axis=0)
    print("uv route rendered row vs edge response", error, "vs dense render", dense_error,
          "4-vertex ramp vs edge response", ramp_error)
    np.set_printoptions(linewidth=200, precision=3)
    print("rendered row / plateau (UV route)", row[:, 0] / plateau[0])
    print("dense vertex route              ", dense[:, 0] / plateau[0])
    print("edge response                   ", expected[:, 0] / plateau[0])
    assert np.all(error < 0.03) and np.all(dense_error < 0.03)
    assert np.all(ramp_error > 0.3)


def test_a_coarse_mesh_without_uv_map_keeps_vertex_values(swiss_sss):
    prepass, nodes = module("prepass"), module("nodes")
    scene, plane, _material = half_shadowed(0)
    plane.data.uv_layers.remove(plane.data.uv_layers[0])
    report = prepass.bake_prepass(objects=[plane], samples=1, write_cache_files=False)
    assert report["objects"]["Plane"]["route"] == "vertex"
    assert any("no UV map" in w for w in report["warnings"])
    assert nodes.UV_ROUTE_FLAG not in plane.data.attributes
    assert len(plane.data.uv_layers) == 0
