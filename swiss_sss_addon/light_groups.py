"""Per-light-group SSS (docs/compositing.md §3b): which light groups a view layer's prepass splits,
the isolation of one group for its bake, and the AOV Output nodes of the groups in the materials.

The prepass bakes the irradiance once with every light and once per light group with only that
group's emitters on (``isolated``: every other light, emissive mesh and the world stop lighting
diffuse, glossy, transmission and volume rays; they still cast shadows), gathers each, and writes each SSS
component's share of group g as ``<component>_<g>`` (core.contract.light_group_name). The light
that is in no group is not baked: the compositor gives it as the total minus the groups, so the
beauty stays exact at unit weights. In the material, a node group "S(wi)SS Light Groups (...)"
next to the S(wi)SS group writes the AOV ``<component>_<g>`` = the group's attribute × the factor
the S(wi)SS group puts on the component's attribute (its "<component> Factor" output: tint, exit
map, weight), and ``sss_combined_<g>``; on the UV route (docs/prepass.md §6) the share comes from
its own prepass image, fed into the helper's "<component>_<g> Texture" input, as the S(wi)SS
group reads its components.
"""
import bpy

from . import compat
from .material import group_nodes
from .nodes import FACTOR_OUTPUT, TEXTURE_INPUT
from .view_layers import rendered_view_layers
from ..core.contract import (LIGHT_GROUP_NAME_MAX, SSS_COMPONENTS, UNGROUPED, UV_ROUTE_FLAG, datablock_name,
                             light_group_name)
from ..core.errors import SwissSSSError

HELPER_NAME = "S(wi)SS Light Groups"
HELPER_MARK = "swiss_sss_light_groups"        # on the helper tree (its groups) and its node in materials
HELPER_VERSION = 3          # 2: attribute × factor (no division); 3: UV route images
EMISSIVE_SHADERS = {"ShaderNodeEmission": "Strength", "ShaderNodeBsdfPrincipled": "Emission Strength"}


def enabled(scene):
    return bool(getattr(getattr(scene, "swiss_sss", None), "light_group_passes", True))


def _members(scene, view_layer):
    """{group name: number of render-visible emitters in it} over the view layer and world."""
    counts = {}
    for obj in view_layer.objects:
        if obj is None or obj.hide_render:
            continue
        group = getattr(obj, "lightgroup", "")
        if group and is_emitter(obj):
            counts[group] = counts.get(group, 0) + 1
    world = scene.world
    if world is not None and getattr(world, "lightgroup", ""):
        counts[world.lightgroup] = counts.get(world.lightgroup, 0) + 1
    return counts


def groups(scene, view_layer, check=True):
    """The light groups of ``view_layer`` whose SSS the prepass splits: those it declares
    (View Layer > Light Groups) with a render-visible light, emissive mesh or the world in them,
    sorted by name; none when the scene's Light Group SSS Passes is off. A name too
    long for the AOV names is refused (SwissSSSError naming it) unless not ``check``."""
    if not enabled(scene) or not len(getattr(view_layer, "lightgroups", ())):
        return []
    used = _members(scene, view_layer)
    out = sorted(g.name for g in view_layer.lightgroups if used.get(g.name))   # the regrade tool's order too
    for name in out if check else ():
        if name == UNGROUPED:
            raise SwissSSSError("light group {!r} of view layer {!r}: the name is S(wi)SS's for the light in no "
                                "group (sss_combined_{}); rename the light group".format(name, view_layer.name,
                                                                                          UNGROUPED))
        if len(name.encode("utf-8")) > LIGHT_GROUP_NAME_MAX:
            raise SwissSSSError("light group {!r} of view layer {!r}: the name is longer than {} characters, too "
                                "long for its SSS pass names (sss_combined_<group>); shorten it".format(
                                    name, view_layer.name, LIGHT_GROUP_NAME_MAX))
    return out


def scene_groups(scene):
    """The light groups of every rendered view layer (groups), in first-seen order."""
    out = []
    for view_layer in rendered_view_layers(scene):
        out.extend(g for g in groups(scene, view_layer) if g not in out)
    return out


def is_emitter(obj):
    """A light, or an object whose materials emit (emits)."""
    return obj.type == 'LIGHT' or emits(obj)


def emits(obj):
    """Whether a mesh-like object's materials emit light (an Emission shader, or a Principled BSDF
    with emission, whose strength is linked or above 0): a heuristic for the group bakes."""
    for slot in getattr(obj, "material_slots", ()):
        material = slot.material
        tree = compat.shading_nodes(material) if material is not None else None
        if tree is None:
            continue
        for node in tree.nodes:
            socket_name = EMISSIVE_SHADERS.get(node.bl_idname)
            if socket_name is None:
                continue
            socket = next((s for s in node.inputs if s.name == socket_name), None)
            if socket is not None and (socket.is_linked or socket.default_value > 0.0):
                return True
    return False


RAY_VISIBILITY = ("visible_diffuse", "visible_glossy", "visible_transmission", "visible_volume_scatter")
WORLD_VISIBILITY = ("diffuse", "glossy", "transmission", "scatter")


class isolated:
    """Context manager: only ``group``'s emitters light the bake. Every other light, emissive mesh
    and the world (unless in the group) stop lighting diffuse, glossy, transmission and volume
    rays (so no light leaks in through a bounce off a glossy surface); shadow rays still see them.
    Everything is given back on exit, and by ``restore`` (the job's cleanup list) should the exit
    not run; each change is recorded before it is made."""

    def __init__(self, scene, view_layer, group, restore):
        self.scene, self.view_layer, self.group, self.restore = scene, view_layer, group, restore
        self.changed = []              # (id block or settings, attribute)

    def _off(self, owner, attribute):
        if getattr(owner, attribute, False):
            self.changed.append((owner, attribute))
            setattr(owner, attribute, False)

    def __enter__(self):
        self.restore.append(self._give_back)
        try:
            for obj in self.view_layer.objects:
                if obj is None or obj.hide_render or getattr(obj, "lightgroup", "") == self.group:
                    continue
                if is_emitter(obj):
                    for attribute in RAY_VISIBILITY:
                        self._off(obj, attribute)
            world = self.scene.world
            visibility = getattr(world, "cycles_visibility", None) if world is not None else None
            if visibility is not None and getattr(world, "lightgroup", "") != self.group:
                for attribute in WORLD_VISIBILITY:
                    self._off(visibility, attribute)
        except (AttributeError, TypeError, RuntimeError) as error:   # e.g. a light linked from a library
            self._give_back()
            raise SwissSSSError("light group {!r}: could not switch the other emitters off for its bake ({}); "
                                "make linked lights local, or turn Light Group SSS Passes off".format(
                                    self.group, error))
        return self

    def _give_back(self):
        while self.changed:
            owner, attribute = self.changed.pop()
            try:
                setattr(owner, attribute, True)
            except (ReferenceError, AttributeError, TypeError, RuntimeError):
                pass

    def __exit__(self, *exc):
        self._give_back()
        return False


# -- the AOV Output nodes of the groups, in the materials ---------------------------------------

def _helper_tree(components, group_names):
    components = [c for c in SSS_COMPONENTS if c in components]
    key = "{}|{}".format(" ".join(components), " ".join(group_names))
    tree = next((g for g in bpy.data.node_groups if g.bl_idname == "ShaderNodeTree" and g.get(HELPER_MARK) == key
                 and g.get("swiss_sss_version") == HELPER_VERSION and g.library is None), None)
    if tree is not None:
        return tree
    tree = bpy.data.node_groups.new(datablock_name("{} ({})".format(HELPER_NAME, " ".join(group_names))),
                                    'ShaderNodeTree')
    new = compat.new_interface_socket
    for component in components:
        new(tree, FACTOR_OUTPUT.format(component), 'INPUT', 'NodeSocketColor',
            description="The S(wi)SS group's factor on the {} attribute".format(component))
    for group in group_names:
        for component in components:
            item = new(tree, TEXTURE_INPUT.format(light_group_name(component, group)), 'INPUT', 'NodeSocketColor',
                       description="The prepass image of this light group's share (UV route)")
            item.default_value = (0.0, 0.0, 0.0, 1.0)
    nodes, links = tree.nodes, tree.links
    group_in = nodes.new("NodeGroupInput")
    group_in.location = (-800, 0)
    source = {s.name: s for s in group_in.outputs if s.name}
    route = nodes.new("ShaderNodeAttribute")
    route.attribute_type, route.attribute_name, route.location = 'GEOMETRY', UV_ROUTE_FLAG, (-600, 200)
    for row, group in enumerate(group_names):
        total = None
        for column, component in enumerate(components):
            y = -250 * (row * len(components) + column)
            name = light_group_name(component, group)
            part = nodes.new("ShaderNodeAttribute")
            part.attribute_type, part.attribute_name, part.location = 'GEOMETRY', name, (-400, y)
            # As the S(wi)SS group does: the prepass image where the UV route flag is 1.
            mix = nodes.new("ShaderNodeMix")
            mix.data_type, mix.clamp_factor, mix.location = 'RGBA', True, (-200, y)
            links.new(compat.socket(route.outputs, "Fac"), mix.inputs[0])
            links.new(compat.socket(part.outputs, "Color"), mix.inputs[6])
            links.new(source[TEXTURE_INPUT.format(name)], mix.inputs[7])
            value = nodes.new("ShaderNodeVectorMath")     # the group's share × the component's factor
            value.operation, value.location = 'MULTIPLY', (0, y)
            links.new(mix.outputs[2], value.inputs[0])
            links.new(source[FACTOR_OUTPUT.format(component)], value.inputs[1])
            aov = nodes.new("ShaderNodeOutputAOV")
            aov.aov_name, aov.location = name, (200, y)
            links.new(compat.socket(value.outputs, "Vector"), compat.socket(aov.inputs, "Color"))
            if total is None:
                total = compat.socket(value.outputs, "Vector")
            else:
                add = nodes.new("ShaderNodeVectorMath")
                add.operation, add.location = 'ADD', (200, y - 120)
                links.new(total, add.inputs[0])
                links.new(compat.socket(value.outputs, "Vector"), add.inputs[1])
                total = compat.socket(add.outputs, "Vector")
        aov = nodes.new("ShaderNodeOutputAOV")
        aov.aov_name = light_group_name("sss_combined", group)
        aov.location = (400, -250 * row * len(components))
        links.new(total, compat.socket(aov.inputs, "Color"))
    tree[HELPER_MARK] = key
    tree["swiss_sss_version"] = HELPER_VERSION
    return tree


def sync_material(material, group_names):
    """Give ``material`` the AOV Output nodes of ``group_names`` (beside each S(wi)SS group node),
    or take ours away when there are none. Returns the helper nodes."""
    tree = material.node_tree
    ours = [n for n in tree.nodes if n.get(HELPER_MARK)]
    main = group_nodes(material)
    components = [c for c in SSS_COMPONENTS if main and any(s.name == FACTOR_OUTPUT.format(c) for s in main[0].outputs)]
    if not group_names or not components:
        for node in ours:
            tree.nodes.remove(node)
        return []
    helper = _helper_tree(components, list(group_names))
    out = []
    for index, node in enumerate(main):
        target = ours[index] if index < len(ours) else None
        if target is None:
            target = tree.nodes.new("ShaderNodeGroup")
            target[HELPER_MARK] = 1
        target.node_tree = helper
        target.label = HELPER_NAME
        target.location = (node.location.x + 300.0, node.location.y - 500.0)
        inputs = {s.name: s for s in target.inputs}
        for socket in node.outputs:
            if socket.name in inputs:
                tree.links.new(socket, inputs[socket.name])
        out.append(target)
    for node in ours[len(main):]:
        tree.nodes.remove(node)
    return out
