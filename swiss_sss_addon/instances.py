"""Instances of S(wi)SS objects, and making them real so that each gets its own illumination.

Cycles renders every instance of an object (collection instances, vertex/face instancing, particle
instances, Geometry Nodes instances) with that object's one mesh, so the prepass results, stored
per vertex, are the same on every instance: an instance in shadow would show the SSS of the lit
source. ``instanced`` finds them (the prepass and the panel warn); ``make_instances_real``
replaces an instancer's instances by linked duplicates (objects sharing the source's mesh, its
modifiers kept), which the prepass computes one by one through their own transfer modifiers.

* collection instances, vertex/face instancing: Blender's Make Instances Real (the copies are
  parented to the instancer, so moving it moves them; its instancing is switched off);
* particle instances: the same, and the instancing particle systems' modifiers are switched off for
  render and viewport;
* Geometry Nodes instances of objects: one copy per instance at its place on this frame, and a
  Geometry Nodes modifier ``S(wi)SS Realised Instances`` last on the host that removes its
  instances (remove the modifier and the copies to go back). Hosts whose instances are not all
  objects (a mesh primitive or a collection instanced in the node tree) are refused.

The copies are static where the instancing was procedural (particles, Geometry Nodes: placed as on
the current frame). Undo (Ctrl+Z) restores everything made by the operator.
"""
import bpy

from ..core.errors import SwissSSSError
from .material import swiss_materials

KINDS = ("COLLECTION", "VERTS", "FACES", "PARTICLES", "GEOMETRY_NODES")
LABELS = {"COLLECTION": "collection instance", "VERTS": "vertex instancing", "FACES": "face instancing",
          "PARTICLES": "particle instances", "GEOMETRY_NODES": "Geometry Nodes instances"}
REMOVE_MODIFIER = "S(wi)SS Realised Instances"
REMOVE_GROUP = "S(wi)SS Remove Instances"
MARK = "swiss_sss_realised"


def _particle_systems(host):
    return [m for m in host.modifiers if m.type == 'PARTICLE_SYSTEM' and m.show_render and
            m.particle_system.settings.render_type in {'OBJECT', 'COLLECTION'}]


def kind_of(instancer):
    """How ``instancer`` makes its instances (one of KINDS), or None."""
    if instancer is None:
        return None
    if instancer.instance_type in {'COLLECTION', 'VERTS', 'FACES'} and \
            (instancer.instance_type != 'COLLECTION' or instancer.instance_collection is not None):
        return instancer.instance_type
    if _particle_systems(instancer):
        return "PARTICLES"
    if any(m.type == 'NODES' and m.show_render for m in instancer.modifiers):
        return "GEOMETRY_NODES"
    return None


def _instances(depsgraph):
    """{instancer name: [(source object (original), world matrix, is an object instance)]}."""
    out = {}
    for instance in depsgraph.object_instances:
        if not instance.is_instance or instance.parent is None:
            continue
        parent = instance.parent.original
        source = instance.object.original
        # A Geometry Nodes instance of geometry made in the node tree reads as the host itself.
        out.setdefault(parent.name, []).append((source, instance.matrix_world.copy(), source is not parent))
    return out


def instanced(depsgraph):
    """[(source name, instancer name, kind, count)] of the instances of S(wi)SS objects, sorted.
    Instancers hidden from rendering are left out."""
    rows = []
    for parent_name, found in sorted(_instances(depsgraph).items()):
        instancer = bpy.data.objects.get(parent_name)
        if instancer is None or instancer.hide_render:
            continue
        counts = {}
        for source, _matrix, is_object in found:
            if is_object and source.type == 'MESH' and swiss_materials(source):
                counts[source.name] = counts.get(source.name, 0) + 1
        rows.extend((name, parent_name, kind_of(instancer), n) for name, n in sorted(counts.items()))
    return rows


def warning(rows, limit=3):
    """The prepass's and the panel's message for ``instanced`` rows ('' for none)."""
    if not rows:
        return ""
    parts = ["{!r} {} time{} by {!r} ({})".format(source, n, "" if n == 1 else "s", instancer,
                                                  LABELS.get(kind, "instances"))
             for source, instancer, kind, n in rows[:limit]]
    more = " and {} more".format(len(rows) - limit) if len(rows) > limit else ""
    return ("instanced S(wi)SS objects: {}{}; every instance renders its source's results, not its own "
            "illumination: make them real (Object > Apply > S(wi)SS Make Instances Real, or "
            "api.make_instances_real) to compute each".format(", ".join(parts), more))


def _remove_group():
    group = bpy.data.node_groups.get(REMOVE_GROUP)
    if group is not None and group.get(MARK):
        return group
    group = bpy.data.node_groups.new(REMOVE_GROUP, 'GeometryNodeTree')
    group.interface.new_socket("Geometry", in_out='INPUT', socket_type='NodeSocketGeometry')
    group.interface.new_socket("Geometry", in_out='OUTPUT', socket_type='NodeSocketGeometry')
    group_in, group_out = group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput")
    delete = group.nodes.new("GeometryNodeDeleteGeometry")
    delete.domain = 'INSTANCE'
    group.links.new(group_in.outputs[0], delete.inputs["Geometry"])
    group.links.new(delete.outputs[0], group_out.inputs[0])
    group[MARK] = 1
    return group


def _collections_of(obj, scene):
    inside = set(scene.collection.children_recursive)
    return [c for c in obj.users_collection if c == scene.collection or c in inside] or [scene.collection]


def make_instances_real(scene, view_layer, instancers=None, context=None):
    """Replace the instances of S(wi)SS objects by linked duplicates (see the module's notes).

    instancers: objects (or names) to convert; None: every instancer of an S(wi)SS object in the
    view layer. Returns {instancer name: number of objects made}. Everything is checked first: an
    instancer that cannot be converted (linked from a library, Geometry Nodes instances that are not
    objects) raises SwissSSSError before anything changes.
    """
    context = context or bpy.context
    depsgraph = context.evaluated_depsgraph_get()
    found = _instances(depsgraph)
    rows = instanced(depsgraph)
    wanted = sorted({instancer for _s, instancer, _k, _n in rows}) if instancers is None else \
        [getattr(o, "name", o) for o in instancers]
    plan = []
    for name in wanted:
        instancer = bpy.data.objects.get(name)
        if instancer is None or scene.objects.get(name) is not instancer:
            raise SwissSSSError("instancer {!r} is not an object of the scene {!r}".format(name, scene.name))
        kind = kind_of(instancer)
        if kind is None or name not in found:
            raise SwissSSSError("object {!r} makes no instances (no collection instance, vertex/face instancing, "
                                "instancing particles or Geometry Nodes instances)".format(name))
        if instancer.library is not None or getattr(instancer, "override_library", None) is not None:
            raise SwissSSSError("instancer {!r} is linked from a library: make it local first".format(name))
        if kind == "GEOMETRY_NODES" and not all(is_object for _s, _m, is_object in found[name]):
            raise SwissSSSError("the Geometry Nodes of {!r} instance geometry that is not an object (a primitive, "
                                "a collection or realised geometry): add a Realize Instances node before its "
                                "output instead, or instance objects only".format(name))
        plan.append((instancer, kind))
    made = {}
    for instancer, kind in plan:
        if kind == "GEOMETRY_NODES":
            made[instancer.name] = _copy_geometry_nodes_instances(scene, instancer, found[instancer.name])
        else:
            made[instancer.name] = _make_real(context, view_layer, instancer)
            if kind == "PARTICLES":
                for modifier in _particle_systems(instancer):
                    modifier.show_render = modifier.show_viewport = False
    view_layer.update()
    return made


def _make_real(context, view_layer, instancer):
    before = set(bpy.data.objects)
    with context.temp_override(view_layer=view_layer, active_object=instancer, object=instancer,
                               selected_objects=[instancer], selected_editable_objects=[instancer]):
        result = bpy.ops.object.duplicates_make_real(use_base_parent=True, use_hierarchy=True)
    if 'FINISHED' not in result:
        raise SwissSSSError("Make Instances Real did not finish for {!r} ({})".format(instancer.name, result))
    created = [o for o in bpy.data.objects if o not in before]
    for obj in created:
        obj[MARK] = instancer.name
    return len(created)


def _copy_geometry_nodes_instances(scene, host, found):
    collections = _collections_of(host, scene)
    count = 0
    for source, matrix, _is_object in found:
        copy = source.copy()                     # shares the mesh: a linked duplicate, its modifiers kept
        copy.parent = None
        copy.animation_data_clear()
        copy.matrix_world = matrix
        copy.hide_render = copy.hide_viewport = False      # a hidden source still renders its instances
        copy[MARK] = host.name
        for collection in collections:
            collection.objects.link(copy)
        count += 1
    modifier = host.modifiers.get(REMOVE_MODIFIER) or host.modifiers.new(REMOVE_MODIFIER, 'NODES')
    modifier.node_group = _remove_group()
    while host.modifiers[-1] != modifier:
        host.modifiers.move(list(host.modifiers).index(modifier), len(host.modifiers) - 1)
    return count
