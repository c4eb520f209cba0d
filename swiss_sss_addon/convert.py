"""Convert from Principled BSDF: a new S(wi)SS material with the look of a Principled skin.

``convert_principled(target)`` reads the Principled BSDF that feeds the material's output (its
Base Color, Subsurface Weight / Radius / Scale / IOR / Anisotropy and method, Roughness, IOR,
Specular IOR Level and Tint, Coat), maps the values with ``core.principled`` (every Cycles radius
convention of this Blender undone), and makes a **copy** of the material set up as S(wi)SS: the
Principled node stays in the copy (no longer connected), textures linked to its Base Color,
Roughness, Coat Roughness and Normal feed the group's Scatter Map and Diffuse Color, the
glossiness of the matching specular (through a roughness → glossiness conversion, nodes in the
material) and the group's Normal. The original material is not changed; it gets a fake user so it
stays in the file when no object uses it any more.
"""
import bpy

from . import compat
from ..core import principled
from ..core.errors import SwissSSSError
from .material import check_editable, group_nodes, setup_material
from .tables import bake_profiles

INPUTS = {"base_color": "Base Color", "subsurface_weight": "Subsurface Weight",
          "subsurface_radius": "Subsurface Radius", "subsurface_scale": "Subsurface Scale",
          "subsurface_ior": "Subsurface IOR", "subsurface_anisotropy": "Subsurface Anisotropy",
          "roughness": "Roughness", "ior": "IOR", "specular_ior_level": "Specular IOR Level",
          "specular_tint": "Specular Tint", "coat_weight": "Coat Weight", "coat_roughness": "Coat Roughness",
          "coat_ior": "Coat IOR", "coat_tint": "Coat Tint"}
NEUTRAL = {"subsurface_anisotropy": 0.0}
CONVERSION_FRAME = "S(wi)SS: roughness to glossiness"
CONVERTED_FROM = "swiss_sss_converted_from"


def principled_node(material):
    """The Principled BSDF linked to the material's output Surface, else the only one in its tree."""
    tree = getattr(material, "node_tree", None)
    if tree is None:
        raise SwissSSSError("material {!r} has no node tree: nothing to convert".format(material.name))
    output = compat.material_output_node(tree)
    if output is not None:
        surface = compat.socket(output.inputs, "Surface")
        for link in surface.links:
            if link.from_node.bl_idname == "ShaderNodeBsdfPrincipled":
                return link.from_node
    found = [n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled"]
    if len(found) == 1:
        return found[0]
    raise SwissSSSError("material {!r} has {} Principled BSDF nodes and none feeds its output: connect the one to "
                        "convert to the Material Output".format(material.name, len(found) or "no"))


def _value(socket):
    value = socket.default_value
    try:
        return tuple(float(v) for v in value)
    except TypeError:
        return float(value)


def principled_values(node):
    """{key of core.principled: value} of a Principled BSDF's inputs (unlinked values; a linked
    input reads its socket's value, what the texture replaces)."""
    values = {}
    for key, name in INPUTS.items():
        socket = next((s for s in node.inputs if s.name == name), None)
        if socket is None:
            raise SwissSSSError("the Principled BSDF {!r} has no input {!r} (Blender {}): not a 4.x/5.x "
                                "Principled".format(node.name, name, bpy.app.version_string))
        # An input the method hides (Subsurface IOR and Anisotropy outside Random Walk Skin on 4.x)
        # does not act: its neutral value.
        values[key] = _value(socket) if socket.enabled else NEUTRAL.get(key, _value(socket))
    method = getattr(node, "subsurface_method", "RANDOM_WALK")
    values["subsurface_method"] = "RANDOM_WALK" if method not in principled.METHODS else method
    return values


def _linked(node, name):
    socket = next((s for s in node.inputs if s.name == name), None)
    return socket.links[0].from_socket if socket is not None and socket.is_linked else None


def _roughness_to_glossiness(tree, source, location):
    """Math nodes for core.principled.roughness_to_glossiness: g = 1 − (2 / r⁴ − 1)^(−2/7)."""
    steps = (('POWER', None, 4.0), ('DIVIDE', 2.0, None), ('SUBTRACT', None, 1.0), ('POWER', None, -2.0 / 7.0),
             ('SUBTRACT', 1.0, None))
    frame = tree.nodes.new("NodeFrame")
    frame.label = CONVERSION_FRAME
    current = source
    for index, (operation, first, second) in enumerate(steps):
        node = tree.nodes.new("ShaderNodeMath")
        node.operation = operation
        node.use_clamp = index == len(steps) - 1
        node.parent = frame
        node.location = (location[0] + 160 * index, location[1])
        if first is None:
            tree.links.new(current, node.inputs[0])
            node.inputs[1].default_value = second
        else:
            node.inputs[0].default_value = first
            tree.links.new(current, node.inputs[1])
        current = node.outputs[0]
    return current


def convert_principled(target=None, assign=True, name=None, bake=True, context=None):
    """(new material, notes): the S(wi)SS copy of ``target``'s Principled material (an Object: its
    active material, assigned in its place when ``assign``; a Material: the copy only)."""
    context = context or bpy.context
    target = target if target is not None else getattr(context, "object", None)
    obj = target if isinstance(target, bpy.types.Object) else None
    material = target.active_material if obj is not None else target
    if material is None:
        raise SwissSSSError("nothing to convert: {} has no material".format(
            "object {!r}".format(obj.name) if obj is not None else "no object or material given"))
    check_editable(material)
    node = principled_node(material)
    changes, notes = principled.settings_from_principled(principled_values(node), compat.RANDOM_WALK_RADIUS_PER_MFP,
                                                         compat.RANDOM_WALK_TABLE)
    links = {key: _linked(node, label) for key, label in (("base", "Base Color"), ("roughness", "Roughness"),
                                                          ("coat_roughness", "Coat Roughness"), ("normal", "Normal"))}
    new = material.copy()
    new.name = name or material.name + " S(wi)SS"
    try:
        setup_material(new, settings=changes, allow_shared=True, context=context)
        tree = new.node_tree
        group = group_nodes(new)[0]
        copy_node = tree.nodes[node.name]

        def source_in_copy(socket):
            return None if socket is None else \
                next(s for s in tree.nodes[socket.node.name].outputs if s.identifier == socket.identifier)

        inputs = {s.name: s for s in group.inputs}
        base = source_in_copy(links["base"])
        if base is not None:
            for label in ("SSS1 Scatter Map", "Diffuse Color"):
                if label in inputs:
                    tree.links.new(base, inputs[label])
        has_coat = changes["specular2"]["weight"] > 0.0      # the coat is Specular 1, the base specular 2
        for key, label in (("roughness", "Specular 2" if has_coat else "Specular 1"),
                           ("coat_roughness", "Specular 1" if has_coat else None)):
            source = source_in_copy(links[key])
            if source is not None and label is not None and label + " Glossiness" in inputs:
                glossiness = _roughness_to_glossiness(tree, source, (copy_node.location.x,
                                                                     copy_node.location.y - 700))
                tree.links.new(glossiness, inputs[label + " Glossiness"])
        normal = source_in_copy(links["normal"])
        if normal is not None and "Normal" in inputs:
            tree.links.new(normal, inputs["Normal"])
        new[CONVERTED_FROM] = material.name
        if bake:
            bake_profiles(new)
    except Exception:
        bpy.data.materials.remove(new)
        raise
    material.use_fake_user = True
    if obj is not None and assign:
        for slot in obj.material_slots:
            if slot.material == material:
                slot.material = new
    return new, notes
