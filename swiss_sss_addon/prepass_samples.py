"""Step 1 of the prepass: the samples of one object, on a temporary copy of its evaluated mesh.

The copy (modifiers, shape keys and animation applied) is refined by edge halving until the sample
spacing chosen by ``core.prepass_math.choose_spacing`` is reached; its vertices are the samples
(position, normal, a third of the adjacent triangle areas, front/back). The query points are the
object's evaluated vertices (and, on the UV route, the texel centres of its UV map). Only the
temporary copy is created and changed here; it is removed by the job's cleanup.
"""
import hashlib
import math
import time

import bmesh
import bpy
import numpy as np
from mathutils import kdtree

from . import prepass_transfer as transfer
from ..core import medium, prepass_math as pm, settings as plain_settings, uv_route
from ..core._physics import raycast, slab
from ..core.contract import SINGLE_TABLE, datablock_name
from ..core.prepass_gather import THIN_FRACTION, GatherCache
from ..core.errors import SwissSSSError
from .prepass_scene import TEMP_PREFIX, mesh_arrays

BAKE_ATTRIBUTE = "swiss_sss_prepass_irradiance"
# Thin Parts' local thickness kept between prepasses, by a digest of its rays' inputs (8 bytes a
# sample; the demo head's 126 k samples 1 MB), and the split of each sample mesh's ray hierarchy by
# a digest of its triangles (a deforming object's next frame refits it: profiles.raycast.Hierarchy;
# the demo head's 250 k triangles 6 MB)
THICKNESS_CACHE = GatherCache(32 * 2 ** 20)


def sample(item, depsgraph, camera, max_samples, temps, warn, uv_materials, thin_parts=False):
    """Fill ``item`` with samples and query points; the temporary object is appended to ``temps``.

    uv_materials: {material name: object name} of the UV route so far (one object per material).
    thin_parts: also each sample's local thickness (``item.thickness``, ``local_thickness``).
    """
    obj = item.obj
    evaluated = obj.evaluated_get(depsgraph)
    matrix = np.array(evaluated.matrix_world, dtype=np.float64)
    mesh = bpy.data.meshes.new_from_object(evaluated, preserve_all_data_layers=False, depsgraph=depsgraph)
    mesh.name = datablock_name(TEMP_PREFIX + obj.name)
    temp = bpy.data.objects.new(datablock_name(TEMP_PREFIX + obj.name), mesh)
    temps.append(temp)
    item.temp = temp
    temp.matrix_world = evaluated.matrix_world
    co, vertex_normals, tris, material_index = mesh_arrays(mesh)
    if tris.shape[0] == 0:
        raise SwissSSSError("object {!r} has no faces after its modifiers: nothing to sample".format(obj.name))
    world = pm.transform_points(matrix, co)
    if pm.normals_point_inward(co, tris):      # object space: a mirroring transform keeps normals outward
        warn("object {!r}: its normals point inward (negative enclosed volume), so the camera's front is "
             "classified as back and the bake lights the inside: recalculate them (Edit Mode > Mesh > "
             "Normals > Recalculate Outside)".format(obj.name))
    own = np.isin(material_index, item.slots).astype(np.float64)
    item.query_positions = world
    item.query_normals = pm.transform_normals(matrix, vertex_normals)
    item.matrix = matrix
    item.query_areas = pm.vertex_areas(world, tris, own)
    base_count = len(obj.data.vertices)
    same_topology = len(co) == base_count and len(mesh.polygons) == len(obj.data.polygons)
    if item.several:
        # Face corners: which vertex and which material slot each corner of the evaluated mesh has
        # (the results are written per corner, so a vertex on a material boundary holds each side's).
        item.corner_vertex, item.corner_slot = corner_arrays(mesh)
    if same_topology and not item.shared_mesh:
        item.route, item.query_index = "vertex", None
    elif same_topology:
        # A linked duplicate: the mesh is shared, so the results live on a carrier of this object's
        # own and reach the render through the transfer modifier (one per object).
        item.query_index = np.arange(base_count, dtype=np.int64)
        item.route = "geometry nodes transfer"
        item.evaluated_points = co.copy()
        warn("object {!r}: its mesh {!r} is shared with another object (a linked duplicate); its results reach "
             "the render through the '{}' modifier".format(obj.name, obj.data.name, transfer.MODIFIER_NAME))
    else:
        # The evaluated topology differs (subdivision, mirror, ...): each base vertex takes the
        # value of the evaluated vertex nearest to it (object space); Cycles interpolates between.
        tree = kdtree.KDTree(len(co))
        for index, point in enumerate(co):
            tree.insert(point, index)
        tree.balance()
        base = np.empty(base_count * 3)
        obj.data.vertices.foreach_get("co", base)
        item.query_index = np.array([tree.find(p)[1] for p in base.reshape(-1, 3)], np.int64) \
            if base_count else np.zeros(0, np.int64)
        item.route = "geometry nodes transfer"
        item.evaluated_points = co.copy()
        warn("object {!r}: its modifiers change the topology ({} -> {} vertices); the results reach the "
                  "render through the '{}' modifier".format(obj.name, base_count, len(co), transfer.MODIFIER_NAME))
    # density: the finest spacing any of its materials asks for
    distance = pm.nearest_distance_to_box(camera["location"], world) if camera else 0.0
    footprint = pm.pixel_footprint(camera, distance)
    mfp = min(plain_settings.smallest_mean_free_path(part.settings) for part in item.parts)
    spacing = min(pm.choose_spacing(plain_settings.smallest_mean_free_path(part.settings), footprint,
                                    part.settings["illumination_source"], part.settings["illumination_density"])
                  for part in item.parts)
    edge = pm.sample_spacing(item.query_areas)
    steps, capped = pm.subdivision_steps(edge, spacing, len(co), max_samples)
    if capped:
        warn("object {!r}: sample spacing {:.3g} not reached (mean edge {:.3g} after {} refinements, "
                  "budget {} samples)".format(obj.name, spacing, edge / 2 ** steps, steps, max_samples))
    plan_queries(item, world, tris, material_index)
    if item.route == "vertex" and not item.several:
        plan_uv_route(item, item.parts[0], mesh, world, tris, own, spacing, edge, warn, uv_materials, max_samples)
    elif item.route == "vertex" and edge > uv_route.UV_COARSE * spacing:
        warn("object {!r}: its mesh is coarser than the SSS needs ({:.3g} vs {:.3g}) and it has several S(wi)SS "
             "materials, which take no UV images: the SSS is interpolated between its vertices (a Subdivision "
             "modifier gives it the detail)".format(obj.name, edge, spacing))
    item.incidence_temp = None
    if steps and any(part.settings["oblique_light"] for part in item.parts):
        # Oblique Light's incidence bake reads the evaluated mesh itself, before the refinement
        # (prepass_bake._bake_incidence): its samples carried to the refined ones (prepass_math.prolong)
        coarse = mesh.copy()
        coarse.name = datablock_name(TEMP_PREFIX + "incidence " + obj.name)
        item.incidence_temp = bpy.data.objects.new(coarse.name, coarse)
        temps.append(item.incidence_temp)
        item.incidence_temp.matrix_world = evaluated.matrix_world
    if steps:
        bm = bmesh.new()
        bm.from_mesh(mesh)
        bmesh.ops.triangulate(bm, faces=[f for f in bm.faces if len(f.verts) > 4])
        for _ in range(steps):
            bmesh.ops.subdivide_edges(bm, edges=bm.edges[:], cuts=1, use_grid_fill=True)
        bm.to_mesh(mesh)
        bm.free()
        mesh.update()
    item.info.update({"route": item.route, "queries": int(len(world)),
                      "spacing": float(spacing), "mesh_spacing": float(edge), "refinements": int(steps),
                      "footprint": float(footprint), "mfp_min": float(mfp)})
    co, normals, tris, material_index = mesh_arrays(mesh)
    item.positions = pm.transform_points(matrix, co)
    item.normals = pm.transform_normals(matrix, normals)
    item.sample_edges = pm.mesh_edges(tris)          # the samples' neighbours (Oblique Light's smoothing)
    if item.incidence_temp is not None and not np.allclose(item.positions[:len(world)], world, rtol=0.0, atol=1e-9):
        item.incidence_temp = None      # the refinement did not keep the evaluated vertices first: baked as refined
    for part in item.parts:
        part.areas = pm.vertex_areas(item.positions, tris, np.isin(material_index, part.slots).astype(np.float64))
    item.sides = pm.classify_sides(item.positions, item.normals, camera)
    item.thickness = None
    # Thin Parts: the rays are cast by measure_thickness, only for an object that is gathered (not
    # one whose results come from the cache): the refined mesh's own faces, world space.
    item.thickness_rays = (tris, 1e-3 * edge / 2 ** steps) if thin_parts else None
    item.info["samples"] = int(len(co))
    item.info["back_fraction"] = float(np.mean(item.sides == pm.BACK)) if len(co) else 0.0
    if camera is not None and camera["type"] != "ORTHO" and len(co) and distance == 0.0 and \
            item.info["back_fraction"] > 0.99:      # distance: camera to the object's box, from the density step
        warn("object {!r}: the camera is inside it, so every sample counts as back (front components stay "
             "black): move the camera out, or render it without S(wi)SS".format(obj.name))
    attribute = mesh.color_attributes.new(BAKE_ATTRIBUTE, 'FLOAT_COLOR', 'POINT')
    item.bake_attribute = attribute.name
    mesh.color_attributes.active_color = attribute
    meshes = [mesh] if item.incidence_temp is None else [mesh, item.incidence_temp.data]
    for index, slot in enumerate(obj.material_slots):
        for temp_mesh in meshes:
            if index < len(temp_mesh.materials):
                temp_mesh.materials[index] = slot.material
    if item.incidence_temp is not None:
        coarse = item.incidence_temp.data
        coarse.color_attributes.active_color = coarse.color_attributes.new(attribute.name, 'FLOAT_COLOR', 'POINT')


def plan_uv_route(item, part, mesh, world, tris, own, spacing, edge, warn, uv_materials, max_texels):
    """UV route (docs/prepass.md §6): on a mesh much coarser than the samples (vertex spacing >
    UV_COARSE sample spacings) with a UV map, the results are also gathered at the texel centres
    of an image per component, read by the node group through that UV map."""
    obj = item.obj
    if not edge > uv_route.UV_COARSE * spacing:
        return
    layers = obj.data.uv_layers
    uv_layer = next((layer for layer in layers if layer.active_render), None) or layers.active
    if uv_layer is None:
        warn("object {!r}: its mesh is coarser than the SSS needs ({:.3g} vs {:.3g}) and has no UV map: "
                  "the SSS is interpolated between its vertices".format(obj.name, edge, spacing))
        return
    other = uv_materials.get(part.material.name)
    if other is not None:
        warn("object {!r}: material {!r} already takes the UV route for {!r}; one object per material: "
                  "the SSS is interpolated between its vertices".format(obj.name, part.material.name, other))
        return
    mesh.calc_loop_triangles()
    loops = np.empty(len(mesh.loop_triangles) * 3, np.int64)
    mesh.loop_triangles.foreach_get("loops", loops)
    uv = np.empty(len(obj.data.loops) * 2, np.float64)
    uv_layer.data.foreach_get("uv", uv)
    keep = own > 0
    uv_tris = uv.reshape(-1, 2)[loops.reshape(-1, 3)][keep]
    world_tris = world[tris][keep]
    size = uv_route.uv_image_size(uv_tris, world_tris, spacing)
    if size is None:
        warn("object {!r}: its UV map {!r} covers no area: the SSS is interpolated between its "
                  "vertices".format(obj.name, uv_layer.name))
        return
    # The texels' normals from the face corners' (split) normals: the UV route is for coarse meshes,
    # where a flat-shaded face's vertex normals lean towards its neighbours.
    corner = corner_normals(mesh)
    normal_tris = (pm.transform_normals(item.matrix, corner)[loops].reshape(-1, 3, 3) if corner is not None
                   else item.query_normals[tris])[keep]
    texels, points, normals = uv_route.uv_texels(uv_tris, world_tris, size, normal_tris)
    if len(texels) > max_texels:
        # The texels are gathered like samples: the same budget holds (a Manual density of 1e6 on a
        # cube asked for a 2048 px image). Coarser images, and say so.
        wanted = size
        size = max(uv_route.UV_MIN_SIZE, int(size * math.sqrt(max_texels / len(texels))))
        texels, points, normals = uv_route.uv_texels(uv_tris, world_tris, size, normal_tris)
        warn("object {!r}: its UV image would be {} px for the sample spacing; {} px keeps it within the "
             "budget of {} texels (max_samples), the SSS is interpolated at that resolution".format(
                 obj.name, wanted, size, max_texels))
    if not len(texels):
        return
    uv_materials[part.material.name] = obj.name
    part.uv = {"map": uv_layer.name, "size": size, "texels": texels, "first": len(item.query_positions)}
    item.query_positions = np.concatenate([item.query_positions, points])
    item.query_normals = np.concatenate([item.query_normals, normals])
    part.count = len(item.query_positions)
    item.route = "uv texture"
    item.info.update({"uv_map": uv_layer.name, "uv_size": size, "texels": int(len(texels))})


def plan_queries(item, world, tris, material_index):
    """Where each material is gathered: with one material, at every evaluated vertex; with several,
    at the vertices of its own faces (a boundary vertex once per material), one block of rows each."""
    if not item.several:
        part = item.parts[0]
        part.vertices, part.first, part.count = None, 0, len(world)
        return
    blocks, normals, first = [], [], 0
    for part in item.parts:
        part.vertices = pm.unique(tris[np.isin(material_index, part.slots)])
        part.first, part.count = first, len(part.vertices)
        first += part.count
        blocks.append(world[part.vertices])
        normals.append(item.query_normals[part.vertices])
    item.query_positions = np.concatenate(blocks) if blocks else np.zeros((0, 3))
    item.query_normals = np.concatenate(normals) if normals else np.zeros((0, 3))


def measure_thickness(item):
    """``item.thickness``: each sample's distance to the far side along -N (np.inf beyond the
    reach of its materials' transmission, ``thin_reach``); the ray starts a thousandth of an edge
    inside. Once, and only with Thin Parts (``sample(thin_parts=True)``)."""
    if item.thickness is not None or getattr(item, "thickness_rays", None) is None:
        return item.thickness
    start = time.perf_counter()
    tris, offset = item.thickness_rays
    reach = thin_reach(item.parts)
    # the same rays on the same mesh (a static object's next frame) give the same thickness
    digest = hashlib.sha1(b"".join(np.ascontiguousarray(a).tobytes() for a in (item.positions, item.normals, tris)) +
                          np.array([reach, offset], np.float64).tobytes()).hexdigest()
    item.thickness = THICKNESS_CACHE.get(digest)
    if item.thickness is None:
        item.thickness = raycast.inward_thickness(item.positions, item.normals, item.positions, tris, reach, offset,
                                                  hierarchy=hierarchy(item))
        THICKNESS_CACHE[digest] = item.thickness
        # not kept through the bake and the gather (every object's at once: 15-20 MB a demo head);
        # the queries that cast their own rays (UV texels, query_thickness) refit it from the kept split
        item.ray_hierarchy = None
    finite = np.isfinite(item.thickness)
    item.info.update({"thickness_s": time.perf_counter() - start, "thickness_reach": float(reach),
                      "finite_thickness": float(np.mean(finite)) if len(finite) else 0.0})
    return item.thickness


def hierarchy(item):
    """The ray hierarchy of the item's sample mesh (``item.thickness_rays``' triangles at its
    samples): refit from the split kept for the same triangles (a deforming object's earlier frame,
    THICKNESS_CACHE), else built and its split kept; released after the samples' rays
    (measure_thickness) and refit again for queries that cast their own (query_thickness)."""
    if item.ray_hierarchy is None:
        tris = item.thickness_rays[0]
        key = ("ray hierarchy", len(item.positions), hashlib.sha1(np.ascontiguousarray(tris, np.int64).tobytes()).hexdigest())
        split = THICKNESS_CACHE.get(key)
        item.ray_hierarchy = raycast.Hierarchy(item.positions, tris, split=split)
        item.info.setdefault("ray_hierarchy_refit", item.ray_hierarchy.refitted)     # the prepass's first
        if item.ray_hierarchy.split is not None and item.ray_hierarchy.split is not split:
            THICKNESS_CACHE[key] = item.ray_hierarchy.split
    return item.ray_hierarchy


def part_values(item):
    """(T0, E), each (queries, 3): the part attributes (core.contract.PART_ATTRIBUTES) of every
    query of a part with Thin Parts or See-Through (``part.thin_values``; 0 elsewhere): its
    transmittance at normal incidence and its thin exit's normalisation (core.prepass_math.thin_exit)
    from the part's thickness at the query (``query_thickness``) and the extinction of the
    material's densest layer (core.medium.densest_extinction)."""
    t0, exit_norm = (np.zeros((len(item.query_positions), 3)) for _ in range(2))
    parts = [part for part in item.parts if part.thin_values]
    if not parts or measure_thickness(item) is None:
        return t0, exit_norm
    thickness = query_thickness(item)
    for part in parts:
        rows = slice(part.first, part.first + part.count)
        t0[rows], exit_norm[rows] = pm.thin_exit(medium.densest_extinction(part.settings), thickness[rows])
    item.info["transmitting_share"] = float(np.mean(t0.max(axis=1) > 0.0)) if len(t0) else 0.0
    return t0, exit_norm


def query_thickness(item):
    """(queries,) the thickness at the queries (``measure_thickness`` first): an evaluated vertex's is
    its sample's (the refined sample mesh keeps the evaluated vertices first and in order: bmesh's
    subdivision appends the new ones; checked on the positions, else every query casts its own
    ray), a UV route texel's its own ray's."""
    queries = item.query_positions
    sample_of = np.full(len(queries), -1, np.int64)
    for part in item.parts:
        rows = np.arange(part.first, part.first + part.count)
        if part.vertices is not None:                 # several materials: each its own vertices
            sample_of[rows] = part.vertices
        else:                                         # every evaluated vertex, then the UV texels
            vertices = part.uv["first"] if part.uv else part.count
            sample_of[rows[:vertices]] = np.arange(vertices)
    known = np.flatnonzero(sample_of >= 0)
    if len(known) and not np.allclose(item.positions[sample_of[known]], queries[known], rtol=0.0, atol=1e-9):
        sample_of[:], known = -1, known[:0]
    out = np.full(len(queries), np.inf)
    out[known] = item.thickness[sample_of[known]]
    rays = np.flatnonzero(sample_of < 0)
    if len(rays):
        tris, offset = item.thickness_rays
        out[rays] = raycast.inward_thickness(queries[rays], item.query_normals[rays], item.positions, tris,
                                             thin_reach(item.parts), offset, hierarchy=hierarchy(item))
    return out


def thin_reach(parts):
    """The largest thickness at which any of the parts' diffusion tables (their media,
    ``part.media``) still lets through THIN_FRACTION of its reflectance, or its densest medium
    TRANSMITTANCE_FLOOR of the light along a straight path (the part attributes): rays are cast that
    far (beyond, every part is thick)."""
    reach = 0.0
    for part in parts:
        if part.thin_values:             # the light crossing it: where its transmittance still counts
            reach = max(reach, math.log(1.0 / pm.TRANSMITTANCE_FLOOR) /
                        max(float(np.min(medium.densest_extinction(part.settings))), 1e-12))
        if not part.settings["thin_parts"]:
            continue
        for key, values in (part.media or {}).items():
            if key != SINGLE_TABLE:      # single scattering reaches less far than diffusion
                reach = max(reach, float(np.max(slab.thin_limit(values[0], values[1], values[2], THIN_FRACTION))))
    return reach


def corner_normals(mesh):
    """(corners, 3) the face corners' normals (split normals: flat faces and sharp edges as they
    shade), object space; None where the Blender version has none (compat)."""
    data = getattr(mesh, "corner_normals", None)
    if data is None or len(data) != len(mesh.loops):
        return None
    out = np.empty(len(mesh.loops) * 3, np.float64)
    data.foreach_get("vector", out)
    return out.reshape(-1, 3)


def corner_arrays(mesh):
    """(vertex index, material slot) of every face corner of a mesh."""
    corner_vertex = np.empty(len(mesh.loops), np.int64)
    mesh.loops.foreach_get("vertex_index", corner_vertex)
    face_slot = np.empty(len(mesh.polygons), np.int64)
    mesh.polygons.foreach_get("material_index", face_slot)
    loop_total = np.empty(len(mesh.polygons), np.int64)
    mesh.polygons.foreach_get("loop_total", loop_total)
    return corner_vertex, np.repeat(face_slot, loop_total)
