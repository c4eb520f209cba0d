"""What a prepass result of an object depends on in the scene, and whether it is still current.

``scene_fingerprint`` hashes what the results saw besides the tables (frame, camera, lights, world,
the object's placement and modifiers); the prepass stores it on the object and in its cache key.
``prepass_details`` compares both hashes for the panel; ``results_not_current`` lists, per object the
prepass of a scene computes, why its results cannot be rendered as they are (plain renders,
render_guard); ``warnings_for`` lists what the panel warns of.
"""
import hashlib
import json

import bpy

from . import lut_images, material as materials
from .prepass_scene import prepass_objects
from .prepass_transfer import MODIFIER_NAME as TRANSFER_MODIFIER_NAME
from ..core import settings as plain_settings, state
from ..core.contract import LAYERS, PREPASS_FLAG, PREPASS_HASH_PROPERTY, PREPASS_SCENE_PROPERTY, SSS_COMPONENTS

def _rounded_values(values):
    return [float("{:.6g}".format(float(v))) for v in values]


def scene_fingerprint(scene, obj):
    """Hash of what a prepass result of ``obj`` depends on besides the tables: the frame, the
    camera (front/back), the object's placement, mesh size and render modifiers, and every
    render-visible light (placement, type, colour, energy, shape) and the world colour. Other
    objects casting shadows are not covered (docs/prepass.md §9). Cheap: the panel calls it."""
    def matrix(o):
        return _rounded_values(v for row in o.matrix_world for v in row)
    parts = {"frame": scene.frame_current}
    camera = scene.camera
    if camera is not None:
        d = camera.data
        parts["camera"] = [camera.name, matrix(camera), getattr(d, "type", ""), _rounded_values(
            [getattr(d, k, 0.0) for k in ("lens", "ortho_scale", "sensor_width", "sensor_height", "shift_x",
                                          "shift_y")])]
    render = scene.render
    parts["resolution"] = [render.resolution_x, render.resolution_y, render.resolution_percentage]
    data = getattr(obj, "data", None)
    parts["object"] = [matrix(obj), len(getattr(data, "vertices", ())),
                       [(m.name, m.type, bool(m.show_render)) for m in obj.modifiers
                        if m.name != TRANSFER_MODIFIER_NAME]]   # ours, not part of what the user set
    lights = []
    for light in scene.objects:
        if light.type != 'LIGHT' or light.hide_render:
            continue
        d = light.data
        shape = [getattr(d, k, 0.0) for k in ("shadow_soft_size", "size", "size_y", "spot_size", "spot_blend",
                                               "angle") if isinstance(getattr(d, k, None), (int, float))]
        lights.append([light.name, d.type, matrix(light), _rounded_values(d.color), _rounded_values([d.energy]),
                       _rounded_values(shape)])
    parts["lights"] = sorted(lights)
    world = scene.world
    if world is not None:
        parts["world"] = _rounded_values(world.color)
    return hashlib.sha1(json.dumps(parts, sort_keys=True).encode("utf-8")).hexdigest()


def prepass_details(material, settings=None, scene=None):
    """(state, reason): state 'NONE' (no object has a prepass result), 'DONE' or 'STALE'; reason
    says what went stale ('' unless STALE).

    The prepass writes the attributes named after the AOV contract and stores
    ``state.prepass_hash(settings)`` on the object as ``PREPASS_HASH_PROPERTY`` (tables and
    components) and ``scene_fingerprint`` as ``PREPASS_SCENE_PROPERTY`` (frame, camera, lights,
    placement). With ``scene`` None the context's scene is used.
    """
    settings = settings or materials.read_settings(material)
    digest = state.prepass_hash(settings)
    scene = scene if scene is not None else getattr(bpy.context, "scene", None)
    found = False
    for ob in materials.objects_using(material):
        data = getattr(ob, "data", None)
        attributes = getattr(data, "attributes", None)
        if attributes is None or not any(name in attributes for name in SSS_COMPONENTS):
            continue
        found = True
        if ob.get(PREPASS_HASH_PROPERTY) != digest:
            return "STALE", "{}: made with other profile tables or components".format(ob.name)
        if scene is not None and ob.get(PREPASS_SCENE_PROPERTY) is not None and \
                ob.get(PREPASS_SCENE_PROPERTY) != scene_fingerprint(scene, ob):
            return "STALE", "{}: the frame, camera, lights or the object changed since".format(ob.name)
    return ("DONE" if found else "NONE"), ""


def results_not_current(scene, view_layer=None):
    """[(object name, why)] for every object the prepass of ``scene`` computes (its first view layer
    unless given: the one every S(wi)SS command uses) whose results are not those of this frame:
    none written, made with other profile tables or components, or at another frame, camera, lights
    or placement (the scene fingerprint). An object whose material has no SSS component switched on,
    or renders its Live Preview (which reads no results), is left out. Only reads Blender data."""
    view_layer = view_layer or scene.view_layers[0]
    out, digests = [], {}
    for obj in prepass_objects(scene, view_layer):
        material = next(iter(materials.swiss_materials(obj)))
        if material.name not in digests:
            settings = materials.read_settings(material)
            computed = [c for c in plain_settings.components(settings) if c in SSS_COMPONENTS]
            # Live Preview renders Cycles' subsurface whatever the results are: nothing to be current.
            digests[material.name] = state.prepass_hash(settings) if computed and not settings["live_preview"] \
                else None
        digest = digests[material.name]
        if digest is None:
            continue
        attributes = obj.data.attributes
        if PREPASS_FLAG not in attributes or not any(name in attributes for name in SSS_COMPONENTS):
            out.append((obj.name, "no prepass results"))
        elif obj.get(PREPASS_HASH_PROPERTY) != digest:
            out.append((obj.name, "results made with other profile tables or components"))
        elif obj.get(PREPASS_SCENE_PROPERTY) != scene_fingerprint(scene, obj):
            out.append((obj.name, "results made at another frame, or the camera, lights or the object changed "
                                  "since"))
    return out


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
    return messages
