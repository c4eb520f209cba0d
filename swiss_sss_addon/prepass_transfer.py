"""Results for objects whose modifiers change the topology (subdivision, mirror, remesh ...).

The node group reads the results through Attribute nodes on the *render* mesh. Point attributes on
the base mesh would reach it only interpolated from the base vertices (a 507-vertex head renders
its SSS at base-mesh resolution). Instead the prepass stores the results on a carrier mesh, a copy
of the evaluated mesh (object space) at prepass time, used by a carrier object that is in no scene,
and adds one Geometry Nodes modifier, last in the stack, "S(wi)SS Prepass": per evaluated vertex it
finds the carrier's nearest vertex (the same vertex while the geometry is the one the prepass saw)
and stores its values under the contract names, plus ``sss_prepass`` = 1. The user's mesh is not
modified; the modifier and the carrier are ours (named, marked) and are reused by later runs.
"""
import bpy
import numpy as np

from ..core.contract import PREPASS_FLAG, SSS_COMPONENTS, datablock_name

GROUP_NAME = "S(wi)SS Prepass Transfer"
GROUP_VERSION = 1
MODIFIER_NAME = "S(wi)SS Prepass"
MARK = "swiss_sss_prepass_transfer"
CARRIER_PREFIX = "SwissSSS prepass data "
DOMAIN_KEY = "swiss_sss_domain"
NAMES_KEY = "swiss_sss_names"          # the attributes it transfers: the components and light groups' shares


def _enabled(sockets, name):
    return next(s for s in sockets if s.name == name and s.enabled)


def ensure_group(obj, carrier, domain='POINT', names=SSS_COMPONENTS):
    """The object's transfer group (one per object: its Object Info node names the carrier).

    domain 'POINT': each evaluated vertex takes the carrier point nearest to it; 'CORNER' (an
    object with several S(wi)SS materials): each evaluated face corner takes the carrier point of
    its index (the carrier holds one point per corner of the evaluated mesh the prepass saw)."""
    name = datablock_name("{} {}".format(GROUP_NAME, obj.name))
    group = bpy.data.node_groups.get(name)
    names = list(names)
    names_key = " ".join(names)
    if group is not None and group.get(MARK) == GROUP_VERSION and group.get(DOMAIN_KEY, 'POINT') == domain and \
            group.get(NAMES_KEY, " ".join(SSS_COMPONENTS)) == names_key:
        info = next(n for n in group.nodes if n.bl_idname == "GeometryNodeObjectInfo")
        info.inputs["Object"].default_value = carrier
        return group
    if group is None:
        group = bpy.data.node_groups.new(name, 'GeometryNodeTree')
    group.nodes.clear()
    group.interface.clear()
    group.interface.new_socket("Geometry", in_out='INPUT', socket_type='NodeSocketGeometry')
    group.interface.new_socket("Geometry", in_out='OUTPUT', socket_type='NodeSocketGeometry')
    n, links = group.nodes, group.links
    group_in = n.new("NodeGroupInput")
    group_out = n.new("NodeGroupOutput")
    info = n.new("GeometryNodeObjectInfo")
    info.transform_space = 'ORIGINAL'
    info.inputs["Object"].default_value = carrier
    if domain == 'POINT':
        position = n.new("GeometryNodeInputPosition")
        nearest = n.new("GeometryNodeSampleNearest")
        nearest.domain = 'POINT'
        links.new(info.outputs["Geometry"], nearest.inputs[0])
        links.new(position.outputs[0], _enabled(nearest.inputs, "Sample Position"))
        index = nearest.outputs["Index"]
    else:
        index = n.new("GeometryNodeInputIndex").outputs[0]
    geometry = group_in.outputs[0]
    for x, name in enumerate(names + [PREPASS_FLAG]):
        data_type = 'FLOAT' if name == PREPASS_FLAG else 'FLOAT_COLOR'
        read = n.new("GeometryNodeInputNamedAttribute")
        read.data_type = data_type
        read.inputs["Name"].default_value = name
        sample = n.new("GeometryNodeSampleIndex")
        sample.data_type, sample.domain = data_type, 'POINT'
        links.new(info.outputs["Geometry"], sample.inputs["Geometry"])
        links.new(_enabled(read.outputs, "Attribute"), _enabled(sample.inputs, "Value"))
        links.new(index, sample.inputs["Index"])
        store = n.new("GeometryNodeStoreNamedAttribute")
        store.data_type, store.domain = data_type, domain
        store.inputs["Name"].default_value = name
        links.new(geometry, store.inputs["Geometry"])
        links.new(_enabled(sample.outputs, "Value"), _enabled(store.inputs, "Value"))
        for node, location in ((read, (200, -200 * x)), (sample, (400, -200 * x)), (store, (600 + 200 * x, 0))):
            node.location = location
        geometry = store.outputs["Geometry"]
    links.new(geometry, group_out.inputs[0])
    group[MARK] = GROUP_VERSION
    group[DOMAIN_KEY] = domain
    group[NAMES_KEY] = names_key
    return group


def carrier_for(obj, create=True):
    name = datablock_name(CARRIER_PREFIX + obj.name)
    carrier = bpy.data.objects.get(name)
    if carrier is None and create:
        carrier = bpy.data.objects.new(name, bpy.data.meshes.new(name))
        carrier[MARK] = obj.name
        carrier.use_fake_user = True
    return carrier


def write(obj, points, values, domain='POINT'):
    """Store ``values`` {component: (V, 3)} at ``points`` (V, 3) on the object's carrier (vertices
    only) and keep the transfer modifier last in its stack. domain 'POINT': the points are the
    evaluated vertices (object space); 'CORNER': one point per evaluated face corner, in corner
    order (at its vertex)."""
    carrier = carrier_for(obj)
    old = carrier.data
    mesh = bpy.data.meshes.new(datablock_name(CARRIER_PREFIX + obj.name))
    count = len(points)
    mesh.vertices.add(count)
    mesh.vertices.foreach_set("co", np.asarray(points, np.float32).ravel())
    for name, array in values.items():
        attribute = mesh.color_attributes.new(name, 'FLOAT_COLOR', 'POINT')
        rgba = np.ones((count, 4), np.float32)
        rgba[:, :3] = array[:count]
        attribute.data.foreach_set("color", rgba.ravel())
    flag = mesh.attributes.new(PREPASS_FLAG, 'FLOAT', 'POINT')
    flag.data.foreach_set("value", np.ones(count, np.float32))
    carrier.data = mesh
    if old is not None and old.users == 0:
        bpy.data.meshes.remove(old)
    modifier = obj.modifiers.get(MODIFIER_NAME)
    if modifier is None or modifier.type != 'NODES':
        modifier = obj.modifiers.new(MODIFIER_NAME, 'NODES')
    names = list(SSS_COMPONENTS) + [n for n in values if n not in SSS_COMPONENTS]
    modifier.node_group = ensure_group(obj, carrier, domain, names)
    while obj.modifiers[-1] != modifier:
        index = list(obj.modifiers).index(modifier)
        obj.modifiers.move(index, len(obj.modifiers) - 1)
    obj.update_tag()
    return modifier


def remove(obj):
    """Take the transfer modifier off an object (its carrier goes when unused)."""
    modifier = obj.modifiers.get(MODIFIER_NAME)
    if modifier is not None:
        group = modifier.node_group
        obj.modifiers.remove(modifier)
        if group is not None and group.get(MARK) is not None and group.users == 0:
            bpy.data.node_groups.remove(group)
    carrier = carrier_for(obj, create=False)
    if carrier is not None:
        mesh = carrier.data
        bpy.data.objects.remove(carrier)
        if mesh is not None and mesh.users == 0:
            bpy.data.meshes.remove(mesh)
