"""Production assets (issue 13): several S(wi)SS materials on one object and linked duplicates.

A plane under a sun (uniform light) split into two materials at x = 0: each material's SSS near the
boundary is the response of its own half-plane (``prepass_math.edge_response``, the closed-form
integral of its profile over the half-plane), i.e. light does not scatter across a material
boundary; at the boundary each side holds half of its own plateau, whatever the other side is.
"""
import math
import os

import bpy
import numpy as np
import pytest

from .helpers import MFP, SUN, add_camera, add_sun, core, empty_scene, module, rd_total, render_aov

OpenEXR = pytest.importorskip("OpenEXR")
SIZE = 0.3
A = {"albedo": (0.8, 0.8, 0.8), "mfp": MFP}
B = {"albedo": (0.3, 0.5, 0.7), "mfp": 2 * MFP}
DENSITY = {"illumination_source": "MANUAL", "illumination_density": 2.0}


def _material(obj, name, medium):
    api = module("api")
    material = bpy.data.materials.new(name)
    obj.data.materials.append(material)
    sss1 = {"model": "DIPOLE", "scatter_color": medium["albedo"], "scatter_radius": (1.0, 1.0, 1.0),
            "radius_scale": medium["mfp"], "weight": 1.0, "back_weight": 0.0, "single_weight": 0.0}
    # Oblique Light off: the references are the normal-beam formulas (docs/prepass.md §5)
    api.setup_material(material, settings={"sss1": sss1, "specular1": {"weight": 0.0}, "oblique_light": False},
                       allow_shared=True)
    api.configure(material, DENSITY)
    api.bake_profiles(material)
    return material


def two_material_plane(cuts=64, subdivide=0):
    """The plane, its faces with x < 0 in material A (slot 0), the others in B (slot 1)."""
    scene = empty_scene()
    add_camera((0.0, 0.0, 0.3))
    add_sun()
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=cuts, y_subdivisions=cuts, size=SIZE)
    plane = bpy.context.active_object
    plane.name = "Plane"
    a, b = _material(plane, "A", A), _material(plane, "B", B)
    centres = np.empty(len(plane.data.polygons) * 3)
    plane.data.polygons.foreach_get("center", centres)
    plane.data.polygons.foreach_set("material_index", (centres.reshape(-1, 3)[:, 0] > 0).astype(np.int32))
    plane.data.update()
    if subdivide:
        modifier = plane.modifiers.new("Subdivision", 'SUBSURF')
        modifier.subdivision_type = 'SIMPLE'
        modifier.levels = modifier.render_levels = subdivide
    return scene, plane, a, b


def half_plane(material, s):
    """SUN/π × the exitance of the material's own half-plane at signed distance s inside it."""
    _total, profiles, (model, sigma_a, sigma_s_prime, eta) = rd_total(material)
    rd = lambda r: profiles.rd(model, r, sigma_a, sigma_s_prime, eta)
    plateau = SUN / math.pi * np.asarray(profiles.rd_total(model, sigma_a, sigma_s_prime, eta))
    return SUN / math.pi * core("prepass_math").edge_response(rd, 60 * MFP, s), plateau


def corner_row(plane, name="sss1_front"):
    """(x, slot, value) of the face corners on the row of vertices nearest y = 0."""
    mesh = plane.data
    data = mesh.color_attributes[name]
    assert data.domain == 'CORNER'
    values = np.empty(len(data.data) * 4, np.float32)
    data.data.foreach_get("color", values)
    corner_vertex = np.empty(len(mesh.loops), np.int64)
    mesh.loops.foreach_get("vertex_index", corner_vertex)
    slots = np.repeat([p.material_index for p in mesh.polygons], [p.loop_total for p in mesh.polygons])
    co = np.array([v.co[:] for v in mesh.vertices])[corner_vertex]
    row = np.abs(co[:, 1] - co[np.argmin(np.abs(co[:, 1])), 1]) < 1e-9
    return co[row, 0], slots[row], values.reshape(-1, 4)[row, :3]


def pixel_x(scene, size=32):
    width = 2 * scene.camera.location.z * math.tan(scene.camera.data.angle / 2)
    return (np.arange(size) + 0.5) / size * width - width / 2


def test_each_material_gathers_only_its_own_samples(swiss_sss):
    prepass = module("prepass")
    scene, plane, a, b = two_material_plane()
    report = prepass.bake_prepass(objects=[plane], samples=1, write_cache_files=False)
    info = report["objects"]["Plane"]
    assert info["route"] == "vertex" and set(info["materials"]) == {"A", "B"}
    x, slots, values = corner_row(plane)
    near = np.abs(x) < 6 * MFP
    for material, slot, sign in ((a, 0, -1.0), (b, 1, 1.0)):
        mine = near & (slots == slot)
        expected, plateau = half_plane(material, sign * x[mine])
        error = np.max(np.abs(values[mine] - expected) / plateau, axis=0)
        at_boundary = values[mine & (np.abs(x) < 1e-9)] / plateau
        print(material.name, "max error / plateau", error, "at the boundary / plateau", at_boundary.mean(axis=0))
        # the quadrature of the dense lattice (Manual density 2: samples MFP / 2 apart): 3 % of the plateau
        assert np.all(error < 0.03)
        # the boundary vertex: half of its own plateau (a gather across the boundary gives far more, or
        # the other material's value)
        assert np.all(np.abs(at_boundary - 0.5) < 0.03)
    # both sides of one boundary vertex hold different values: the corners, not the vertex, carry them
    boundary = np.abs(x) < 1e-9
    assert not np.allclose(values[boundary & (slots == 0)].mean(axis=0), values[boundary & (slots == 1)].mean(axis=0),
                           rtol=0.1)


def test_the_render_shows_each_materials_own_boundary_response(swiss_sss, tmp_path):
    """Vertex route and the transfer route (a Subdivision modifier): the rendered AOV row follows each
    material's half-plane response on its side."""
    prepass = module("prepass")
    for subdivide, cuts, route in ((0, 64, "vertex"), (2, 16, "geometry nodes transfer")):
        scene, plane, a, b = two_material_plane(cuts, subdivide)
        report = prepass.bake_prepass(objects=[plane], samples=1, write_cache_files=False)
        assert report["objects"]["Plane"]["route"] == route
        row = render_aov(scene, os.path.join(str(tmp_path), "{}.exr".format(subdivide)))[16]
        x = pixel_x(scene)
        for material, side in ((a, x < 0), (b, x > 0)):
            keep = side & (np.abs(x) < 8 * MFP)
            expected, plateau = half_plane(material, np.abs(x[keep]))
            error = np.max(np.abs(row[keep] - expected) / plateau, axis=0)
            print(route, material.name, "rendered row vs own half-plane", error)
            assert np.all(error < 0.04)


def test_going_back_to_one_material_writes_point_attributes(swiss_sss):
    prepass = module("prepass")
    scene, plane, a, b = two_material_plane(16)
    prepass.bake_prepass(objects=[plane], samples=1, write_cache_files=False)
    assert plane.data.color_attributes["sss1_front"].domain == 'CORNER'
    plane.data.polygons.foreach_set("material_index", np.zeros(len(plane.data.polygons), np.int32))
    plane.data.materials.pop(index=1)
    plane.data.update()
    report = prepass.bake_prepass(objects=[plane], samples=1, write_cache_files=False)
    assert "materials" not in report["objects"]["Plane"]
    attribute = plane.data.color_attributes["sss1_front"]
    assert attribute.domain == 'POINT' and len(attribute.data) == len(plane.data.vertices)
    assert module("scene_state").results_not_current(scene) == []


def test_several_materials_are_current_after_the_prepass_and_stale_after_an_edit(swiss_sss, tmp_path):
    prepass, scene_state, api = module("prepass"), module("scene_state"), module("api")
    scene, plane, a, b = two_material_plane(16)
    report = prepass.bake_prepass(objects=[plane], samples=1, use_cache=True, cache_dir=str(tmp_path))
    assert scene_state.results_not_current(scene) == []
    assert scene_state.prepass_state(a, scene=scene) == "DONE" == scene_state.prepass_state(b, scene=scene)
    first = {name: corner_row(plane)[2] for name in ("sss1_front",)}
    # the cache holds both materials' results: a second run reads them back, the same values
    report = prepass.bake_prepass(objects=[plane], samples=1, use_cache=True, cache_dir=str(tmp_path))
    assert report["objects"]["Plane"].get("from_cache")
    assert np.array_equal(corner_row(plane)[2], first["sss1_front"])
    # a table input of the second material changes: both the panel of B and the render check see it
    api.configure(b, {"sss1": {"scatter_color": (0.6, 0.2, 0.2)}})
    api.bake_profiles(b)
    assert scene_state.prepass_state(b, scene=scene) == "STALE"
    assert [name for name, _why in scene_state.results_not_current(scene)] == ["Plane"]


def linked_duplicates():
    """Two planes sharing one mesh side by side under a sun; an occluder shadows the left one."""
    scene = empty_scene()
    add_camera((0.0, 0.0, 0.6))
    add_sun()
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=16, y_subdivisions=16, size=SIZE, location=(-0.16, 0.0, 0.0))
    left = bpy.context.active_object
    left.name = "Left"
    right = bpy.data.objects.new("Right", left.data)
    right.location = (0.16, 0.0, 0.0)
    scene.collection.objects.link(right)
    bpy.ops.mesh.primitive_plane_add(size=0.4, location=(-0.16, 0.0, 0.2))
    occluder = bpy.context.active_object
    occluder.visible_camera = False
    black = bpy.data.materials.new("Black")          # no light bounced off its underside
    module("compat").ensure_node_tree(black)
    bsdf = next(n for n in black.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    bsdf.inputs["Base Color"].default_value = (0, 0, 0, 1)
    occluder.data.materials.append(black)
    material = _material(left, "Skin", A)
    return scene, left, right, material


def test_linked_duplicates_get_their_own_illumination(swiss_sss, tmp_path):
    prepass, scene_state, transfer = module("prepass"), module("scene_state"), module("prepass_transfer")
    scene, left, right, material = linked_duplicates()
    assert left.data is right.data
    report = prepass.bake_prepass(samples=1, write_cache_files=False)
    for obj in (left, right):
        assert report["objects"][obj.name]["route"] == "geometry nodes transfer"
        assert obj.modifiers[-1].name == transfer.MODIFIER_NAME
    assert any("linked duplicate" in w for w in report["warnings"])
    assert scene_state.results_not_current(scene) == []
    _expected, plateau = half_plane(material, np.zeros(1))
    image = render_aov(scene, os.path.join(str(tmp_path), "dups.exr"))
    row = image[16]
    x = pixel_x(scene)
    lit = row[(x > 0.1) & (x < 0.22)].mean(axis=0)
    shadowed = row[(x < -0.1) & (x > -0.22)].mean(axis=0)
    print("linked duplicates: lit / plateau", lit / plateau, "shadowed / plateau", shadowed / plateau)
    assert np.all(np.abs(lit / plateau - 1.0) < 0.05)       # the lit plane: the flat plateau
    assert np.all(shadowed / plateau < 0.02)                # in the shadow: no sun, a black world


def _skin_source(collection_name="Character"):
    """A 16×16 plane with an S(wi)SS material in a collection excluded from the view layer (it
    renders only through its instances), a camera, a sun and a black occluder over x < 0."""
    scene = empty_scene()
    add_camera((0.0, 0.0, 0.6))
    add_sun()
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=16, y_subdivisions=16, size=SIZE)
    source = bpy.context.active_object
    source.name = "Skin"
    material = _material(source, "Skin", A)
    collection = bpy.data.collections.new(collection_name)
    scene.collection.children.link(collection)
    collection.objects.link(source)
    for other in list(source.users_collection):
        if other != collection:
            other.objects.unlink(source)
    bpy.context.view_layer.layer_collection.children[collection.name].exclude = True
    bpy.ops.mesh.primitive_plane_add(size=0.4, location=(-0.16, 0.0, 0.2))
    occluder = bpy.context.active_object
    occluder.visible_camera = False
    black = bpy.data.materials.new("Black")
    module("compat").ensure_node_tree(black)
    bsdf = next(n for n in black.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    bsdf.inputs["Base Color"].default_value = (0, 0, 0, 1)
    occluder.data.materials.append(black)
    return scene, source, collection, material


def _lit_and_shadowed(scene, material, path):
    _expected, plateau = half_plane(material, np.zeros(1))
    row = render_aov(scene, path)[16]
    x = pixel_x(scene)
    lit = row[(x > 0.1) & (x < 0.22)].mean(axis=0) / plateau
    shadowed = row[(x < -0.1) & (x > -0.22)].mean(axis=0) / plateau
    return lit, shadowed


def test_collection_instances_are_refused_with_the_fix_then_made_real(swiss_sss, tmp_path):
    prepass, api, errors = module("prepass"), module("api"), core("errors")
    scene, source, collection, material = _skin_source()
    for name, x in (("Shadowed", -0.16), ("Lit", 0.16)):
        empty = bpy.data.objects.new(name, None)
        empty.instance_type, empty.instance_collection = 'COLLECTION', collection
        empty.location = (x, 0.0, 0.0)
        scene.collection.objects.link(empty)
    bpy.context.view_layer.update()
    rows = api.instanced(bpy.context.evaluated_depsgraph_get())
    assert rows == [("Skin", "Lit", "COLLECTION", 1), ("Skin", "Shadowed", "COLLECTION", 1)]
    assert any("instanced" in m and "'Skin' 1 time by 'Lit'" in m for m in api.warnings_for(material, scene))
    with pytest.raises(errors.SwissSSSError, match="every instance renders its source's results.*make them real"):
        prepass.bake_prepass(samples=1, write_cache_files=False)
    made = api.make_instances_real(scene, bpy.context.view_layer)
    assert made == {"Lit": 1, "Shadowed": 1}
    assert api.instanced(bpy.context.evaluated_depsgraph_get()) == []
    copies = [o for o in scene.objects if o.get("swiss_sss_realised")]
    assert len(copies) == 2 and all(o.data is source.data for o in copies)    # linked duplicates
    report = prepass.bake_prepass(samples=1, write_cache_files=False)
    assert sorted(report["objects"]) == sorted(o.name for o in copies)
    lit, shadowed = _lit_and_shadowed(scene, material, os.path.join(str(tmp_path), "ci.exr"))
    print("collection instances made real: lit", lit, "shadowed", shadowed)
    assert np.all(np.abs(lit - 1.0) < 0.05) and np.all(shadowed < 0.02)
    # moving the instancer moves its copy (parented), and the results go stale
    bpy.data.objects["Lit"].location.y += 0.01
    bpy.context.view_layer.update()
    assert module("scene_state").results_not_current(scene)


def test_geometry_nodes_instances_are_made_real(swiss_sss, tmp_path):
    prepass, api = module("prepass"), module("api")
    scene, source, collection, material = _skin_source()
    mesh = bpy.data.meshes.new("Points")
    mesh.vertices.add(2)
    mesh.vertices.foreach_set("co", [-0.16, 0.0, 0.0, 0.16, 0.0, 0.0])
    host = bpy.data.objects.new("Host", mesh)
    scene.collection.objects.link(host)
    tree = bpy.data.node_groups.new("Scatter", 'GeometryNodeTree')
    tree.interface.new_socket("Geometry", in_out='INPUT', socket_type='NodeSocketGeometry')
    tree.interface.new_socket("Geometry", in_out='OUTPUT', socket_type='NodeSocketGeometry')
    group_in, group_out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    on_points, info = tree.nodes.new("GeometryNodeInstanceOnPoints"), tree.nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = source
    info.inputs["As Instance"].default_value = True
    tree.links.new(group_in.outputs[0], on_points.inputs["Points"])
    tree.links.new(info.outputs["Geometry"], on_points.inputs["Instance"])
    tree.links.new(on_points.outputs[0], group_out.inputs[0])
    host.modifiers.new("Scatter", 'NODES').node_group = tree
    bpy.context.view_layer.update()
    assert [row[2:] for row in api.instanced(bpy.context.evaluated_depsgraph_get())] == [("GEOMETRY_NODES", 2)]
    assert api.make_instances_real(scene, bpy.context.view_layer) == {"Host": 2}
    assert api.instanced(bpy.context.evaluated_depsgraph_get()) == []
    assert host.modifiers[-1].name == module("instances").REMOVE_MODIFIER
    prepass.bake_prepass(samples=1, write_cache_files=False)
    lit, shadowed = _lit_and_shadowed(scene, material, os.path.join(str(tmp_path), "gn.exr"))
    print("Geometry Nodes instances made real: lit", lit, "shadowed", shadowed)
    assert np.all(np.abs(lit - 1.0) < 0.05) and np.all(shadowed < 0.02)


def test_particle_instances_are_made_real(swiss_sss):
    api = module("api")
    scene, source, collection, material = _skin_source()
    bpy.ops.mesh.primitive_plane_add(size=0.5, location=(0.0, 0.0, -0.1))
    emitter = bpy.context.active_object
    emitter.name = "Emitter"
    modifier = emitter.modifiers.new("Hair", 'PARTICLE_SYSTEM')
    particles = modifier.particle_system.settings
    particles.type, particles.count, particles.render_type = 'HAIR', 3, 'OBJECT'
    particles.instance_object = source
    bpy.context.view_layer.update()
    assert api.instanced(bpy.context.evaluated_depsgraph_get()) == [("Skin", "Emitter", "PARTICLES", 3)]
    assert api.make_instances_real(scene, bpy.context.view_layer) == {"Emitter": 3}
    assert api.instanced(bpy.context.evaluated_depsgraph_get()) == []
    assert not modifier.show_render
    assert len(module("prepass_scene").prepass_objects(scene, bpy.context.view_layer)) == 3


def test_an_instancer_that_cannot_be_made_real_changes_nothing(swiss_sss):
    api, errors = module("api"), core("errors")
    scene, source, collection, material = _skin_source()
    count = len(bpy.data.objects)
    with pytest.raises(errors.SwissSSSError, match="makes no instances"):
        api.make_instances_real(scene, bpy.context.view_layer, [scene.camera])
    assert len(bpy.data.objects) == count
