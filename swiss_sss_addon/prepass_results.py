"""Step 5 of the prepass, the only one that changes the user's data: the results on the objects.

Per object: FLOAT_COLOR point attributes named after the AOV contract, ``sss_prepass`` = 1, the
prepass hash and the scene fingerprint on the object, and the cache file. Objects whose modifiers
change the topology get their results through the transfer modifier (``prepass_transfer``); a
coarse mesh with a UV map also gets one float image per component (the UV route, docs/prepass.md §6).
"""
import bpy
import numpy as np

from . import compat, nodes, prepass_transfer as transfer
from ..core import exr, prepass_math as pm, uv_route
from ..core.contract import (FINAL_QUALITY, PREPASS_FLAG, PREPASS_HASH_PROPERTY, PREPASS_QUALITY_PROPERTY,
                             PART_ATTRIBUTES, PREPASS_SCENE_PROPERTY, UV_ROUTE_FLAG, datablock_name)
from ..core.errors import ExrError
from .light_groups import HELPER_MARK
from .material import group_nodes
from .prepass_cache import cache_digest, cache_path
from .prepass_samples import corner_arrays
from .scene_state import scene_fingerprint

TEXTURE_NODE = "SwissSSS prepass texture "   # + component (UV route)
UV_NODE = "SwissSSS prepass UV"
IMAGE_MARK = "swiss_sss_prepass_image"
LIGHT_GROUP_NAMES_PROPERTY = "swiss_sss_light_group_attributes"   # object: the light-group attributes we wrote


def commit(items, scene, view_layer, folder, write_cache_files, warn, report, quality=FINAL_QUALITY):
    """Write every item's results (cached or computed) to its object; report[name] = item.info;
    ``quality`` (PREVIEW_QUALITY or FINAL_QUALITY) is stored as PREPASS_QUALITY_PROPERTY."""
    frame = scene.frame_current
    unwritten = []                     # (path, error): one warning for all, after the loop
    for item in items:
        _write_results(item)
    # The fingerprint: the scene as the prepass began (item.shared), and each object as it is now
    # that its transfer modifier is in place (appending that Geometry Nodes modifier changed the
    # evaluated object's bounds, measured on 5.3.1: the first prepass read as stale at once).
    view_layer.update()
    for item in items:
        obj = item.obj
        item.fingerprint = scene_fingerprint(scene, obj, view_layer, shared=item.shared)
        obj[PREPASS_HASH_PROPERTY] = item.digest
        obj[PREPASS_SCENE_PROPERTY] = item.fingerprint
        obj[PREPASS_QUALITY_PROPERTY] = FINAL_QUALITY if item.cached is not None else quality   # caches are final
        item.info["components"] = list(item.components)
        if write_cache_files and item.cached is None and item.names:
            path = cache_path(folder, obj, frame)
            try:
                exr.write_cache(path, {c: item.queried[c] for c in item.names},
                                cache_digest(item.digest, item.fingerprint), frame)
                item.info["cache"] = path
            except (ExrError, OSError, RuntimeError) as error:  # a cache is optional: warn, keep the results
                unwritten.append((path, getattr(error, "strerror", None) or str(error)))
        report[obj.name] = item.info
    if unwritten:
        path, reason = unwritten[0]
        more = " and {} other object{}".format(len(unwritten) - 1, "s" if len(unwritten) > 2 else "") \
            if len(unwritten) > 1 else ""
        warn("could not write the prepass cache {}{} ({}): the results are in the scene, but the next run "
             "with Use Cache computes them again; choose a writable Cache Folder".format(path, more, reason))


def _write_results(item):
    """One object's attributes, flag, transfer modifier and UV images."""
    obj, mesh = item.obj, item.obj.data
    results = item.cached if item.cached is not None else item.results
    queried = results
    if item.several:
        # Several materials: per face corner, each corner its own material's result at its vertex.
        evaluated = corner_results(item, results, item.corner_vertex, item.corner_slot)
        if item.query_index is not None:
            transfer.write(obj, item.evaluated_points[item.corner_vertex], evaluated, domain='CORNER')
            base_vertex, base_slot = corner_arrays(mesh)       # the base mesh's fallback
            evaluated = corner_results(item, results, item.query_index[base_vertex], base_slot)
        else:
            transfer.remove(obj)
        domain = 'CORNER'
    else:
        if item.query_index is not None:
            transfer.write(obj, item.evaluated_points, {c: results[c] for c in item.names})
            evaluated = {c: results[c][item.query_index] for c in item.names}   # base-mesh fallback
        else:
            transfer.remove(obj)
            evaluated = results
        domain = 'POINT'
    count = len(mesh.vertices) if domain == 'POINT' else len(mesh.loops)
    colors = mesh.color_attributes
    active_name = colors.active_color_name if colors.active_color else None
    render_name = colors[colors.render_color_index].name if 0 <= colors.render_color_index < len(colors) else None
    for component in item.names:
        values = np.ones((count, 4), np.float32)
        values[:, :3] = pm.sanitize(evaluated[component])[:count]
        attribute = colors.get(component)
        if attribute is not None and attribute.domain != domain:   # the object's number of materials changed
            colors.remove(attribute)
            attribute = None
        if attribute is None:
            attribute = colors.new(component, 'FLOAT_COLOR', domain)
        attribute.data.foreach_set("color", values.ravel())
    written = [n for n in item.names if n not in item.components]
    for stale in obj.get(LIGHT_GROUP_NAMES_PROPERTY, ()):      # ours from a light group that is gone
        if stale not in written and stale in colors:
            colors.remove(colors[stale])
    obj[LIGHT_GROUP_NAMES_PROPERTY] = written
    flag = mesh.attributes.get(PREPASS_FLAG)
    if flag is None:
        flag = mesh.attributes.new(PREPASS_FLAG, 'FLOAT', 'POINT')
    flag.data.foreach_set("value", np.ones(len(mesh.vertices), np.float32))
    commit_uv(item, evaluated)
    if active_name is not None and active_name in colors:
        colors.active_color = colors[active_name]
    if render_name is not None and render_name in colors:
        colors.render_color_index = list(colors).index(colors[render_name])
    mesh.update()
    item.queried = queried


def corner_results(item, results, corner_vertex, corner_slot):
    """{component: (corners, 3)}: each corner the result of its face's material at its vertex
    (``corner_vertex``: evaluated vertex indices), 0 where its slot holds no S(wi)SS material."""
    rows = np.full(len(corner_vertex), -1, np.int64)
    size = 1 + max([int(corner_vertex.max()) if len(corner_vertex) else 0] +
                   [int(p.vertices.max()) for p in item.parts if len(p.vertices)])
    for part in item.parts:
        row_of = np.full(size, -1, np.int64)
        row_of[part.vertices] = part.first + np.arange(len(part.vertices))
        mine = np.isin(corner_slot, part.slots)
        rows[mine] = row_of[corner_vertex[mine]]
    found = rows >= 0
    out = {}
    for component in item.names:
        values = np.zeros((len(rows), 3), np.float64)
        values[found] = np.asarray(results[component])[rows[found], :3]
        out[component] = values
    return out


def commit_uv(item, results):
    """UV route: one float image per component (packed, Non-Color), an Image Texture per component
    in the material feeding the group's "<component> Texture" input, and ``sss_prepass_uv`` = 1
    on the mesh; any other route sets that flag to 0 (the attributes are read again)."""
    obj, mesh = item.obj, item.obj.data
    flag = mesh.attributes.get(UV_ROUTE_FLAG)
    uv = item.parts[0].uv if not item.several else None
    if uv is None:
        if flag is not None:
            flag.data.foreach_set("value", np.zeros(len(mesh.vertices), np.float32))
        return
    if flag is None:
        flag = mesh.attributes.new(UV_ROUTE_FLAG, 'FLOAT', 'POINT')
    flag.data.foreach_set("value", np.ones(len(mesh.vertices), np.float32))
    size, texels, first = uv["size"], uv["texels"], uv["first"]
    tree = item.material.node_tree
    group = group_nodes(item.material)[0]
    uv_node = tree.nodes.get(UV_NODE)
    if uv_node is None:
        uv_node = tree.nodes.new("ShaderNodeUVMap")
        uv_node.name = uv_node.label = UV_NODE
        uv_node.location = (group.location.x - 600, group.location.y - 400)
    uv_node.uv_map = uv["map"]
    images = {}
    helpers = [n for n in tree.nodes if n.get(HELPER_MARK)]
    for number, component in enumerate(n for n in item.names if n not in PART_ATTRIBUTES):  # (smooth: at the vertices)
        pixels = uv_route.uv_image(size, texels, pm.sanitize(results[component][first:first + len(texels)]))
        name = datablock_name("SwissSSS {} {}".format(obj.name, component))
        image = bpy.data.images.get(name)
        if image is not None and (tuple(image.size) != (size, size) or not image.is_float):
            bpy.data.images.remove(image)
            image = None
        if image is None:
            image = bpy.data.images.new(name, size, size, alpha=False, float_buffer=True)
        image.colorspace_settings.name = 'Non-Color'
        image.pixels.foreach_set(pixels.ravel())
        image.update()
        image.pack()
        image[IMAGE_MARK] = obj.name
        node_name = TEXTURE_NODE + component
        node = tree.nodes.get(node_name)
        if node is None:
            node = tree.nodes.new("ShaderNodeTexImage")
            node.name = node.label = node_name
            node.location = (group.location.x - 300, group.location.y - 300 * number - 400)
        node.image, node.interpolation, node.extension = image, 'Linear', 'EXTEND'
        tree.links.new(uv_node.outputs[0], node.inputs[0])
        # The components into the S(wi)SS group, the light groups' shares into the light-group helper.
        for target in (group_nodes(item.material) if component in item.components else helpers):
            socket = next((s for s in target.inputs if s.name == nodes.TEXTURE_INPUT.format(component)), None)
            if socket is not None:
                tree.links.new(compat.socket(node.outputs, "Color"), socket)
        images[component] = image.name
    item.info["images"] = images
