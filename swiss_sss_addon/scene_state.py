"""What a prepass result of an object depends on in the scene, and whether it is still current.

``scene_fingerprint`` hashes what the results saw besides the tables: ``scene_digest`` (frame,
camera, lights and world with their node trees, every render-visible object's placement and
evaluated shape, visibility) and the object's own placement, modifiers and evaluated vertices; the
prepass stores it on the object and in its cache key (docs/prepass.md §1).
``prepass_details`` compares both hashes for the panel; ``results_not_current`` lists, per object the
prepass of a scene computes, why its results cannot be rendered as they are (plain renders,
render_guard); ``warnings_for`` lists what the panel warns of.
"""
import hashlib
import json

import bpy
import numpy as np

from . import changes, compat, instances, light_groups, lut_images, material as materials, scatter_maps
from .prepass_scene import TEMP_PREFIX, prepass_objects, prepass_view_layers, view_layer_of
from .prepass_transfer import MODIFIER_NAME as TRANSFER_MODIFIER_NAME
from ..core import settings as plain_settings, state
from ..core.contract import (LAYERS, PREPASS_FLAG, PREPASS_HASH_PROPERTY, PREPASS_QUALITY_PROPERTY, PREPASS_SCENE_PROPERTY,
                             PREVIEW_QUALITY, SSS_COMPONENTS)

def _rounded_values(values):
    return [float("{:.6g}".format(float(v))) for v in values]


def _matrix(obj):
    return _rounded_values(v for row in obj.matrix_world for v in row)


GEOMETRY_TYPES = {'MESH', 'CURVE', 'SURFACE', 'META', 'FONT', 'CURVES', 'POINTCLOUD', 'VOLUME'}
_NODE_BASE_PROPERTIES = None


def _value(value):
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, float)):
        return _rounded_values([value])[0]
    try:
        return _rounded_values(value)
    except (TypeError, ValueError):
        return getattr(value, "name", type(value).__name__)


def _tree_digest(tree, depth=0):
    """The nodes (type, name, mute, settings, unlinked input values, images, groups) and links of a
    light's or the world's node tree: an edit of its shader changes the light the prepass bakes."""
    global _NODE_BASE_PROPERTIES
    if tree is None:
        return None
    if _NODE_BASE_PROPERTIES is None:
        _NODE_BASE_PROPERTIES = {p.identifier for p in bpy.types.ShaderNode.bl_rna.properties}
    nodes = []
    for node in tree.nodes:
        settings = [(p.identifier, _value(getattr(node, p.identifier, None))) for p in node.bl_rna.properties
                    if p.identifier not in _NODE_BASE_PROPERTIES and not p.is_readonly
                    and p.type in ('ENUM', 'BOOLEAN', 'INT', 'FLOAT')]
        inputs = [_value(getattr(socket, "default_value", None)) for socket in node.inputs if not socket.is_linked]
        entry = [node.bl_idname, node.name, bool(node.mute), settings, inputs]
        image = getattr(node, "image", None)
        if image is not None:
            entry.append([image.name, image.filepath])
        group = getattr(node, "node_tree", None)
        if group is not None and depth < 8:
            entry.append(_tree_digest(group, depth + 1))
        nodes.append(entry)
    links = sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name, l.to_socket.identifier,
                    bool(l.is_muted)) for l in tree.links)
    return [sorted(nodes, key=lambda n: n[1]), links]


def _hidden_by_collections(scene):
    """Names of the objects in a collection hidden from rendering (exclusion: the view layer's
    object list already leaves those out). One pass over the collections: ``users_collection``
    per object scans them all (measured: 1,000 objects took 0.4 s that way)."""
    hidden = set()
    for collection in scene.collection.children_recursive:
        if collection.hide_render:
            hidden.update(o.name for o in collection.all_objects)
    return hidden


def _positions_digest(obj, depsgraph):
    """A hash of every evaluated vertex position (deformation by armatures, shape keys, Geometry
    Nodes with the same vertex count included). Only reads: the render thread calls it."""
    data = obj.evaluated_get(depsgraph).data if depsgraph is not None else obj.data
    positions = np.empty(3 * len(data.vertices), np.float32)
    data.vertices.foreach_get("co", positions)
    return hashlib.sha1(positions.tobytes()).hexdigest()


SUBDIVIDING_MODIFIERS = {'SUBSURF', 'MULTIRES'}


def _cheap_positions(obj):
    """Whether the digest hashes a shadow caster's evaluated vertices: for a mesh unless a
    Subdivision or Multires modifier subdivides it: reading such an evaluated mesh costs
    milliseconds (measured 2.7 ms for a cube under Subdivision level 1, against 0.012 ms without,
    5.3.1), too much for every object of a large scene; its placement and evaluated bounds still
    count."""
    return obj.type == 'MESH' and not any(m.type in SUBDIVIDING_MODIFIERS and m.show_render for m in obj.modifiers)


def scene_digest(scene, view_layer=None):
    """The part of every object's fingerprint that the whole scene shares: frame, camera,
    resolution; every render-visible light of the view layer (placement, data, node tree); the
    world (colour, node tree); every render-visible object that can cast a shadow or bounce light
    (placement and evaluated bounds; collection instances; every evaluated vertex of meshes that no
    modifier subdivides: _cheap_positions; the S(wi)SS objects' geometry is in their own part), in
    the view layer's order. The view layer: its object list (collection exclusion) and depsgraph
    (evaluated geometry, read as it is: never evaluated here); the scene's first when None."""
    view_layer = view_layer or scene.view_layers[0]
    depsgraph = view_layer.depsgraph
    parts = {"frame": scene.frame_current}
    camera = scene.camera
    if camera is not None:
        d = camera.data
        parts["camera"] = [camera.name, _matrix(camera), getattr(d, "type", ""), _rounded_values(
            [getattr(d, k, 0.0) for k in ("lens", "ortho_scale", "sensor_width", "sensor_height", "shift_x",
                                          "shift_y")])]
    render = scene.render
    parts["resolution"] = [render.resolution_x, render.resolution_y, render.resolution_percentage]
    lights, names, numbers, hidden = [], [], [], _hidden_by_collections(scene)
    swiss_objects = {o.name for o in prepass_objects(scene, view_layer)}
    members = []               # light-group members that are not lights (emissive meshes)
    for other in view_layer.objects:
        if other is None or other.hide_render or other.name in hidden or other.name.startswith(TEMP_PREFIX):
            continue
        if other.type != 'LIGHT' and getattr(other, "lightgroup", ""):
            members.append([other.name, other.lightgroup])
        if other.type == 'LIGHT':
            d = other.data
            shape = [getattr(d, k, 0.0) for k in ("shadow_soft_size", "size", "size_y", "spot_size", "spot_blend",
                                                   "angle") if isinstance(getattr(d, k, None), (int, float))]
            lights.append([other.name, d.type, _matrix(other), _rounded_values(d.color), _rounded_values([d.energy]),
                           _rounded_values(shape), _tree_digest(compat.shading_nodes(d)),
                           getattr(other, "lightgroup", ""), bool(getattr(other, "visible_diffuse", True))])
        elif other.type in GEOMETRY_TYPES or (other.instance_type == 'COLLECTION' and other.instance_collection):
            # Placement and evaluated bounds of everything that shadows or bounces light; the
            # S(wi)SS objects' own vertices too (their samples move with them).
            numbers.extend(v for row in other.matrix_world for v in row)
            if other.name in swiss_objects:       # its geometry is in its own part (scene_fingerprint)
                names.append([other.name, other.type])
                continue
            evaluated = other.evaluated_get(depsgraph) if depsgraph is not None else other
            names.append([other.name, other.type, getattr(other.instance_collection, "name", None),
                          _positions_digest(other, depsgraph) if _cheap_positions(other) else None])
            numbers.extend(v for corner in evaluated.bound_box for v in corner)
    parts["lights"] = sorted(lights)
    parts["objects"] = [names, hashlib.sha1(np.asarray(numbers, np.float32).tobytes()).hexdigest()]
    world = scene.world
    if world is not None:
        parts["world"] = [_rounded_values(world.color), _tree_digest(compat.shading_nodes(world)),
                          getattr(world, "lightgroup", "")]
    # The light groups whose SSS the prepass splits (light_groups.groups: their members count too).
    parts["light_groups"] = light_groups.groups(scene, view_layer, check=False)
    parts["light_group_members"] = sorted(members)
    return hashlib.sha1(json.dumps(parts, sort_keys=True).encode("utf-8")).hexdigest()


_panel_digests = {}           # (scene, view layer) -> (changes.generation(), scene_digest)


def panel_scene_digest(scene, view_layer=None):
    """scene_digest, computed again only after the scene changed (changes.scene_changed ran): the panel draws often, and the
    digest of a large scene takes tens of milliseconds (tools/bench_fingerprint.py). Only the panel
    uses it; the prepass, the cache and plain renders always compute the digest afresh."""
    view_layer = view_layer or scene.view_layers[0]
    key = (scene.name, view_layer.name)
    hit = _panel_digests.get(key)
    if hit is not None and hit[0] == changes.generation():
        return hit[1]
    digest = scene_digest(scene, view_layer)
    _panel_digests[key] = (changes.generation(), digest)
    return digest


def scene_fingerprint(scene, obj, view_layer=None, shared=None):
    """Hash of what a prepass result of ``obj`` depends on besides the tables: ``scene_digest``
    (``shared``, when the caller computed it once for several objects) and the object's own
    placement, vertex count, render modifiers and evaluated vertices (shape keys, armatures,
    modifier settings). Not covered: materials of other objects (their
    bounce colour), textures of lights (docs/prepass.md §9). The view layer: the one the object's
    prepass sees when None (prepass_scene.view_layer_of)."""
    view_layer = view_layer or view_layer_of(scene, obj)
    shared = shared if shared is not None else scene_digest(scene, view_layer)
    data = getattr(obj, "data", None)
    own = [_matrix(obj), len(getattr(data, "vertices", ())),
           [(m.name, m.type, bool(m.show_render)) for m in obj.modifiers
            if m.name != TRANSFER_MODIFIER_NAME],   # ours, not part of what the user set
           _positions_digest(obj, view_layer.depsgraph) if obj.type == 'MESH' else None]
    return hashlib.sha1(json.dumps([shared, own]).encode("utf-8")).hexdigest()


def prepass_details(material, settings=None, scene=None, panel=False):
    """(state, reason): state 'NONE' (no object has a prepass result), 'DONE' or 'STALE'; reason
    says what went stale ('' unless STALE).

    The prepass writes the attributes named after the AOV contract and stores
    ``state.prepass_hash(settings)`` on the object as ``PREPASS_HASH_PROPERTY`` (tables and
    components) and ``scene_fingerprint`` as ``PREPASS_SCENE_PROPERTY`` (frame, camera, lights,
    placement). With ``scene`` None the context's scene is used; ``panel``: the scene part comes
    from panel_scene_digest (recomputed after a change, not on every redraw).
    """
    settings = settings or materials.read_settings(material)
    settings_of = {material.name: (settings, scatter_maps.map_signature(material, settings))}
    scene = scene if scene is not None else getattr(bpy.context, "scene", None)
    found, shared = False, {}
    for ob in materials.objects_using(material):
        data = getattr(ob, "data", None)
        attributes = getattr(data, "attributes", None)
        if attributes is None or not any(name in attributes for name in SSS_COMPONENTS):
            continue
        found = True
        if ob.get(PREPASS_HASH_PROPERTY) != object_digest(ob, settings_of)[0]:
            return "STALE", "{}: made with other profile tables or components".format(ob.name)
        if scene is not None and ob.get(PREPASS_SCENE_PROPERTY) is not None:
            view_layer = view_layer_of(scene, ob)
            if view_layer.name not in shared:
                shared[view_layer.name] = (panel_scene_digest(scene, view_layer) if panel else
                                           scene_digest(scene, view_layer))
            if ob.get(PREPASS_SCENE_PROPERTY) != scene_fingerprint(scene, ob, view_layer,
                                                                    shared=shared[view_layer.name]):
                return "STALE", "{}: the frame, camera, lights, world or a shadowing object changed since".format(ob.name)
    return ("DONE" if found else "NONE"), ""


def results_not_current(scene, view_layer=None, final=False):
    """[(object name, why)] for every object the prepass of ``scene`` computes (every rendered view
    layer's, each with the view layer its prepass sees: prepass_scene.prepass_view_layers; only
    ``view_layer``'s when given) whose results are not those of this frame:
    none written, made with other profile tables or components, or in another scene state (frame,
    camera, lights, world, the object's or a neighbour's placement or geometry: scene_fingerprint). An object whose material has no SSS component switched on,
    or renders its Live Preview (which reads no results), is left out. ``final``: results of the
    look-dev preview (PREVIEW_QUALITY: fewer samples) are listed too. Only reads Blender data."""
    if view_layer is None:
        out = []
        for layer, objects in prepass_view_layers(scene, sync=False):     # reads only (the render thread)
            out.extend(_not_current(scene, layer, objects, final))
        return out
    return _not_current(scene, view_layer, prepass_objects(scene, view_layer), final)


def _not_current(scene, view_layer, objects, final=False):
    out, settings_of, shared = [], {}, None
    for obj in objects:
        digest, read = object_digest(obj, settings_of)
        # Live Preview renders Cycles' subsurface whatever the results are: nothing to be current.
        if not any(not s["live_preview"] and any(c in SSS_COMPONENTS for c in plain_settings.components(s))
                   for s in read):
            continue
        attributes = obj.data.attributes
        if PREPASS_FLAG not in attributes or not any(name in attributes for name in SSS_COMPONENTS):
            out.append((obj.name, "no prepass results"))
            continue
        if obj.get(PREPASS_HASH_PROPERTY) != digest:
            out.append((obj.name, "results made with other profile tables or components"))
            continue
        shared = shared or scene_digest(scene, view_layer)
        if obj.get(PREPASS_SCENE_PROPERTY) != scene_fingerprint(scene, obj, view_layer, shared=shared):
            out.append((obj.name, "results made at another frame, or the camera, lights, world, the object or "
                                  "an object near it changed since"))
        elif final and obj.get(PREPASS_QUALITY_PROPERTY) == PREVIEW_QUALITY:
            out.append((obj.name, "preview-quality results (Update Preview: fewer samples)"))
    return out


def preview_quality(obj):
    """Whether ``obj``'s results come from the look-dev preview (Update Preview, Auto Update)."""
    return obj.get(PREPASS_QUALITY_PROPERTY) == PREVIEW_QUALITY


def object_digest(obj, settings_of=None):
    """(the prepass hash the object's results must carry, [settings of its S(wi)SS materials]):
    ``state.object_prepass_hash`` of its S(wi)SS materials in slot order. ``settings_of``
    {material name: settings} caches what was read (one read per material per call)."""
    settings_of = {} if settings_of is None else settings_of
    parts = []
    for material, slots in sorted(materials.swiss_materials(obj).items(), key=lambda pair: pair[1][0]):
        if material.name not in settings_of:
            settings = materials.read_settings(material)
            settings_of[material.name] = (settings, scatter_maps.map_signature(material, settings))
        settings, signature = settings_of[material.name]
        parts.append((slots, settings, signature))
    return state.object_prepass_hash(parts), [settings for _slots, settings, _signature in parts]


def prepass_state(material, settings=None, scene=None):
    """'NONE', 'DONE' or 'STALE': see prepass_details."""
    return prepass_details(material, settings, scene)[0]


def warnings_for(material, scene):
    """Short messages for the panel: missing camera, models outside their validity."""
    messages = []
    if scene is not None and scene.camera is None:
        messages.append("No active camera: front/back classification needs one")
    settings = materials.read_settings(material)
    for layer_key in LAYERS:
        image = lut_images.table_image(material, layer_key)
        if plain_settings.layer_needed(settings, layer_key) and image is not None and image.get("warnings"):
            messages.extend("{}: {}".format(layer_key, w) for w in image["warnings"].split("\n") if w)
    errors = plain_settings.validate(settings)
    messages.extend(errors)
    if scene is not None:
        rows = [row for row in panel_instances(scene) if material in materials.swiss_materials(bpy.data.objects[row[0]])]
        if rows:
            messages.append(instances.warning(rows, limit=2))
    return messages


_panel_instances = {}         # scene name -> (changes.generation(), instances.instanced rows)


def panel_instances(scene):
    """instances.instanced for the panel, found again only after the scene changed."""
    hit = _panel_instances.get(scene.name)
    if hit is not None and hit[0] == changes.generation():
        return hit[1]
    depsgraph = scene.view_layers[0].depsgraph
    rows = [row for row in instances.instanced(depsgraph) if row[0] in bpy.data.objects] if depsgraph else []
    _panel_instances[scene.name] = (changes.generation(), rows)
    return rows
