"""Scene queries of the prepass: which objects take part, their checks, the camera, mesh arrays.

Everything here only reads Blender data; the checks raise SwissSSSError before anything changes.
"""
import bpy
import numpy as np

from . import compat
from ..core import settings as plain_settings
from ..core.contract import PREPASS_FLAG, SSS_COMPONENTS
from ..core.errors import SwissSSSError
from .material import read_settings, swiss_materials
from .view_layers import rendered_view_layers

RESULT_DOMAINS = ("POINT", "CORNER")   # one S(wi)SS material on the object: point; several: face corner
TEMP_PREFIX = "SwissSSS prepass "      # the prepass's temporary copies (prepass_samples)


def takes_part(obj):
    """Whether an object (None: one removed since its view layer was synced) is a prepass object:
    a mesh that renders and uses an S(wi)SS material."""
    return obj is not None and obj.type == 'MESH' and not obj.hide_render and bool(swiss_materials(obj))


def prepass_objects(scene, view_layer, selected_only=False):
    """Mesh objects of the view layer that use an S(wi)SS material and render. (An object removed
    since the view layer was last synced reads as None there: skipped.)"""
    out = []
    for obj in view_layer.objects:
        if not takes_part(obj):
            continue
        if selected_only and not obj.select_get(view_layer=view_layer):
            continue
        out.append(obj)
    return out


def prepass_view_layers(scene, selected_only=False, sync=True):
    """[(view layer, [objects])]: every S(wi)SS object a render of ``scene`` renders, once, with the
    first rendered view layer that renders it: its prepass sees that view layer's lights and
    shadow casters (docs/compositing.md §5). View layers left with no object are left out.
    ``sync`` False: only reads (membership from the layer collections, ``renders``), for the
    render thread and the panel; the objects then come in the scene's order."""
    seen, out, candidates = set(), [], None
    for view_layer in rendered_view_layers(scene):
        if sync:
            view_layer.update()           # its object list follows collection exclusion once synced
            objects = prepass_objects(scene, view_layer, selected_only)
        else:
            if candidates is None:
                candidates = [o for o in scene.objects if takes_part(o)]
            objects = [o for o in candidates if renders(view_layer, o)]
        objects = [o for o in objects if o.name not in seen]
        seen.update(o.name for o in objects)
        if objects:
            out.append((view_layer, objects))
    return out


def view_layer_of(scene, obj, fallback=None):
    """The view layer whose lights and shadow casters ``obj``'s prepass sees (prepass_view_layers);
    ``fallback`` (else the scene's first) when no rendered view layer renders it."""
    for view_layer in rendered_view_layers(scene):
        if renders(view_layer, obj):
            return view_layer
    return fallback or scene.view_layers[0]


def renders(view_layer, obj):
    """Whether ``view_layer`` holds ``obj``: it is in a collection the view layer does not exclude
    (read from the layer collections, so right even before the view layer is synced)."""
    users = {c.as_pointer() for c in obj.users_collection}
    stack = [view_layer.layer_collection]
    while stack:
        layer_collection = stack.pop()
        if layer_collection.exclude:
            continue
        if layer_collection.collection.as_pointer() in users:
            return True
        stack.extend(layer_collection.children)
    return False


def nothing_to_compute(view_layer, selected_only):
    """Why prepass_objects found no object, as the message the user sees."""
    candidates = [o for o in view_layer.objects if o.type == 'MESH' and swiss_materials(o)]
    hidden = [o.name for o in candidates if o.hide_render]
    if hidden:
        return ("no mesh object to compute: {} {} hidden from rendering (enable Render in the outliner's "
                "restriction toggles, or pass objects=)".format(", ".join(repr(n) for n in hidden[:5]),
                                                                "is" if len(hidden) == 1 else "are"))
    if selected_only and candidates:
        return "no selected mesh object uses an enabled S(wi)SS material (select one, or choose All)"
    return "no mesh object uses an enabled S(wi)SS material (set one up with Set Up S(wi)SS Material)"


def check_objects(scene, objects):
    """[(object, [(material, slots)])] of objects the prepass can take (the S(wi)SS materials in slot
    order); SwissSSSError naming the first that it cannot (not a mesh, linked, not in the scene, no
    S(wi)SS material, an attribute of ours taken by another type, invalid settings). Objects may
    use several S(wi)SS materials and may share their mesh (linked duplicates)."""
    out = []
    for obj in objects:
        if obj is None or obj.type != 'MESH':
            raise SwissSSSError("object {!r} is not a mesh; the prepass writes mesh attributes".format(
                getattr(obj, "name", obj)))
        if compat.is_linked_data(obj) or compat.is_linked_data(obj.data):
            raise SwissSSSError("object {!r} (or its mesh) is linked from a library and read-only".format(obj.name))
        if scene.objects.get(obj.name) is not obj:
            raise SwissSSSError("object {!r} is not in the scene {!r}".format(obj.name, scene.name))
        found = swiss_materials(obj)
        if not found:
            raise SwissSSSError("object {!r} uses no enabled S(wi)SS material".format(obj.name))
        for name in SSS_COMPONENTS:
            existing = obj.data.attributes.get(name)
            if existing is not None and (existing.data_type != 'FLOAT_COLOR' or existing.domain not in RESULT_DOMAINS):
                raise SwissSSSError("mesh {!r} already has an attribute {!r} of type {} on {}; the prepass "
                                    "needs that name for a FLOAT_COLOR point or face-corner attribute: rename "
                                    "it".format(obj.data.name, name, existing.data_type, existing.domain))
        flag = obj.data.attributes.get(PREPASS_FLAG)
        if flag is not None and (flag.data_type != 'FLOAT' or flag.domain != 'POINT'):
            raise SwissSSSError("mesh {!r} has an attribute {!r} that is not a FLOAT point attribute".format(
                obj.data.name, PREPASS_FLAG))
        parts = sorted(found.items(), key=lambda pair: pair[1][0])
        for material, _slots in parts:
            errors = plain_settings.validate(read_settings(material))
            if errors:
                raise SwissSSSError("material {!r}: {}".format(material.name, "; ".join(errors)))
        out.append((obj, parts))
    return out


def mesh_shared(obj):
    """True when another object (not a prepass temporary) uses the object's mesh: a linked duplicate,
    whose results cannot live on the shared mesh."""
    mesh = obj.data
    return any(other is not obj and other.data == mesh and not other.name.startswith(TEMP_PREFIX)
               for other in bpy.data.objects if other.type == 'MESH')


def camera_info(scene, depsgraph):
    """The active camera as plain data for prepass_math (None without a camera)."""
    camera = scene.camera
    if camera is None or camera.type != 'CAMERA':
        return None
    evaluated = camera.evaluated_get(depsgraph)
    matrix = np.array(evaluated.matrix_world, dtype=np.float64)
    forward = -matrix[:3, 2]
    forward = forward / max(np.linalg.norm(forward), 1e-300)
    data = evaluated.data
    render = scene.render
    resolution = max(render.resolution_x, render.resolution_y) * render.resolution_percentage / 100.0
    return {"type": "ORTHO" if data.type == 'ORTHO' else "PERSP", "location": matrix[:3, 3].copy(),
            "forward": forward, "fov": float(data.angle), "ortho_scale": float(data.ortho_scale),
            "resolution": max(resolution, 1.0)}


def mesh_arrays(mesh):
    """(positions (V, 3), normals (V, 3), triangles (T, 3), material index (T,)) of a mesh, object space."""
    n = len(mesh.vertices)
    co = np.empty(n * 3, np.float64)
    mesh.vertices.foreach_get("co", co)
    normals = np.empty(n * 3, np.float64)
    mesh.vertices.foreach_get("normal", normals)
    mesh.calc_loop_triangles()
    t = len(mesh.loop_triangles)
    tris = np.empty(t * 3, np.int64)
    mesh.loop_triangles.foreach_get("vertices", tris)
    material_index = np.empty(t, np.int64)
    mesh.loop_triangles.foreach_get("material_index", material_index)
    return co.reshape(n, 3), normals.reshape(n, 3), tris.reshape(t, 3), material_index
