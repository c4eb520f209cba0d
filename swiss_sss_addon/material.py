"""S(wi)SS settings on Blender materials: read, write, set up, presets, and the node-group wiring.

``material.swiss_sss`` (``properties``) is read into the plain nested dict of ``core.settings`` and
written from it; every request is validated before any Blender data is touched and raises a
``core.errors`` exception (a ValueError) when refused, so then nothing has changed. ``sync`` keeps
the material's S(wi)SS group node (structure and input values) in step with its settings.

What counts as an S(wi)SS material is decided once, by ``is_swiss_material``: its settings are
enabled *and* its node tree holds the S(wi)SS group (the checkbox alone renders nothing of ours).
"""
import contextlib

import bpy

from . import compat, node_values, nodes
from ..core import presets, settings as plain_settings
from ..core.errors import LinkedDataError, SharedMaterialError, SwissSSSError

_suspended = 0


@contextlib.contextmanager
def updates_suspended():
    """Batch edits: property update callbacks do nothing until the block ends."""
    global _suspended
    _suspended += 1
    try:
        yield
    finally:
        _suspended -= 1


def preset_catalogue():
    """{key: preset} of every preset (artist looks first, then measured materials)."""
    return presets.catalogue()


# -- settings <-> plain data -------------------------------------------------------------------

def _read_group(group, template):
    out = {}
    for key, default in template.items():
        value = getattr(group, key)
        if isinstance(default, dict):
            out[key] = _read_group(value, default)
        elif isinstance(default, tuple):
            out[key] = tuple(float(v) for v in value)
        else:
            out[key] = value
    return out


def _write_group(group, values):
    for key, value in values.items():
        if isinstance(value, dict):
            _write_group(getattr(group, key), value)
        else:
            setattr(group, key, value)


def read_settings(material):
    """material.swiss_sss as a plain nested dict (the shape of core.settings.DEFAULTS)."""
    return _read_group(material.swiss_sss, plain_settings.DEFAULTS)


def _kept_group(group, template):
    out = {}
    for key, default in template.items():
        if isinstance(default, dict):
            out[key] = _kept_group(getattr(group, key), default)
        elif group.is_property_set(key):
            value = getattr(group, key)
            out[key] = tuple(float(v) for v in value) if isinstance(default, tuple) else value
        else:
            out[key] = default
    return out


def kept_settings(material):
    """What "Keep Settings" keeps: every setting the material has been given (by a set-up, a preset,
    the panel or Python), plain_settings.DEFAULTS for the ones never set. The bare properties' own
    defaults cannot stand in: one PropertyGroup serves all three layers (and both speculars), so a
    never-touched material would read as three enabled layers and two speculars."""
    return _kept_group(material.swiss_sss, plain_settings.DEFAULTS)


def check_editable(material):
    if material is None:
        raise SwissSSSError("no material: select an object with a material, or pass one")
    if compat.is_linked_data(material):
        raise LinkedDataError("material {!r} is linked from library {!r} and is read-only; make it local "
                            "or add a library override first".format(material.name, material.library.filepath))


def _checked(material, changes):
    try:
        settings = plain_settings.as_stored(plain_settings.merged(read_settings(material), changes))
    except ValueError as error:
        raise SwissSSSError("material {!r}: {}".format(material.name, error))
    errors = plain_settings.validate(settings)   # what the float32 properties will hold
    if errors:
        raise SwissSSSError("material {!r}: {}".format(material.name, "; ".join(errors)))
    return settings


def configure(material, changes):
    """Edit settings from a nested dict, e.g. {"sss1": {"weight": 0.5}}; validated first."""
    check_editable(material)
    settings = _checked(material, changes)
    with updates_suspended():
        _write_group(material.swiss_sss, settings)
    sync(material)
    return settings


def preset_settings(name, scene=None):
    """Full settings dict of a preset, lengths converted to the scene's units."""
    catalogue = presets.catalogue()
    if name not in catalogue:
        raise SwissSSSError("unknown preset {!r}; choose one of {}".format(name, ", ".join(catalogue)))
    scene = scene or bpy.context.scene
    metres_per_unit = scene.unit_settings.scale_length if scene is not None else 1.0
    scaled = presets.scale_lengths(catalogue[name]["settings"], metres_per_unit or 1.0)
    return plain_settings.merged(plain_settings.DEFAULTS, dict(scaled, enabled=True))


def apply_preset(material, name, scene=None, allow_shared=False):
    """Replace every setting by a preset's (validated first).

    A material without the S(wi)SS group (never set up) is set up with the preset, exactly as
    setup_material(material, ..., allow_shared) does, with its refusals (shared, linked): settings
    alone would switch S(wi)SS on without anything that renders it.
    """
    check_editable(material)
    settings = preset_settings(name, scene)
    if not group_nodes(material):
        setup_material(material, settings=settings, allow_shared=allow_shared)
        return read_settings(material)
    return configure(material, settings)


# -- setup ------------------------------------------------------------------------------------

def objects_using(material):
    """Every object (in any scene) with the material in one of its slots."""
    return [ob for ob in bpy.data.objects
            if any(slot.material == material for slot in getattr(ob, "material_slots", ()))]


def is_swiss_material(material):
    """True for a material S(wi)SS renders: settings enabled and the S(wi)SS group in its tree."""
    settings = getattr(material, "swiss_sss", None) if material is not None else None
    return settings is not None and settings.enabled and bool(group_nodes(material))


def swiss_materials(obj):
    """{material: [slot indices]} of the S(wi)SS materials in an object's slots."""
    found = {}
    for index, slot in enumerate(getattr(obj, "material_slots", ())):
        if is_swiss_material(slot.material):
            found.setdefault(slot.material, []).append(index)
    return found


def scene_materials(scene):
    """The S(wi)SS materials used by the scene's objects, sorted by name."""
    found = {}
    for obj in scene.objects:
        for material in swiss_materials(obj):
            found[material.name] = material
    return [found[name] for name in sorted(found)]


def group_nodes(material):
    """The material's S(wi)SS group nodes (ours are marked; a user's copy of the group counts too)."""
    tree = getattr(material, "node_tree", None)
    if tree is None:
        return []
    return [n for n in tree.nodes if n.bl_idname == "ShaderNodeGroup" and
            (n.get(nodes.NODE_MARK) or (n.node_tree is not None and n.node_tree.get(nodes.SIGNATURE_KEY) is not None))]


def setup_material(target=None, preset=None, settings=None, allow_shared=False, context=None):
    """Create or convert a material to S(wi)SS; return it.

    target: an Object (its active material, or a new one when it has none) or a Material;
    None: the context's object. preset: a preset key (see preset_catalogue). settings: a nested
    dict applied after the preset. The user's nodes are kept: the group is added beside them and
    the Material Output's Surface is reconnected to it. A material used by several objects is
    refused unless allow_shared, a linked (library) material always.
    """
    context = context or bpy.context
    target = target if target is not None else getattr(context, "object", None)
    obj, material = (target, target.active_material) if isinstance(target, bpy.types.Object) else (None, target)
    if obj is None and material is None:
        raise SwissSSSError("nothing to set up: no active object or material")
    if obj is not None:
        if obj.type not in {'MESH', 'CURVE', 'SURFACE', 'META', 'FONT'}:
            raise SwissSSSError("object {!r} of type {} cannot have a material".format(obj.name, obj.type))
        if compat.is_linked_data(obj) and material is None:
            raise LinkedDataError("object {!r} is linked from a library and is read-only".format(obj.name))
    if material is not None:
        check_editable(material)
        users = objects_using(material)
        if len(users) > 1 and not allow_shared:
            raise SharedMaterialError("material {!r} is used by {} objects ({}); converting it changes all of them. "
                                      "Make it single-user, or pass allow_shared=True".format(
                                          material.name, len(users), ", ".join(o.name for o in users[:5])),
                                      material.name, [o.name for o in users])
    base = preset_settings(preset, context.scene) if preset else plain_settings.merged(
        plain_settings.DEFAULTS, {"enabled": True})
    try:
        wanted = plain_settings.as_stored(plain_settings.merged(base, settings or {}))
    except ValueError as error:
        raise SwissSSSError(str(error))
    errors = plain_settings.validate(wanted)     # what the float32 properties will hold
    if errors:
        raise SwissSSSError("; ".join(errors))

    # Valid: from here on data changes.
    if material is None:
        material = bpy.data.materials.new("S(wi)SS")
        if obj.material_slots:
            obj.material_slots[obj.active_material_index].material = material
        else:
            obj.data.materials.append(material)
    compat.ensure_node_tree(material)
    with updates_suspended():
        _write_group(material.swiss_sss, wanted)
    _ensure_group_node(material, plain_settings.group_structure(wanted))
    compat.set_emission_sampling_none(material)
    sync(material)
    return material


def _ensure_group_node(material, components):
    tree = compat.ensure_node_tree(material)
    group = nodes.ensure_group(components)
    existing = group_nodes(material)
    node = existing[0] if existing else None
    if node is None:
        node = tree.nodes.new("ShaderNodeGroup")
        node[nodes.NODE_MARK] = True
        node.name = node.label = "S(wi)SS"
        node.width = 240.0
    if node.node_tree is not group:
        node.node_tree = group
        _reset_unlinked_inputs(node)
    output = compat.material_output_node(tree)
    if output is None:
        output = tree.nodes.new("ShaderNodeOutputMaterial")
        output.location = (400.0, 0.0)
    surface = compat.socket(output.inputs, "Surface")
    previous = [link for link in surface.links if link.from_node != node]
    if previous and "swiss_sss_previous_surface" not in node:
        # Remember what the user had, so that turning S(wi)SS off can give it back.
        node["swiss_sss_previous_surface"] = [previous[0].from_node.name, previous[0].from_socket.identifier]
    if not existing:
        node.location = (output.location.x - 320.0, output.location.y - 260.0)
    shader = next(s for s in node.outputs if s.name == "Shader")
    if not any(link.from_node == node for link in surface.links):
        tree.links.new(shader, surface)
    return node


def _reset_unlinked_inputs(node):
    """Give a group node's unlinked inputs the group's interface defaults.

    Blender keeps a socket's value across a node_tree switch by socket identifier, and groups of
    other component sets reuse identifiers for other inputs (measured: a layer Tint inherited the
    black of a Texture input of the previous group, so the layer rendered black). sync() sets the
    settings' values right after; linked inputs (the user's textures) are left alone.
    """
    defaults = {item.identifier: item.default_value for item in node.node_tree.interface.items_tree
                if getattr(item, "in_out", None) == 'INPUT' and hasattr(item, "default_value")}
    for socket in node.inputs:
        if socket.is_linked or socket.identifier not in defaults or not hasattr(socket, "default_value"):
            continue
        value = defaults[socket.identifier]
        try:
            socket.default_value = tuple(value) if hasattr(value, "__len__") else value
        except (TypeError, ValueError):
            pass    # a socket type without a settable default (shader, geometry)


def restore_previous_surface(material):
    """Reconnect the Material Output to what fed it before S(wi)SS (when that node still exists)."""
    tree = material.node_tree
    for node in group_nodes(material):
        previous = node.get("swiss_sss_previous_surface")
        output = compat.material_output_node(tree)
        if previous and output is not None and previous[0] in tree.nodes:
            from_node = tree.nodes[previous[0]]
            tree.links.new(compat.socket(from_node.outputs, previous[1]), compat.socket(output.inputs, "Surface"))


# -- live node values -----------------------------------------------------------------------------

def sync(material):
    """Bring the material's group (structure) and group-node values up to date with its settings
    when they are valid (else the group is left as it is)."""
    if material is None or material.node_tree is None or compat.is_linked_data(material):
        return
    settings = read_settings(material)
    found = group_nodes(material)
    if not found:
        return
    if not settings["enabled"]:
        # Switched off: give the Material Output back to what fed it before (when it still exists).
        output = compat.material_output_node(material.node_tree)
        if output is not None and any(link.from_node == found[0] for link in compat.socket(output.inputs, "Surface").links):
            restore_previous_surface(material)
            found[0]["swiss_sss_disconnected"] = True
        return
    if plain_settings.validate(settings):
        # A value no setting may hold (NaN from a script or driver, an infinite radius): the group
        # keeps its last valid values, so no NaN reaches a render; the panel lists the error
        # (scene_state.warnings_for) and baking, the prepass and batch renders refuse it.
        return
    components = plain_settings.group_structure(settings)
    if found[0].node_tree is None or found[0].node_tree.get(nodes.SIGNATURE_KEY) != " ".join(components) \
            or found[0].node_tree.get(nodes.VERSION_KEY) != nodes.GROUP_VERSION:
        _ensure_group_node(material, components)
    node = group_nodes(material)[0]
    output = compat.material_output_node(material.node_tree)
    if output is not None and node.get("swiss_sss_disconnected"):
        # Switched back on: take the output again (a link the user changed by hand is left alone).
        material.node_tree.links.new(next(s for s in node.outputs if s.name == "Shader"),
                                     compat.socket(output.inputs, "Surface"))
        del node["swiss_sss_disconnected"]
    values = node_values.node_values(material, settings)
    for node in group_nodes(material):
        node_values.set_inputs(node, values)


def settings_changed(material):
    """Property update callback: live node values (staleness follows from the hashes)."""
    if _suspended or material is None:
        return
    sync(material)
