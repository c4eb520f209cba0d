"""Prepass front/back split, stability from run to run and frame to frame, and energy conservation."""
import math

import bpy
import numpy as np
from .helpers import (MFP, add_camera, add_slab, add_sun, attribute, core, empty_scene, module, positions,
                      swiss)


THICKNESS = 0.002    # < MFP: light crosses the slab


def thin_slab(size=0.1, n=11, thickness=THICKNESS):
    """Two parallel sheets, the top facing +z and the bottom facing -z (a thin slab, open at the sides)."""
    x = np.linspace(-size / 2, size / 2, n)
    gx, gy = np.meshgrid(x, x)
    top = np.stack([gx.ravel(), gy.ravel(), np.full(n * n, thickness / 2)], 1)
    bottom = top * np.array([1, 1, -1])
    faces = []
    for j in range(n - 1):
        for i in range(n - 1):
            a, b, c, d = j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i
            faces.append((a, b, c, d))                               # counter-clockwise from above: +z
            faces.append(tuple(v + n * n for v in (d, c, b, a)))     # reversed: -z
    mesh = bpy.data.meshes.new("ThinSlab")
    mesh.from_pydata(np.vstack([top, bottom]).tolist(), [], faces)
    mesh.update()
    obj = bpy.data.objects.new("ThinSlab", mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def split(obj):
    front, back = attribute(obj, "sss1_front"), attribute(obj, "sss1_back")
    return front, back


def test_front_and_back_follow_the_light_and_the_camera(swiss_sss):
    prepass = module("prepass")
    empty_scene()
    camera = add_camera((0.0, 0.0, 1.0))
    sun = add_sun(rotation=(math.pi, 0.0, 0.0))        # shines upwards: only the bottom sheet is lit
    slab = thin_slab()
    swiss(slab, "DIPOLE", back_weight=1.0)
    top = positions(slab)[:, 2] > 0
    centre_top = np.argmin(np.linalg.norm(positions(slab)[:, :2], axis=1) + 10 * (~top))
    prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False)
    front, back = split(slab)
    print("lit from behind: front", front.sum(0), "back", back.sum(0), "top centre back", back[centre_top])
    assert np.all(back[centre_top] > 0)                      # light crossed the slab to the camera side
    assert np.all(front.sum(0) < 1e-3 * back.sum(0))
    behind_sum = front + back

    sun.rotation_euler = (0.0, 0.0, 0.0)                  # from the front (the camera's side)
    prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False)
    front, back = split(slab)
    print("lit from the front: front", front.sum(0), "back", back.sum(0))
    assert np.all(back.sum(0) < 1e-3 * front.sum(0))
    front_lit = front + back

    camera.location = (0.0, 0.0, -1.0)                    # only the camera moves: below, looking up
    camera.rotation_euler = (math.pi, 0.0, 0.0)
    prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False)
    front, back = split(slab)
    print("camera below: front", front.sum(0), "back", back.sum(0))
    assert np.all(front.sum(0) < 1e-3 * back.sum(0))       # the lit side now faces away from the camera
    np.testing.assert_allclose(front + back, front_lit, rtol=1e-5, atol=1e-9)
    assert np.all(behind_sum.sum(0) > 0)


def test_same_frame_twice_is_identical_and_an_animated_light_varies_smoothly(swiss_sss):
    prepass = module("prepass")
    scene = empty_scene()
    add_camera()
    sun = add_sun()
    slab = add_slab(0.1, 10)
    swiss(slab, "QD")
    prepass.bake_prepass(objects=[slab], samples=4, write_cache_files=False)
    first = attribute(slab, "sss1_front").copy()
    prepass.bake_prepass(objects=[slab], samples=4, write_cache_files=False)
    assert np.array_equal(first, attribute(slab, "sss1_front"))

    angles = np.radians([0.0, 10.0, 20.0, 30.0, 40.0])
    for frame, angle in enumerate(angles, start=1):
        sun.rotation_euler = (float(angle), 0.0, 0.0)
        sun.keyframe_insert("rotation_euler", frame=frame)
    centre = np.argmin(np.linalg.norm(positions(slab), axis=1))
    values = []
    for frame in range(1, len(angles) + 1):
        scene.frame_set(frame)
        prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False)
        values.append(attribute(slab, "sss1_front")[centre].copy())
    values = np.array(values)
    print("animated sun, centre values", values[:, 0], "relative to cos", values[:, 0] / np.cos(angles) / values[0, 0])
    np.testing.assert_allclose(values / values[0], np.cos(angles)[:, None] * np.ones(3), rtol=0.01)


def test_exitance_of_a_closed_object_never_exceeds_the_power_entering(swiss_sss):
    prepass, pm = module("prepass"), core("prepass_math")
    empty_scene()
    add_camera((0.0, -1.0, 0.0), (math.pi / 2, 0.0, 0.0))
    add_sun(rotation=(0.5, 0.2, 0.0))
    # A small closed sphere (radius 2 mean free paths; the profile reaches much further) and a
    # thin closed box: where the profile weights of a sample add up to more than its total.
    bpy.ops.mesh.primitive_uv_sphere_add(segments=24, ring_count=12, radius=2 * MFP, location=(-0.05, 0, 0))
    sphere = bpy.context.active_object
    import bmesh
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0)
    bmesh.ops.subdivide_edges(bm, edges=bm.edges[:], cuts=15, use_grid_fill=True)
    bmesh.ops.scale(bm, vec=(0.04, 0.04, 0.001), verts=bm.verts)
    mesh = bpy.data.meshes.new("ThinBox")
    bm.to_mesh(mesh)
    bm.free()
    box = bpy.data.objects.new("ThinBox", mesh)
    box.location = (0.05, 0.0, 0.0)
    bpy.context.scene.collection.objects.link(box)
    for obj in (sphere, box):
        material = swiss(obj, "DIPOLE", albedo=(0.9, 0.7, 0.4), back_weight=1.0)
        ratios = {}
        for conserve, thin_parts in ((False, False), (True, False), ("thin", True), ("oblique", True)):
            # Thin Parts replaces the cap by the slab's R + T, which may exceed the semi-infinite
            # total (a small part absorbs less than a deep one), never the light entering; so may
            # Oblique Light (oblique light is absorbed less than the normal beam).
            module("api").configure(material, {"thin_parts": thin_parts, "oblique_light": conserve == "oblique"})
            report = prepass.bake_prepass(objects=[obj], samples=4, write_cache_files=False,
                                          conserve_energy=bool(conserve))
            samples = report["objects"][obj.name]
            mesh = obj.data
            mesh.calc_loop_triangles()
            tris = np.empty(len(mesh.loop_triangles) * 3, np.int64)
            mesh.loop_triangles.foreach_get("vertices", tris)
            world = pm.transform_points(np.array(obj.matrix_world), positions(obj))
            areas = pm.vertex_areas(world, tris.reshape(-1, 3))
            exitance = attribute(obj, "sss1_front") + attribute(obj, "sss1_back")
            out = (exitance * areas[:, None]).sum(0)                          # Σ V A (exitance / (π c))
            ratios[conserve] = out / np.array(samples["entering"])
        total = np.array(material.swiss_sss.lut_sss1["total"])
        print(obj.name, "exitance / entering power without the cap", ratios[False], "with", ratios[True],
              "with Thin Parts", ratios["thin"], "and Oblique Light", ratios["oblique"],
              "profile total", total)
        assert np.all(ratios[True] <= 1.0) and np.all(ratios[True] <= total * 1.01)
        assert np.all(ratios["thin"] <= 1.0)
        assert np.all(ratios["oblique"] <= 1.0) and np.all(np.isfinite(ratios["oblique"]))
        if obj is box:
            assert np.any(ratios[False] > total)          # the thin box needs the cap
        assert np.all(np.isfinite(ratios[True]))
