"""Prepass on bad input (clear messages, nothing changed, finite results), the operator, cancel,
failure, the OpenEXR cache, modifiers, and the node group rendering the results."""
import math
import os

import bpy
import numpy as np
import pytest
from .helpers import (SUN, add_camera, add_slab, add_sun, attribute, core, empty_scene, module, positions,
                      rd_total, swiss)


OpenEXR = pytest.importorskip("OpenEXR")


def scene_state():
    """What a failed or cancelled prepass must leave alone."""
    objects = sorted((o.name, o.hide_render, o.select_get()) for o in bpy.data.objects)
    attributes = sorted((m.name, a.name) for m in bpy.data.meshes for a in m.attributes)
    trees = sorted((m.name, len(m.node_tree.nodes), len(m.node_tree.links)) for m in bpy.data.materials if m.node_tree)
    scene = bpy.context.scene
    return (objects, attributes, trees, len(bpy.data.meshes), scene.render.engine, scene.cycles.samples,
            sorted(k for o in bpy.data.objects for k in o.keys()))


def lit_slab(cuts=8):
    empty_scene()
    add_camera()
    add_sun()
    slab = add_slab(0.05, cuts)
    material = swiss(slab, "DIPOLE")
    return slab, material


def finite_results(obj):
    values = attribute(obj, "sss1_front")
    assert np.all(np.isfinite(values)) and np.all(values >= 0)
    return values


def test_mesh_without_faces_is_refused_and_nothing_changes(swiss_sss):
    prepass, api = module("prepass"), module("api")
    slab, _material = lit_slab()
    mesh = bpy.data.meshes.new("Points")
    mesh.from_pydata([(0, 0, 0), (0.01, 0, 0), (0, 0.01, 0)], [(0, 1)], [])
    points = bpy.data.objects.new("Points", mesh)
    bpy.context.scene.collection.objects.link(points)
    points.data.materials.append(slab.active_material)
    before = scene_state()
    with pytest.raises(api.SwissSSSError, match="'Points' has no faces"):
        prepass.bake_prepass(objects=[slab, points], samples=1, write_cache_files=False)
    assert scene_state() == before


def test_degenerate_and_non_manifold_faces_negative_scale_give_finite_results(swiss_sss):
    prepass = module("prepass")
    slab, material = lit_slab(cuts=8)
    centre = np.argmin(np.linalg.norm(positions(slab), axis=1))
    prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False)
    reference = finite_results(slab)[centre].copy()
    # Zero-area, degenerate and non-manifold additions (a fin on an edge, a collapsed quad).
    import bmesh
    bm = bmesh.new()
    bm.from_mesh(slab.data)
    bm.verts.ensure_lookup_table()
    a, b = bm.verts[0], bm.verts[1]
    c = bm.verts.new((a.co.x, a.co.y, a.co.z + 0.01))
    bm.faces.new((a, b, c))                                       # fin: edge a-b now has 2+ faces
    d = bm.verts.new(a.co)
    e = bm.verts.new(a.co)
    f = bm.verts.new(a.co)
    bm.faces.new((d, e, f))                                       # zero area
    g = bm.verts.new((0.3, 0.3, 0.0))
    h = bm.verts.new((0.31, 0.3, 0.0))
    k = bm.verts.new((0.32, 0.3, 0.0))
    bm.faces.new((g, h, k))                                       # collinear
    bm.to_mesh(slab.data)
    bm.free()
    prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False)
    finite_results(slab)
    slab.scale = (-1.0, 1.0, 1.0)                                 # mirrored: same physics
    prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False)
    np.testing.assert_allclose(finite_results(slab)[centre], reference, rtol=1e-3)   # octree order differs


def test_no_lights_give_zeros_and_no_camera_warns(swiss_sss):
    prepass = module("prepass")
    empty_scene()
    slab = add_slab(0.05, 6)
    swiss(slab, "QD", back_weight=0.5)
    report = prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False)
    assert any("no active camera" in w for w in report["warnings"])
    assert np.all(finite_results(slab) == 0)
    assert np.all(attribute(slab, "sss1_back") == 0)


def test_radius_much_larger_than_the_object_and_a_shared_material(swiss_sss):
    prepass = module("prepass")
    empty_scene()
    add_camera()
    add_sun()
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, radius=0.002, location=(-0.1, 0, 0))
    small = bpy.context.active_object
    material = swiss(small, "BETTER_DIPOLE", mfp=0.5)            # mean free path 250 x the radius
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, radius=0.002, location=(0.1, 0, 0))
    other = bpy.context.active_object
    other.data.materials.append(material)
    report = prepass.bake_prepass(samples=1, write_cache_files=False)  # all objects
    assert set(report["objects"]) == {small.name, other.name}
    for obj in (small, other):
        values = finite_results(obj)
        assert np.all(values.max(0) > 0)
        info = report["objects"][obj.name]
        mesh = obj.data
        assert np.all(values.mean(0) * 4 * math.pi * 0.002 ** 2 <= np.array(info["entering"]) * 1.05)


def test_operator_cancel_and_failure_leave_the_scene_as_it_was(swiss_sss, monkeypatch):
    prepass = module("prepass")
    slab, _material = lit_slab()
    assert "bake_prepass" in dir(bpy.ops.swiss_sss)
    before = scene_state()
    job = prepass.PrepassJob(objects=[slab], samples=1, write_cache_files=False)
    steps = job.steps()
    for _ in range(3):                                             # tables, sampled, baked
        next(steps)
    assert any(o.name.startswith(module("prepass_samples").TEMP_PREFIX) for o in bpy.data.objects)
    steps.close()                                                  # what Esc does
    assert scene_state() == before

    def broken(*args, **kwargs):
        raise RuntimeError("simulated failure in the gather")
    from importlib import import_module
    gather = import_module(module("api").__name__.rsplit(".", 2)[0] + ".profiles.gather")
    monkeypatch.setattr(gather, "gather", broken)
    with pytest.raises(RuntimeError, match="simulated"):
        prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False)
    assert scene_state() == before
    monkeypatch.undo()

    with pytest.raises(RuntimeError, match="no mesh object uses"):
        empty_scene()
        bpy.ops.swiss_sss.bake_prepass()
    slab, _material = lit_slab()
    assert bpy.ops.swiss_sss.bake_prepass(samples=1) == {'FINISHED'}
    assert bpy.ops.swiss_sss.bake_prepass('INVOKE_DEFAULT', samples=1) == {'FINISHED'}   # no window: runs at once
    assert slab.data.attributes[module("nodes").PREPASS_FLAG].data[0].value == 1.0
    api = module("api")
    assert api.prepass_state(slab.active_material) == "DONE"
    material = slab.active_material
    back = api.read_settings(material)["sss1"]["back_weight"]
    api.configure(material, {"sss1": {"weight": 0.7}})              # a weight that stays non-zero
    assert api.prepass_state(material) == "DONE"
    # a component switched on after the prepass was not computed by it: stale, not silently black
    api.configure(material, {"sss1": {"back_weight": 0.0 if back > 0 else 0.5}})
    assert api.prepass_state(material) == "STALE"
    api.configure(material, {"sss1": {"back_weight": back}})
    assert api.prepass_state(material) == "DONE"
    api.configure(material, {"sss1": {"scatter_color": (0.5, 0.5, 0.5)}})
    assert api.prepass_state(material) == "STALE"


def test_cache_round_trip_and_reuse(swiss_sss, tmp_path):
    prepass = module("prepass")
    slab, _material = lit_slab()
    report = prepass.bake_prepass(objects=[slab], samples=1, cache_dir=str(tmp_path))
    path = report["objects"][slab.name]["cache"]
    assert os.path.exists(path) and path.endswith("000001.exr")
    first = attribute(slab, "sss1_front").copy()
    key = module("prepass_cache").cache_digest(slab["swiss_sss_prepass_hash"], slab["swiss_sss_prepass_scene"])
    cached = core("exr").read_cache(path, key, len(slab.data.vertices))
    np.testing.assert_array_equal(cached["sss1_front"].astype(np.float32), first)
    report = prepass.bake_prepass(objects=[slab], samples=1, cache_dir=str(tmp_path), use_cache=True)
    assert report["objects"][slab.name].get("from_cache")             # nothing changed: reused
    np.testing.assert_array_equal(attribute(slab, "sss1_front"), first)
    assert core("exr").read_cache(path, "another hash", len(slab.data.vertices)) is None
    sun = bpy.data.objects["Sun"]
    sun.data.energy *= 0.5                                          # the light changed: not reused
    report = prepass.bake_prepass(objects=[slab], samples=1, cache_dir=str(tmp_path), use_cache=True)
    assert not report["objects"][slab.name].get("from_cache")
    np.testing.assert_allclose(attribute(slab, "sss1_front")[:, :3], 0.5 * first[:, :3], rtol=1e-3, atol=1e-7)


def test_subdivided_object_keeps_its_mesh_and_gets_finite_results(swiss_sss):
    prepass = module("prepass")
    empty_scene()
    add_camera()
    add_sun()
    bpy.ops.mesh.primitive_cube_add(size=0.04)
    cube = bpy.context.active_object
    cube.modifiers.new("Subdivision", 'SUBSURF').levels = 2
    swiss(cube, "DIPOLE")
    before = positions(cube).copy()
    report = prepass.bake_prepass(objects=[cube], samples=1, write_cache_files=False)
    assert np.array_equal(positions(cube), before) and len(cube.data.polygons) == 6
    assert report["objects"][cube.name]["route"] != "vertex"
    values = finite_results(cube)
    top = positions(cube)[:, 2] > 0
    assert np.all(values[top].min(0) > 0)
    assert any("modifiers change the topology" in w for w in report["warnings"])
    # The render mesh carries the results of every evaluated vertex through the transfer modifier.
    assert cube.modifiers[-1].name == module("prepass_transfer").MODIFIER_NAME
    evaluated = cube.evaluated_get(bpy.context.evaluated_depsgraph_get())
    render_mesh = evaluated.to_mesh()
    try:
        data = render_mesh.attributes["sss1_front"].data
        values = np.empty(len(data) * 4, np.float32)
        data.foreach_get("color", values)
        flag = np.empty(len(render_mesh.vertices), np.float32)
        render_mesh.attributes["sss_prepass"].data.foreach_get("value", flag)
        co = np.empty(len(render_mesh.vertices) * 3)
        render_mesh.vertices.foreach_get("co", co)
    finally:
        evaluated.to_mesh_clear()
    values = values.reshape(-1, 4)[:, :3]
    assert len(values) == report["objects"][cube.name]["queries"] > len(cube.data.vertices)
    assert np.all(flag == 1) and np.all(np.isfinite(values))
    z = co.reshape(-1, 3)[:, 2]
    assert np.all(values[z > 0.95 * z.max()].min(0) > 0)                    # the lit top, every vertex
    again = module("prepass").bake_prepass(objects=[cube], samples=1, write_cache_files=False)
    assert len(cube.modifiers) == 2 and again["objects"][cube.name]["queries"] == len(values)


def test_attribute_name_clash_is_refused(swiss_sss):
    prepass, api = module("prepass"), module("api")
    slab, _material = lit_slab()
    slab.data.attributes.new("sss1_front", 'FLOAT', 'FACE')
    before = scene_state()
    with pytest.raises(api.SwissSSSError, match="already has an attribute 'sss1_front'"):
        prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False)
    assert scene_state() == before


def test_numba_unavailable_is_reported_and_results_are_the_same(swiss_sss, monkeypatch):
    prepass = module("prepass")
    from importlib import import_module
    profiles = import_module(module("api").__name__.rsplit(".", 2)[0] + ".profiles")
    slab, _material = lit_slab()
    prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False, method="brute")
    reference = attribute(slab, "sss1_front").copy()
    monkeypatch.setattr(profiles, "HAVE_NUMBA", False)
    monkeypatch.setattr(profiles, "NUMBA_ERROR", "simulated")
    report = prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False, method="brute")
    assert any("numba is not available" in w for w in report["warnings"])
    np.testing.assert_allclose(attribute(slab, "sss1_front"), reference, rtol=1e-6)


def test_the_node_group_renders_the_results_into_its_aov(swiss_sss, tmp_path):
    """The slab's sss1_front AOV at the image centre equals E·R_tot/π (docs/prepass.md)."""
    prepass, nodes = module("prepass"), module("nodes")
    scene = empty_scene()
    add_camera((0.0, 0.0, 0.3))
    add_sun()
    slab = add_slab(0.3, 31)
    material = swiss(slab, "QD")
    prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False)
    for name in nodes.AOV_NAMES:
        aov = bpy.context.view_layer.aovs.add()
        aov.name, aov.type = name, 'COLOR'
    scene.cycles.samples = 1
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):
        settings.media_type = 'MULTI_LAYER_IMAGE'
    settings.file_format = 'OPEN_EXR_MULTILAYER'
    settings.color_depth = '32'
    scene.render.filepath = os.path.join(str(tmp_path), "slab.exr")
    bpy.ops.render.render(write_still=True)
    with OpenEXR.File(scene.render.filepath, separate_channels=True) as exr:
        channels = {n: np.array(c.pixels) for p in exr.parts for n, c in p.channels.items()}
    got = np.array([channels["ViewLayer.sss1_front.{}".format(c)][16, 16] for c in "RGB"])
    total, _profiles, _coefficients = rd_total(material)
    expected = SUN / math.pi * total
    print("rendered AOV", got, "expected", expected, "error", got / expected - 1)
    np.testing.assert_allclose(got, expected, rtol=0.02)


def test_material_luts_read_back_the_baked_tables(swiss_sss):
    prepass, api = module("prepass"), module("api")
    from importlib import import_module
    profiles = import_module(api.__name__.rsplit(".", 2)[0] + ".profiles")
    empty_scene()
    slab = add_slab(0.05, 4)
    material = swiss(slab, "QD", single_weight=0.5)
    luts = module("tables").material_luts(material)
    assert set(luts) == {"sss1", "sss1_single"}
    model, sigma_a, sigma_s_prime, eta, near = api.layer_medium(api.read_settings(material), "sss1")
    direct = profiles.bake_lut(model, sigma_a, sigma_s_prime, eta, tolerance=material.swiss_sss.lut_tolerance,
                               near_source=near)
    r = np.linspace(0, direct.r_max, 57)
    np.testing.assert_allclose(luts["sss1"](r), direct(r), rtol=1e-5, atol=1e-6 * direct.values.max())
    np.testing.assert_allclose(luts["sss1"].energy_within(r), direct.energy_within(r), rtol=1e-5, atol=1e-7)
    api.configure(material, {"sss1": {"scatter_color": (0.2, 0.3, 0.4)}})       # stale: baked again
    assert api.layer_state(material, "sss1") == "STALE"
    module("tables").material_luts(material)
    assert api.layer_state(material, "sss1") == "BAKED"


def test_prepass_goes_stale_when_the_lighting_camera_object_or_frame_changes(swiss_sss):
    """The panel's "Prepass: done" must not lie after the artist moves a light: the results hold the
    light of the moment they were made."""
    prepass, api = module("prepass"), module("api")
    slab, material = lit_slab()
    prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False)
    scene = bpy.context.scene
    assert api.prepass_details(material, scene=scene) == ("DONE", "")
    sun = next(o for o in scene.objects if o.type == 'LIGHT')
    camera = scene.camera
    changes = [
        (lambda: setattr(sun.data, "energy", sun.data.energy * 2), lambda e=sun.data.energy: setattr(sun.data, "energy", e)),
        (lambda: setattr(sun, "rotation_euler", (0.3, 0.2, 0.1)),
         lambda r=tuple(sun.rotation_euler): setattr(sun, "rotation_euler", r)),
        (lambda: setattr(camera, "location", (1.0, -3.0, 2.0)),
         lambda l=tuple(camera.location): setattr(camera, "location", l)),
        (lambda: setattr(slab, "location", (0.0, 0.0, 0.01)), lambda l=tuple(slab.location): setattr(slab, "location", l)),
        (lambda: scene.frame_set(scene.frame_current + 1), lambda f=scene.frame_current: scene.frame_set(f)),
        (lambda: setattr(sun, "hide_render", True), lambda: setattr(sun, "hide_render", False)),
        (lambda: setattr(camera.data, "lens", camera.data.lens * 2), lambda v=camera.data.lens: setattr(camera.data, "lens", v)),
        (lambda: setattr(scene.render, "resolution_x", scene.render.resolution_x * 2),
         lambda v=scene.render.resolution_x: setattr(scene.render, "resolution_x", v)),
    ]
    for change, undo in changes:
        change()
        bpy.context.view_layer.update()
        state, reason = api.prepass_details(material, scene=scene)
        assert state == "STALE" and "changed" in reason and slab.name in reason
        undo()
        bpy.context.view_layer.update()
        assert api.prepass_details(material, scene=scene) == ("DONE", "")
    # a weight change is not a scene change, and the old state function agrees
    api.configure(material, {"sss1": {"weight": 0.5}})
    assert api.prepass_state(material) == "DONE"


def _area_lit_slab():
    """A slab under a large, close area light: a noisy bake (soft shadows need many samples)."""
    empty_scene()
    add_camera()
    bpy.ops.object.light_add(type='AREA', location=(0.0, 0.0, 0.05))
    light = bpy.context.active_object
    light.data.energy, light.data.size = 2.0, 0.2
    slab = add_slab(0.05, 16)
    swiss(slab, "DIPOLE")
    bpy.context.scene.cycles.samples = 1          # the render's samples: the bake must not use them
    return slab


def test_the_bake_samples_given_are_the_bakes(swiss_sss):
    """Monte Carlo noise falls as 1/sqrt(samples): the irradiance error against a 1024-sample bake is
    about 4x smaller at 16 samples than at 1. (Before this test the bake used the scene's render
    samples whatever the prepass was given: both errors were the same.)"""
    prepass = module("prepass")
    slab = _area_lit_slab()
    values = {}
    for samples in (1, 16, 1024):
        prepass.bake_prepass(objects=[slab], samples=samples, write_cache_files=False)
        values[samples] = attribute(slab, "sss1_front")[:, :3].copy()
    error = {s: float(np.sqrt(np.mean((values[s] - values[1024]) ** 2))) for s in (1, 16)}
    assert bpy.context.scene.cycles.samples == 1                       # given back
    assert error[1] > 2.0 * error[16] > 0, error                       # 4x expected; 2x leaves noise room


def test_the_bake_noise_does_not_follow_the_render_seed(swiss_sss):
    """With the render's seed animated (or changed), a static scene's prepass is bit-identical from
    frame to frame: the bake uses its own fixed seed (no flicker from re-randomised noise)."""
    prepass = module("prepass")
    slab = _area_lit_slab()
    scene = bpy.context.scene
    scene.cycles.use_animated_seed = True
    results = []
    for frame, seed in ((1, 3), (2, 3), (3, 11)):
        scene.frame_set(frame)
        scene.cycles.seed = seed
        prepass.bake_prepass(objects=[slab], samples=2, write_cache_files=False)
        results.append(attribute(slab, "sss1_front").copy())
    assert all(np.array_equal(results[0], r) for r in results[1:])
    assert scene.cycles.use_animated_seed and scene.cycles.seed == 11   # given back
