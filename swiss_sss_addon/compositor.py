"""Builds the compositor node group "S(wi)SS Recombine" from ``core.recombine`` and wires it into a scene.

``build_compositor(scene)`` is idempotent: the group is rebuilt in place only when its template
version is older; the scene's Render Layers, group and File Output nodes of S(wi)SS are found by
the mark ``node["swiss_sss"]`` and reused; the user's own nodes are never removed. The group's
Image goes to the scene's output (4.x Composite, 5.x Group Output 'Image': compat), and a File
Output node writes every component into one multilayer EXR under its contract name.
"""
import bpy

from . import compat, light_groups as scene_light_groups, passes, prepass_scene
from ..core import recombine
from ..core.contract import SPECULAR_VIEW_LAYER_KEY, SPECULARS, UNGROUPED, datablock_name, light_group_name
from ..core.output import check_output_dir
from .view_layers import is_specular_companion, rendered_view_layers

NODE_MARK = "swiss_sss"
VERSION_KEY = "swiss_sss_template_version"
PREVIOUS_OUTPUT_KEY = "swiss_sss_previous_output"
VIEW_LAYER_KEY = "swiss_sss_view_layer"       # our per-view-layer nodes: the view layer's name
PER_VIEW_LAYER_ROLES = ("render_layers", "recombine", "render_layers_specular", "light_groups")
ROW = 1000.0                                  # our nodes of each further view layer go this much lower
DEFAULT_FILE_OUTPUT_DIR = "//swiss_sss_components"
DEFAULT_FILE_OUTPUT_NAME = "components_"
COLUMN = 200.0


# Blender below 4.5 has no Vector Math in compositor trees ("Cannot add node of type
# ShaderNodeVectorMath", measured on the 4.3.2 executable): the same per-channel arithmetic is a
# Mix node there (factor 1, unclamped; DARKEN is the minimum; a weight into a colour input is
# (w, w, w)). A Mix DIVIDE by 0 keeps the dividend where Vector Math gives 0: both divisions here
# (Emission / sss_combined, specular AOV / Glossy Color) only ever meet a 0 divisor where the
# factor they scale is 0 too, so the results are the same.
MIX_BLEND = {'ADD': 'ADD', 'SUBTRACT': 'SUBTRACT', 'MULTIPLY': 'MULTIPLY', 'DIVIDE': 'DIVIDE',
             'SCALE': 'MULTIPLY', 'MINIMUM': 'DARKEN'}


def _vector_math(tree, operation, a, b, location):
    if not compat.COMPOSITOR_VECTOR_MATH:
        node = tree.nodes.new("CompositorNodeMixRGB")
        node.blend_type = MIX_BLEND[operation]
        node.use_clamp = False
        node.location = location
        node.hide = True
        node.inputs[0].default_value = 1.0
        tree.links.new(a, node.inputs[1])
        tree.links.new(b, node.inputs[2])
        return node.outputs[0]
    node = tree.nodes.new("ShaderNodeVectorMath")
    node.operation = operation
    node.location = location
    node.hide = True
    tree.links.new(a, node.inputs[0])
    if operation == 'SCALE':
        tree.links.new(b, compat.socket(node.inputs, "Scale"))
    else:
        tree.links.new(b, node.inputs[1])
    return compat.socket(node.outputs, "Vector")


def _as_color(tree, vector, location):
    """A Set Alpha (alpha 1: identity on RGB) between a vector result and a colour output: 4.x's
    File Output otherwise writes vector-typed results as X, Y, Z channels (measured on 4.5)."""
    node = tree.nodes.new("CompositorNodeSetAlpha")
    node.location = location
    node.hide = True
    tree.links.new(vector, compat.socket(node.inputs, "Image"))
    compat.socket(node.inputs, "Alpha").default_value = 1.0
    return node.outputs[0]


def _constant(tree, value, location):
    """A constant vector (a Combine XYZ would do; an unlinked Vector Math input is simplest)."""
    if not compat.COMPOSITOR_VECTOR_MATH:
        node = tree.nodes.new("CompositorNodeRGB")
        node.location = location
        node.hide = True
        node.outputs[0].default_value = tuple(value) + (1.0,)
        return node.outputs[0]
    node = tree.nodes.new("ShaderNodeVectorMath")
    node.operation = 'ADD'
    node.location = location
    node.hide = True
    node.inputs[0].default_value = value
    node.inputs[1].default_value = (0.0, 0.0, 0.0)
    return compat.socket(node.outputs, "Vector")


def _output(tree, vector, socket):
    location = (socket.node.location.x - 160.0, socket.node.location.y - 40.0 * len(socket.node.inputs[:]))
    tree.links.new(_as_color(tree, vector, location), socket)


def _sum(tree, sockets, x, y):
    total = sockets[0]
    for index, item in enumerate(sockets[1:]):
        total = _vector_math(tree, 'ADD', total, item, (x + index * 40.0, y - index * 30.0))
    return total


def _group_io(tree, output_x):
    """The Group Input and Output nodes of a group being built; returns their sockets by name."""
    group_in = tree.nodes.new("NodeGroupInput")
    group_in.location = (-2 * COLUMN, 0)
    group_out = tree.nodes.new("NodeGroupOutput")
    group_out.location = (output_x, 0)
    return {s.name: s for s in group_in.outputs if s.name}, {s.name: s for s in group_out.inputs if s.name}


def _weight_and_tint(tree, name, panel, weight_description, tint_description):
    """The `<name> Weight` (1, 0 … WEIGHT_MAX) and `<name> Tint` (white) inputs of a grade."""
    new = compat.new_interface_socket
    item = new(tree, recombine.weight_socket(name), 'INPUT', 'NodeSocketFloat', parent=panel,
               description=weight_description)
    item.default_value, item.min_value, item.max_value = 1.0, 0.0, recombine.WEIGHT_MAX
    item = new(tree, recombine.tint_socket(name), 'INPUT', 'NodeSocketColor', parent=panel,
               description=tint_description)
    item.default_value = (1.0, 1.0, 1.0, 1.0)


def _declare_interface(group):
    new = compat.new_interface_socket
    for name in recombine.OUTPUTS:
        description = {"Image": "The regraded beauty (equals Combined at unit weights and white tints)",
                       "Check": "Image − Combined: zero at unit weights, else what the grade changed"}.get(
            name, "Component {} of the beauty, weighted and tinted".format(name))
        new(group, name, 'OUTPUT', 'NodeSocketColor', description=description)
    passes = compat.new_interface_panel(group, "Passes", default_closed=True)
    for name, source, is_aov in recombine.PASS_INPUTS:
        item = new(group, name, 'INPUT', 'NodeSocketColor', parent=passes,
                   description="{} {} from Render Layers".format("AOV" if is_aov else "Cycles pass", source))
        item.default_value = (0.0, 0.0, 0.0, 1.0)
    for name, source in recombine.SPECULAR1_INPUTS:
        item = new(group, name, 'INPUT', 'NodeSocketColor', parent=passes,
                   description="Cycles pass {} of the companion view layer (specular 2 muted)".format(source))
        item.default_value = (0.0, 0.0, 0.0, 1.0)
    for name in recombine.SSS_COMPONENTS:
        item = new(group, recombine.light_group_change_socket(name), 'INPUT', 'NodeSocketColor', parent=passes,
                   description="Change of {} by the light group weights (the S(wi)SS Light Groups group), in AOV "
                               "units; black without light groups".format(name))
        item.default_value = (0.0, 0.0, 0.0, 1.0)
    item = new(group, recombine.EXACT_SPECULAR_INPUT, 'INPUT', 'NodeSocketFloat', parent=passes,
               description="1: specular1/specular2 from the companion view layer (exact); 0: split by closure weight")
    item.default_value, item.min_value, item.max_value = 0.0, 0.0, 1.0
    for label, components in recombine.PANELS:
        panel = compat.new_interface_panel(group, label)
        for component in components:
            _weight_and_tint(group, component, panel, "Weight of {} (1 = as rendered)".format(component),
                             "Tint of {} (white = as rendered)".format(component))


def _build_group(group):
    group.nodes.clear()
    compat.clear_interface(group)
    _declare_interface(group)
    tree = group
    src, dst = _group_io(tree, 8 * COLUMN)

    transmitted = _vector_math(tree, 'DIVIDE', src["Emission"], src["sss_combined"], (0, 200))
    raw = {}
    for row, name in enumerate(recombine.SSS_COMPONENTS):
        raw[name] = _vector_math(tree, 'MULTIPLY', src[name], transmitted, (COLUMN, 200 - row * 40.0))
    for name, prefix, y in (("diffuse", "Diffuse", -100), ("specular", "Glossy", -200)):
        light = _vector_math(tree, 'ADD', src[prefix + " Direct"], src[prefix + " Indirect"], (0, y))
        raw[name] = _vector_math(tree, 'MULTIPLY', light, src[prefix + " Color"], (COLUMN, y))
    separated = _sum(tree, [raw[c] for c in recombine.COMPONENTS if c != "rest"], 2 * COLUMN, 0)
    raw["rest"] = _vector_math(tree, 'SUBTRACT', src["Combined"], separated, (3 * COLUMN, -300))

    # Each specular layer's light (core.recombine docstring): shares by closure weight, then the
    # exact route (companion view layer) or the split, chosen by the Exact Specular input.
    one = _constant(tree, (1.0, 1.0, 1.0), (4 * COLUMN, -550))
    share1 = _vector_math(tree, 'DIVIDE', src["specular1"], src["Glossy Color"], (2 * COLUMN, -500))
    share1 = _vector_math(tree, 'MINIMUM', share1, one, (2 * COLUMN + 40, -530))
    left = _vector_math(tree, 'SUBTRACT', one, share1, (2 * COLUMN + 80, -560))
    share2 = _vector_math(tree, 'DIVIDE', src["specular2"], src["Glossy Color"], (2 * COLUMN, -600))
    share2 = _vector_math(tree, 'MINIMUM', share2, left, (2 * COLUMN + 120, -600))
    split1 = _vector_math(tree, 'MULTIPLY', raw["specular"], share1, (3 * COLUMN, -520))
    split2 = _vector_math(tree, 'MULTIPLY', raw["specular"], share2, (3 * COLUMN, -620))
    ours = _vector_math(tree, 'ADD', share1, share2, (2 * COLUMN + 160, -650))
    light1 = _vector_math(tree, 'ADD', src["Specular 1 Glossy Direct"], src["Specular 1 Glossy Indirect"],
                          (2 * COLUMN, -700))
    light1 = _vector_math(tree, 'MULTIPLY', light1, src["Specular 1 Glossy Color"], (2 * COLUMN + 40, -720))
    exact1 = _vector_math(tree, 'MULTIPLY', ours, light1, (3 * COLUMN, -700))
    exact2 = _vector_math(tree, 'SUBTRACT', _vector_math(tree, 'MULTIPLY', ours, raw["specular"], (3 * COLUMN, -760)),
                          exact1, (3 * COLUMN + 40, -780))
    layer_light = {}
    for key, split, exact, y in (("specular1", split1, exact1, -820), ("specular2", split2, exact2, -860)):
        step = _vector_math(tree, 'SCALE', _vector_math(tree, 'SUBTRACT', exact, split, (3 * COLUMN + 80, y)),
                            src[recombine.EXACT_SPECULAR_INPUT], (3 * COLUMN + 120, y))
        layer_light[key] = _vector_math(tree, 'ADD', split, step, (3 * COLUMN + 160, y))

    graded = {}
    for row, name in enumerate(recombine.COMPONENTS):
        light = raw[name]
        if name in recombine.SSS_COMPONENTS:   # (AOV_k + Δ_k) × T: Δ_k = 0 without light groups
            changed = _vector_math(tree, 'ADD', src[name], src[recombine.light_group_change_socket(name)],
                                   (COLUMN - 80, 200 - row * 40.0))
            light = _vector_math(tree, 'MULTIPLY', changed, transmitted, (COLUMN + 40, 200 - row * 40.0))
        if name == "specular":     # L + (W1·tint1 − 1) × L1 + (W2·tint2 − 1) × L2: exact at unit weights
            for key in SPECULARS:
                gain = _vector_math(tree, 'SCALE', src[recombine.tint_socket(key)], src[recombine.weight_socket(key)],
                                    (4 * COLUMN - 80, -400))
                gain = _vector_math(tree, 'SUBTRACT', gain, one, (4 * COLUMN - 60, -420))
                light = _vector_math(tree, 'ADD', light, _vector_math(tree, 'MULTIPLY', gain, layer_light[key],
                                                                      (4 * COLUMN - 40, -440)), (4 * COLUMN - 20, -460))
        scaled = _vector_math(tree, 'SCALE', light, src[recombine.weight_socket(name)],
                              (4 * COLUMN, 200 - row * 50.0))
        graded[name] = _vector_math(tree, 'MULTIPLY', scaled, src[recombine.tint_socket(name)],
                                    (5 * COLUMN, 200 - row * 50.0))
        _output(tree, graded[name], dst[name])
    for key, y in (("specular1", -520), ("specular2", -620)):
        value = _vector_math(tree, 'SCALE', layer_light[key], src[recombine.weight_socket(key)], (5 * COLUMN, y))
        value = _vector_math(tree, 'MULTIPLY', value, src[recombine.tint_socket(key)], (5 * COLUMN + 40, y))
        value = _vector_math(tree, 'SCALE', value, src[recombine.weight_socket("specular")], (5 * COLUMN + 80, y))
        value = _vector_math(tree, 'MULTIPLY', value, src[recombine.tint_socket("specular")], (5 * COLUMN + 120, y))
        _output(tree, value, dst[key])

    image = _sum(tree, [graded[c] for c in recombine.COMPONENTS], 6 * COLUMN, 200)
    # The Image keeps Combined's alpha (transparent film); components and Check have alpha 1.
    separate = tree.nodes.new("CompositorNodeSeparateColor")
    separate.location = (6 * COLUMN, 300)
    separate.hide = True
    tree.links.new(src["Combined"], separate.inputs[0])
    with_alpha = tree.nodes.new("CompositorNodeSetAlpha")
    with_alpha.location = (7 * COLUMN, 300)
    with_alpha.hide = True
    compat.set_alpha_replace(with_alpha)
    tree.links.new(image, compat.socket(with_alpha.inputs, "Image"))
    tree.links.new(next(o for o in separate.outputs if o.name == "Alpha"), compat.socket(with_alpha.inputs, "Alpha"))
    tree.links.new(with_alpha.outputs[0], dst["Image"])
    _output(tree, _vector_math(tree, 'SUBTRACT', image, src["Combined"], (7 * COLUMN, 100)), dst["Check"])
    _output(tree, _sum(tree, [graded[c] for c in recombine.SSS_COMPONENTS], 6 * COLUMN, -200), dst["sss_combined"])


LIGHT_GROUPS_NAME = "S(wi)SS Light Groups"
LIGHT_GROUPS_KEY = "swiss_sss_light_groups"   # on the tree: its light groups and version
LIGHT_GROUPS_OWNER = "swiss_sss_light_groups_owner"   # on the tree: "<scene>\t<view layer>" it belongs to


def light_group_outputs(groups):
    """The Light Groups group's per-group outputs (File Output layers): sss_combined_<group>, and
    sss_combined_ungrouped for the light in no group."""
    return [light_group_name("sss_combined", g) for g in list(groups) + [UNGROUPED]] if groups else []


def _build_light_groups(tree, groups):
    """Inputs: Emission, sss_combined, the SSS AOVs and each <component>_<group> AOV; per group, and
    for the light in no group ("ungrouped": AOV_k − Σ_g AOV_{k,g}), a Weight and a Tint. Outputs:
    each component's Light Group Change Δ_k (core.recombine), and per set sss_combined_<set> =
    weight × tint × Σ_k share × T (its SSS in the beauty)."""
    tree.nodes.clear()
    compat.clear_interface(tree)
    new = compat.new_interface_socket
    for name in recombine.SSS_COMPONENTS:
        new(tree, recombine.light_group_change_socket(name), 'OUTPUT', 'NodeSocketColor',
            description="Into the Recombine group's input of the same name")
    for name in light_group_outputs(groups):
        new(tree, name, 'OUTPUT', 'NodeSocketColor', description="The light group's SSS in the beauty, weighted")
    passes = compat.new_interface_panel(tree, "Passes", default_closed=True)
    for name in ("Emission", "sss_combined") + recombine.SSS_COMPONENTS + tuple(
            light_group_name(c, g) for g in groups for c in recombine.SSS_COMPONENTS):
        item = new(tree, name, 'INPUT', 'NodeSocketColor', parent=passes, description="From Render Layers")
        item.default_value = (0.0, 0.0, 0.0, 1.0)
    sets = list(groups) + [UNGROUPED]
    for group in sets:
        panel = compat.new_interface_panel(tree, "Light in No Group" if group == UNGROUPED else "Light Group " + group)
        _weight_and_tint(tree, group, panel, "Weight of the SSS of {} (1 = as rendered)".format(
            "the light in no group" if group == UNGROUPED else "light group " + group), "Tint of that SSS")
    src, dst = _group_io(tree, 6 * COLUMN)
    one = _constant(tree, (1.0, 1.0, 1.0), (0, 300))
    transmitted = _vector_math(tree, 'DIVIDE', src["Emission"], src["sss_combined"], (0, 200))
    shares = {g: {k: src[light_group_name(k, g)] for k in recombine.SSS_COMPONENTS} for g in groups}
    shares[UNGROUPED] = {}
    for row, k in enumerate(recombine.SSS_COMPONENTS):    # the light in no group: the total minus the groups
        grouped = _sum(tree, [shares[g][k] for g in groups], 0, -600 - 60 * row)
        shares[UNGROUPED][k] = _vector_math(tree, 'SUBTRACT', src[k], grouped, (COLUMN, -600 - 60 * row))
    gains = {}
    for row, group in enumerate(sets):
        gain = _vector_math(tree, 'SCALE', src[recombine.tint_socket(group)], src[recombine.weight_socket(group)],
                            (COLUMN, -200 * row))
        gains[group] = _vector_math(tree, 'SUBTRACT', gain, one, (COLUMN + 40, -200 * row))
        total = _sum(tree, [shares[group][c] for c in recombine.SSS_COMPONENTS], 2 * COLUMN, -200 * row)
        graded = _vector_math(tree, 'MULTIPLY', _vector_math(tree, 'MULTIPLY', total, transmitted,
                                                             (3 * COLUMN, -200 * row)), gain, (4 * COLUMN, -200 * row))
        _output(tree, graded, dst[light_group_name("sss_combined", group)])
    for row, name in enumerate(recombine.SSS_COMPONENTS):
        change = None
        for group in sets:
            term = _vector_math(tree, 'MULTIPLY', gains[group], shares[group][name], (3 * COLUMN, 400 + 60 * row))
            change = term if change is None else _vector_math(tree, 'ADD', change, term, (4 * COLUMN, 400 + 60 * row))
        _output(tree, change, dst[recombine.light_group_change_socket(name)])


def ensure_light_groups_tree(scene_name, view_layer_name, groups):
    """The "S(wi)SS Light Groups (<view layer>)" compositor group of a scene's view layer (its own:
    marked with both names) for ``groups``, built when missing or made for other groups."""
    owner = "{}\t{}".format(scene_name, view_layer_name)
    key = "{}|2|{}".format(recombine.TEMPLATE_VERSION, " ".join(groups))     # 2: the light in no group
    tree = next((g for g in bpy.data.node_groups if g.bl_idname == "CompositorNodeTree" and g.library is None
                 and g.get(LIGHT_GROUPS_OWNER) == owner), None)
    if tree is not None and tree.get(LIGHT_GROUPS_KEY) == key:
        return tree
    if tree is None:
        tree = bpy.data.node_groups.new(datablock_name("{} ({})".format(LIGHT_GROUPS_NAME, view_layer_name)),
                                        'CompositorNodeTree')
        tree[LIGHT_GROUPS_OWNER] = owner
    _build_light_groups(tree, list(groups))
    tree[LIGHT_GROUPS_KEY] = key
    return tree


def ensure_group():
    """The "S(wi)SS Recombine" compositor group, built when missing or older than the recombine."""
    group = next((g for g in bpy.data.node_groups if g.bl_idname == "CompositorNodeTree"
                  and g.get(VERSION_KEY) is not None and g.name.startswith(recombine.GROUP_NAME)
                  and g.library is None), None)
    if group is not None and group.get(VERSION_KEY) == recombine.TEMPLATE_VERSION:
        return group
    if group is None:
        group = bpy.data.node_groups.new(recombine.GROUP_NAME, 'CompositorNodeTree')
    _build_group(group)
    group[VERSION_KEY] = recombine.TEMPLATE_VERSION
    return group


def _marked(tree, role, view_layer=None):
    """Our node of ``role`` (for ``view_layer``'s name when given; a node marked before view layers
    were (no name) counts as the first's: build_compositor names it)."""
    nodes = [n for n in tree.nodes if n.get(NODE_MARK) == role]
    if view_layer is None:
        return nodes[0] if nodes else None
    return next((n for n in nodes if n.get(VIEW_LAYER_KEY) == view_layer), None)


def _new_marked(tree, idname, role, location, view_layer=None):
    node = tree.nodes.new(idname)
    node[NODE_MARK] = role
    if view_layer is not None:
        node[VIEW_LAYER_KEY] = view_layer
    node.location = location
    return node


def _free_x(tree):
    xs = [n.location.x + n.width for n in tree.nodes if n.get(NODE_MARK) is None]
    return (max(xs) + 200.0) if xs else 0.0


def _render_layers_output(render_layers, name):
    socket = next((s for s in render_layers.outputs if s.name == name), None)
    return socket if socket is not None and socket.enabled else None


def _wire_specular_companion(tree, scene, view_layer, node, location):
    """A Render Layers node of the view layer's companion (exact specular passes) into the group,
    and Exact Specular = 1; without a companion our node is removed and Exact Specular = 0."""
    companion = passes.specular_companion(scene, view_layer)
    render_layers = _marked(tree, "render_layers_specular", view_layer.name)
    switch = node.inputs[recombine.EXACT_SPECULAR_INPUT]
    if companion is None:
        if render_layers is not None:
            tree.nodes.remove(render_layers)
        switch.default_value = 0.0
        return False
    if render_layers is None:
        render_layers = _new_marked(tree, compat.COMPOSITOR_RLAYERS_NODE, "render_layers_specular", location,
                                    view_layer.name)
    render_layers.scene = scene
    render_layers.layer = companion.name
    render_layers.label = "S(wi)SS specular 1 ({})".format(view_layer.name)
    outputs = [_render_layers_output(render_layers, compat.pass_socket_name(source))
               for _name, source in recombine.SPECULAR1_INPUTS]
    if any(output is None for output in outputs):     # a pass turned off by hand: the split route
        switch.default_value = 0.0
        return False
    for (name, _source), output in zip(recombine.SPECULAR1_INPUTS, outputs):
        tree.links.new(output, node.inputs[name])
    switch.default_value = 1.0
    return True


def wired_view_layers(scene):
    """The view layers build_compositor wires: every rendered view layer (``use`` on, our
    companions left out) that renders an S(wi)SS object; the first view layer when none does."""
    layers = [v for v in rendered_view_layers(scene) if prepass_scene.prepass_objects(scene, v)]
    return layers or scene.view_layers[:1]


def file_output_layers(view_layer_names, groups_of=None):
    """The File Output's layer names: core.recombine.FILE_OUTPUT_LAYERS (and sss_combined_<group>
    per light group of ``groups_of[view layer]``) for one view layer, ``<view layer>.<layer>`` for
    each of several (the render EXR's own naming, so the EXR readers and
    core.exr.read_passes(path, view_layer) find each view layer's layers)."""
    groups_of = groups_of or {}

    def layers(name):
        return list(recombine.FILE_OUTPUT_LAYERS) + light_group_outputs(groups_of.get(name, ()))
    if len(view_layer_names) == 1:
        return layers(view_layer_names[0])
    return ["{}.{}".format(name, layer) for name in view_layer_names for layer in layers(name)]


def _wire_view_layer(tree, group, scene, view_layer, x, y, legacy):
    """Our Render Layers and Recombine nodes of one view layer (made or reused), the passes linked;
    returns (group node, render layers node, linked, missing, exact specular)."""
    name = view_layer.name
    render_layers = _marked(tree, "render_layers", name)
    node = _marked(tree, "recombine", name)
    if legacy:       # nodes of a file wired before view layers were: the first view layer's
        render_layers = render_layers or next((n for n in tree.nodes if n.get(NODE_MARK) == "render_layers"
                                               and n.get(VIEW_LAYER_KEY) is None), None)
        node = node or next((n for n in tree.nodes if n.get(NODE_MARK) == "recombine"
                             and n.get(VIEW_LAYER_KEY) is None), None)
    if render_layers is None:
        render_layers = _new_marked(tree, compat.COMPOSITOR_RLAYERS_NODE, "render_layers", (x, y), name)
    render_layers[VIEW_LAYER_KEY] = name
    render_layers.scene = scene
    render_layers.layer = name
    if node is None:
        node = _new_marked(tree, compat.COMPOSITOR_GROUP_NODE, "recombine", (x + 300.0, y), name)
        node.width = 240.0
    node[VIEW_LAYER_KEY] = name
    if node.node_tree is not group:
        node.node_tree = group
    node.label = "{} ({})".format(recombine.GROUP_NAME, name)

    for socket in node.inputs:
        for link in list(socket.links):
            tree.links.remove(link)
    linked, missing = [], []
    for socket_name, source, is_aov in recombine.PASS_INPUTS:
        output = _render_layers_output(render_layers, source if is_aov else compat.pass_socket_name(source))
        if output is None:
            missing.append(socket_name)
            continue
        tree.links.new(output, node.inputs[socket_name])
        linked.append(socket_name)
    exact = _wire_specular_companion(tree, scene, view_layer, node, (x, y - 400.0))
    groups = _wire_light_groups(tree, scene, view_layer, render_layers, node, (x + 150.0, y - 600.0))
    return node, render_layers, linked, missing, exact, groups


def _wire_light_groups(tree, scene, view_layer, render_layers, node, location):
    """The view layer's Light Groups node between its Render Layers and Recombine nodes (made,
    rebuilt for other groups, or removed without light groups); returns (groups, its node)."""
    groups = scene_light_groups.groups(scene, view_layer)
    ours = _marked(tree, "light_groups", view_layer.name)
    if not groups:
        if ours is not None:
            tree.nodes.remove(ours)
        return [], None
    if ours is None:
        ours = _new_marked(tree, compat.COMPOSITOR_GROUP_NODE, "light_groups", location, view_layer.name)
        ours.width = 220.0
    ours.node_tree = ensure_light_groups_tree(scene.name, view_layer.name, groups)
    ours.label = "{} ({})".format(LIGHT_GROUPS_NAME, view_layer.name)
    for socket in ours.inputs:
        for link in list(socket.links):
            tree.links.remove(link)
    inputs = {s.name: s for s in ours.inputs}
    for name in inputs:
        if name == "Emission":
            output = _render_layers_output(render_layers, compat.pass_socket_name("Emit"))
        else:
            output = _render_layers_output(render_layers, name)
        if output is not None:               # the weights and tints match no pass
            tree.links.new(output, inputs[name])
    outputs = {s.name: s for s in ours.outputs}
    for name in recombine.SSS_COMPONENTS:
        tree.links.new(outputs[recombine.light_group_change_socket(name)],
                       node.inputs[recombine.light_group_change_socket(name)])
    return groups, ours


def build_compositor(scene, view_layer=None, file_output_dir=None, file_name=DEFAULT_FILE_OUTPUT_NAME):
    """Instance the recombination group in the scene's compositor, once per view layer that
    renders an S(wi)SS object (wired_view_layers), and wire it; ``view_layer``'s Image (else the
    first's) goes to the scene's output, and one File Output writes every view layer's layers
    (file_output_layers). Returns {"group", "linked", "missing", "exact_specular" (of the output's
    view layer), "view_layers": {name: {"linked", "missing", "exact_specular"}}, "file_output_dir"}.
    Idempotent; user nodes stay; our nodes of view layers no longer wired are removed. A
    ``file_output_dir`` given is checked first (absolute once ``//`` is resolved, a folder,
    writable: OutputFolderError otherwise, nothing changed)."""
    if file_output_dir is not None:
        file_output_dir = check_output_dir(bpy.path.abspath(file_output_dir), unsaved_file=not bpy.data.filepath,
                                                  as_typed=file_output_dir, label="Components Folder")
    if view_layer is not None and is_specular_companion(view_layer):     # the view layer it serves
        view_layer = scene.view_layers.get(view_layer[SPECULAR_VIEW_LAYER_KEY])
    layers = wired_view_layers(scene)
    if view_layer is not None and view_layer.name not in {v.name for v in layers}:
        layers.insert(0, view_layer)          # asked for by name: wired, even without S(wi)SS objects
    shown = view_layer or layers[0]
    for layer in layers:                      # a light group name too long is refused before any change
        scene_light_groups.groups(scene, layer)
    group = ensure_group()
    tree = compat.scene_compositor_tree(scene)
    scene.render.use_compositing = True
    x = _free_x(tree)  # where new nodes of ours go: right of the user's nodes

    names = [v.name for v in layers]
    existing = {v.name for v in scene.view_layers}
    for node in [n for n in tree.nodes if n.get(NODE_MARK) in PER_VIEW_LAYER_ROLES
                 and n.get(VIEW_LAYER_KEY) is not None and n.get(VIEW_LAYER_KEY) not in existing]:
        tree.nodes.remove(node)               # ours, for a view layer that is gone (one not wired keeps its grade)
    wired, report = {}, {}
    for index, layer in enumerate(layers):
        node, render_layers, linked, missing, exact, (groups, lg_node) = _wire_view_layer(
            tree, group, scene, layer, x, -ROW * index, legacy=index == 0)
        wired[layer.name] = (node, render_layers, lg_node, groups)
        report[layer.name] = {"linked": linked, "missing": missing, "exact_specular": exact, "light_groups": groups}
    node = wired[shown.name][0]

    out_node, out_socket = compat.scene_output_socket(tree)
    previous = out_socket.links[0].from_socket if out_socket.is_linked else None
    ours = previous is not None and previous.node.get(NODE_MARK) == "recombine"
    if previous is not None and not ours:
        node[PREVIOUS_OUTPUT_KEY] = "{}\t{}".format(previous.node.name, previous.identifier)
    if not (previous is not None and previous.node == node and previous.name == "Image"):
        tree.links.new(node.outputs["Image"], out_socket)
    if out_node.get(NODE_MARK) is None and not out_node.get("swiss_sss_placed"):
        out_node.location = (x + 700.0, 200.0)
        out_node["swiss_sss_placed"] = 1

    file_output = _marked(tree, "file_output")
    if file_output is None:
        file_output = _new_marked(tree, compat.COMPOSITOR_FILE_OUTPUT_NODE, "file_output", (x + 700.0, -200.0))
        file_output.width = 300.0
    directory = file_output_dir if file_output_dir is not None else (
        compat.file_output_directory(file_output) if file_output.get("swiss_sss_configured") else
        DEFAULT_FILE_OUTPUT_DIR)
    sockets = compat.configure_file_output(file_output, directory, file_name,
                                           file_output_layers(names, {n: wired[n][3] for n in names}))
    file_output["swiss_sss_configured"] = 1
    for layer_name, socket in sockets.items():
        view_layer_name, _, layer = layer_name.rpartition(".") if len(names) > 1 else ("", "", layer_name)
        group_node, render_layers, lg_node, _groups = wired[view_layer_name or names[0]]
        if layer == "Combined":
            source = render_layers.outputs["Image"]
        elif layer in recombine.FILE_OUTPUT_LAYERS:
            source = group_node.outputs[layer]
        else:                                  # sss_combined_<group>
            source = next(o for o in lg_node.outputs if o.name == layer)
        if not (socket.is_linked and socket.links[0].from_socket == source):
            tree.links.new(source, socket)
    shown_report = report[shown.name]
    return {"group": group.name, "linked": shown_report["linked"], "missing": shown_report["missing"],
            "exact_specular": shown_report["exact_specular"], "view_layers": report,
            "file_output_dir": compat.file_output_directory(file_output)}
