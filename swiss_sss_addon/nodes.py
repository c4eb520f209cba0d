"""Generator of the Cycles node group "S(wi)SS" (built from code; no stored .blend).

The group's structure depends only on which components are present (a layer enabled with a
non-zero weight, a specular with a non-zero weight, ...): components that are off produce no
nodes. Groups are shared by every material with the same structure, found by the signature and
version stamped on them; the group with every component is named ``S(wi)SS``. Every number that
varies per material is a group input, set on the material's group node (``api.sync_node_values``).

Inside, per present component (DESIGN.md §2, §4):

* SSS, exact: an Attribute node (Geometry) reading the prepass result named after the AOV contract
  (``sss1_front`` … ``sss3_back``, exitance / π), × tint × weight, summed into an Emission. A
  missing attribute reads as black in Cycles, so before the prepass exists the SSS renders black.
* SSS, live preview: per layer a Subsurface Scattering node (Random Walk) with the Color and
  Radius fitted to the layer's baked profile (``profiles.preview_fit``), scaled by the weight.
  It is used where the group input "Live Preview" is on, and wherever the object has no prepass
  result yet: the prepass also writes a FLOAT point attribute ``sss_prepass`` = 1, which reads 0
  where it is missing. (A missing colour attribute's Alpha reads 1 in Cycles, measured on 4.5
  and 5.3, so the result attributes themselves cannot tell.) Where the preview shows, its light is
  in Cycles' diffuse passes: the S(wi)SS AOVs, colour outputs and factors are × (1 − the preview's
  mix factor), so they hold only the prepass light the beauty shows (0 under a full preview).
* Lambert diffuse added to the SSS; then two glossy (GGX) layers mixed over it by Fresnel(IOR) ×
  weight, specular 2 first, specular 1 on top. Specular 2's glossy colour is × (1 − the View Layer
  attribute ``swiss_sss_mute_specular2``): the companion view layer of exact specular passes
  (docs/compositing.md §3a) sets it to 1, every other view layer reads 0.
* Scatter Map per layer (docs/material.md §3): a colour input a texture is linked to; the exit is
  tinted by (Scatter Map / Map Reference)^(1 − Pre-Scatter), the prepass applies the rest to the
  light entering, so a flat region of the map's colour renders that colour.
* UV route (docs/prepass.md §6): per SSS component a colour input "<component> Texture", which the
  prepass links to an Image Texture of its results on a coarse mesh with a UV map; the group mixes
  it over the attribute by the FLOAT point attribute ``sss_prepass_uv`` (0 where missing), so other
  objects sharing the material keep reading their attributes.
* One AOV Output node per component with the contract names, inside the group (measured to work
  on 4.5 and 5.3, see docs/material.md).
* Thin parts (core.contract.PART_ATTRIBUTES, written by the prepass with Thin Parts or See-Through):
  ``sss_transmittance`` T0 (the part's transmittance e^(−σt d) at normal incidence, 0 where no far
  side is near) and ``sss_thin_exit`` E: each layer's front and back components × (1 − T)(1 + E),
  T = T0^(1/cos θt) (θt the refracted view angle), the exit of light emitted uniformly through the
  part's depth (limb-brightened where it is optically thin, 1 where thick or the attributes are
  missing; single scattering keeps its own law).
* See-Through (structure token ``see_through``, docs/material.md): a Transparent BSDF of colour
  (1 − F)² T added under the specular layers (F Fresnel(IOR) at the view). A back face met having
  crossed a transparent surface (Light Path: Transparent Depth > 0) is the part's far side seen
  from inside: there the surface is only a white Transparent BSDF (no SSS; AOVs and factors 0).
  Shadow rays see the part opaque, as without See-Through: for them the group's shader is a Mix
  Shader at factor 1 toward no closure, so that Cycles' SVM jumps over everything else (a
  transparent closure in the graph makes every shadow ray that meets the object evaluate its
  shader).

Glossiness → roughness (V-Ray Phong glossiness, documented in docs/material.md): V-Ray turns
glossiness g into a Phong exponent n = (1 − g)^−3.5 − 1; the Beckmann/GGX width matching a Phong
lobe is α = √(2 / (n + 2)) (Walter et al. 2007, eq. 33 inverse); Cycles' roughness is √α, so
roughness = (2 / ((1 − g)^−3.5 + 1))^¼: g = 1 gives 0 (mirror), g = 0 gives 1.
"""
import math
import numbers

import bpy

from . import compat
from ..core.contract import (AOV_NAMES, COMPONENT_LAYER, MATERIAL_COMPONENTS as ALL_COMPONENTS, PREPASS_FLAG,
                             SEE_THROUGH, SPECULAR_MUTE_ATTRIBUTE, SSS_COMPONENTS, THIN_EXIT_ATTRIBUTE,
                             TRANSMITTANCE_ATTRIBUTE, UV_ROUTE_FLAG, datablock_name)
from ..core.errors import SwissSSSError
from ..core._physics import oblique

EXIT_DEGREE = oblique.EXIT_DEGREE

GROUP_VERSION = 9  # 4: specular 2 muted by a View Layer attribute (exact specular passes); 5: factor outputs;
#                   6: SSS AOVs and factors × (1 - the Random Walk preview's share); 7: exit shapes (single
#                   scattering's and each layer's multiple scattering's); 8: a thin part's exit shape
#                   (the part attributes) and See-Through; 9: See-Through's shadow rays skip the group
GROUP_NAME = "S(wi)SS"
SIGNATURE_KEY = "swiss_sss_signature"
VERSION_KEY = "swiss_sss_version"
NODE_MARK = "swiss_sss_group"
FACTOR_OUTPUT = "{} Factor"       # group output: the factor on the component's attribute (light groups)
TEXTURE_INPUT = "{} Texture"      # group input fed by the prepass's Image Texture (UV route, docs/prepass.md §6)
EXIT_INPUT = "SSS1 Single Exit {}"  # + k: the exit shape's coefficient of mu^k (profiles.oblique.exit_polynomial)
LAYER_EXIT_INPUT = "{} Exit {}"     # layer label, k: its multiple scattering's (profiles.oblique.multiple_exit_shape)

# Which group input weights each SSS component.
COMPONENT_WEIGHT = {"sss1_front": "SSS1 Weight", "sss1_back": "SSS1 Back Weight",
                    "sss1_single": "SSS1 Single Weight", "sss2_front": "SSS2 Weight", "sss3_back": "SSS3 Weight"}
SHORT_CODE = {"sss1_front": "1F", "sss1_back": "1B", "sss1_single": "1S", "sss2_front": "2F",
              "sss3_back": "3B", "diffuse": "D", "specular1": "S1", "specular2": "S2",
              SEE_THROUGH: "T"}  # group names stay short
LAYER_LABEL = {"sss1": "SSS1", "sss2": "SSS2", "sss3": "SSS3"}

MAP_FLOOR = 1e-4         # a layer colour darker than this in a channel counts as this (Scatter Map ratio)
GLOSSINESS_FLOOR = 1e-4  # 1 − g is clamped here before the −3.5 power: no division by zero at g = 1


def glossiness_to_roughness(glossiness):
    """Cycles roughness of a V-Ray Phong glossiness (see the module docstring); Python mirror."""
    one_minus = max(1.0 - glossiness, GLOSSINESS_FLOOR)
    return (2.0 / (one_minus ** -3.5 + 1.0)) ** 0.25


def roughness_of(glossiness):
    """The documented glossiness → roughness mapping, with a clear error outside [0, 1]."""
    if not (0.0 <= glossiness <= 1.0) or math.isnan(glossiness):
        raise SwissSSSError("glossiness must be within [0, 1] (got {})".format(glossiness))
    return glossiness_to_roughness(glossiness)


def group_name(components):
    if tuple(components) == ALL_COMPONENTS:
        return GROUP_NAME
    return datablock_name("{} ({})".format(GROUP_NAME, " ".join(SHORT_CODE[c] for c in components) or "empty"))


def preview_layers(components):
    """Layers that get a live-preview Random Walk node (their front or back part is present)."""
    layers = []
    for component in components:
        layer = COMPONENT_LAYER.get(component)
        if layer and component != "sss1_single" and layer not in layers:
            layers.append(layer)
    return layers


def find_group(components):
    key = " ".join(components)
    for group in bpy.data.node_groups:
        if group.bl_idname == "ShaderNodeTree" and group.get(SIGNATURE_KEY) == key and group.library is None:
            return group
    return None


def ensure_group(components):
    """The node group for these components: reused when current, rebuilt in place when older."""
    components = tuple(components)
    group = find_group(components)
    if group is not None and group.get(VERSION_KEY) == GROUP_VERSION:
        return group
    if group is None:
        group = bpy.data.node_groups.new(group_name(components), 'ShaderNodeTree')
    _build(group, components)
    group[SIGNATURE_KEY] = " ".join(components)
    group[VERSION_KEY] = GROUP_VERSION
    return group


class _Builder:
    """Small helper: nodes in columns, links by socket identifier."""

    def __init__(self, tree):
        self.tree = tree
        self.column = {}

    def node(self, idname, column, label=None, **properties):
        node = self.tree.nodes.new(idname)
        row = self.column.get(column, 0)
        self.column[column] = row + 1
        node.location = (column * 220.0, -row * 160.0)
        if label:
            node.label = label
        for name, value in properties.items():
            setattr(node, name, value)
        return node

    def link(self, from_socket, to_socket):
        self.tree.links.new(from_socket, to_socket)

    def math(self, operation, a, b, column, clamp=False, c=None):
        """Math ``operation`` of a and b (and c: Multiply Add's addend)."""
        node = self.node("ShaderNodeMath", column, operation=operation, use_clamp=clamp)
        for index, value in enumerate((a, b) if c is None else (a, b, c)):
            target = node.inputs[index]
            if isinstance(value, bpy.types.NodeSocket):
                self.link(value, target)
            else:
                target.default_value = value
        return node.outputs[0]

    def scale_color(self, color, factor, column):
        """color × factor (Vector Math Scale keeps the three channels)."""
        node = self.node("ShaderNodeVectorMath", column, operation='SCALE')
        self.link(color, compat.socket(node.inputs, "Vector"))
        scale = compat.socket(node.inputs, "Scale")
        if isinstance(factor, bpy.types.NodeSocket):
            self.link(factor, scale)
        else:
            scale.default_value = factor
        return compat.socket(node.outputs, "Vector")

    def multiply_colors(self, a, b, column):
        node = self.node("ShaderNodeVectorMath", column, operation='MULTIPLY')
        self.link(a, node.inputs[0])
        self.link(b, node.inputs[1])
        return compat.socket(node.outputs, "Vector")

    def map_factor(self, texture, reference, exponent, column):
        """(texture / reference)^exponent per channel: a scatter-colour map's share, relative to the
        colour the layer's profile gives a flat region (the reference is floored at MAP_FLOOR)."""
        floor = self.node("ShaderNodeVectorMath", column, operation='MAXIMUM')
        self.link(reference, floor.inputs[0])
        floor.inputs[1].default_value = (MAP_FLOOR,) * 3
        ratio = self.node("ShaderNodeVectorMath", column, operation='DIVIDE')
        self.link(texture, ratio.inputs[0])
        self.link(compat.socket(floor.outputs, "Vector"), ratio.inputs[1])
        split = self.node("ShaderNodeSeparateXYZ", column + 1)
        self.link(compat.socket(ratio.outputs, "Vector"), split.inputs[0])
        join = self.node("ShaderNodeCombineXYZ", column + 2)
        for channel in range(3):
            positive = self.math('MAXIMUM', split.outputs[channel], 0.0, column + 1)
            self.link(self.math('POWER', positive, exponent, column + 2), join.inputs[channel])
        return join.outputs[0]

    def multiply_add(self, a, b, c, column):
        """a × b + c per channel (Vector Math Multiply Add; a float socket or number reads as
        (x, x, x))."""
        node = self.node("ShaderNodeVectorMath", column, operation='MULTIPLY_ADD')
        for index, value in enumerate((a, b, c)):
            if isinstance(value, bpy.types.NodeSocket):
                self.link(value, node.inputs[index])
            else:
                node.inputs[index].default_value = (value,) * 3 if isinstance(value, numbers.Real) else value
        return compat.socket(node.outputs, "Vector")

    def power_colors(self, color, exponent, column):
        """color^exponent per channel: one Vector Math Power where Blender has it (4.5 on), else
        three Math Powers between a Separate and a Combine XYZ (4.2)."""
        if compat.VECTOR_POWER:
            node = self.node("ShaderNodeVectorMath", column, operation='POWER')
            self.link(color, node.inputs[0])
            self.link(exponent, node.inputs[1])
            return compat.socket(node.outputs, "Vector")
        split, join = self.node("ShaderNodeSeparateXYZ", column), self.node("ShaderNodeCombineXYZ", column + 1)
        self.link(color, split.inputs[0])
        for k in range(3):
            self.link(self.math('POWER', split.outputs[k], exponent, column), join.inputs[k])
        return join.outputs[0]

    def add_colors(self, a, b, column):
        node = self.node("ShaderNodeVectorMath", column, operation='ADD')
        self.link(a, node.inputs[0])
        self.link(b, node.inputs[1])
        return compat.socket(node.outputs, "Vector")

    def add_shaders(self, a, b, column):
        if a is None:
            return b
        if b is None:
            return a
        node = self.node("ShaderNodeAddShader", column)
        self.link(a, node.inputs[0])
        self.link(b, node.inputs[1])
        return node.outputs[0]

    def mix_shaders(self, factor, a, b, column):
        """(1 − factor)·a + factor·b; an unlinked side is no closure, which scales the other."""
        node = self.node("ShaderNodeMixShader", column)
        fac = compat.socket(node.inputs, "Fac")
        if isinstance(factor, bpy.types.NodeSocket):
            self.link(factor, fac)
        else:
            fac.default_value = factor
        if a is not None:
            self.link(a, compat.socket(node.inputs, "Shader"))
        if b is not None:
            self.link(b, compat.socket(node.inputs, "Shader_001"))
        return node.outputs[0]

    def aov(self, name, color, column):
        node = self.node("ShaderNodeOutputAOV", column, label="AOV " + name)
        node.aov_name = name
        self.link(color, compat.socket(node.inputs, "Color"))


def _inputs(group, components):
    """Declare the group interface; returns nothing (sockets are read back by name)."""
    new = compat.new_interface_socket
    new(group, "Shader", 'OUTPUT', 'NodeSocketShader', description="S(wi)SS surface")
    for name in AOV_NAMES:
        if name in components or (name == "sss_combined" and any(c in SSS_COMPONENTS for c in components)):
            new(group, name, 'OUTPUT', 'NodeSocketColor',
                description="Component value for the {} AOV (the AOV Output inside writes the same)".format(name))
    for name in (c for c in SSS_COMPONENTS if c in components):
        new(group, FACTOR_OUTPUT.format(name), 'OUTPUT', 'NodeSocketColor',
            description="What the {} attribute is multiplied by (tint, exit map, weight): the light groups' "
                        "AOVs use it".format(name))

    def number(name, default, low, high, description, parent=None, subtype=None):
        item = new(group, name, 'INPUT', 'NodeSocketFloat', parent=parent, description=description)
        item.default_value, item.min_value, item.max_value = default, low, high
        if subtype:
            item.subtype = subtype

    def color(name, default, description, parent=None):
        item = new(group, name, 'INPUT', 'NodeSocketColor', parent=parent, description=description)
        item.default_value = tuple(default) + (1.0,)

    for component in (c for c in components if c in SSS_COMPONENTS):
        color(TEXTURE_INPUT.format(component), (0.0, 0.0, 0.0),
              "Set by the prepass (UV route): its image of {}, used where the object's {} is 1".format(
                  component, UV_ROUTE_FLAG))
    normal = new(group, "Normal", 'INPUT', 'NodeSocketVector',
                 description="Shading normal of the diffuse, specular and preview layers (link a Normal Map or "
                             "Bump node); unlinked, the surface's own normal")
    normal.hide_value = True
    number("Live Preview", 0.0, 0.0, 1.0, "1: Cycles' Random Walk fitted per layer; 0: the prepass result "
           "(objects without a prepass result always use the preview)", subtype='FACTOR')
    number("IOR", 1.3, 1.0, 2.5, "Index of refraction of the medium")
    for layer in LAYER_LABEL:
        parts = [c for c in components if COMPONENT_LAYER.get(c) == layer]
        if not parts:
            continue
        label = LAYER_LABEL[layer]
        panel = compat.new_interface_panel(group, label)
        for component in parts:
            number(COMPONENT_WEIGHT[component], 1.0, 0.0, 1.0, "Weight of " + component, panel, 'FACTOR')
        if "sss1_single" in parts:
            for k in range(EXIT_DEGREE + 1):
                item = new(group, EXIT_INPUT.format(k), 'INPUT', 'NodeSocketVector', parent=panel,
                           description="Set by S(wi)SS: single scattering's exit radiance over the Lambertian, "
                                       "sum_k c_k mu^k in the view cosine mu (1, 0, ... with Oblique Light off)")
                item.default_value = (1.0, 1.0, 1.0) if k == 0 else (0.0, 0.0, 0.0)
        if any(c != "sss1_single" for c in parts):
            for k in range(EXIT_DEGREE + 1):
                item = new(group, LAYER_EXIT_INPUT.format(label, k), 'INPUT', 'NodeSocketVector', parent=panel,
                           description="Set by S(wi)SS: the layer's multiple scattering's exit radiance over the "
                                       "Lambertian, sum_k c_k mu^k in the view cosine mu (1, 0, ... with Oblique "
                                       "Light off)")
                item.default_value = (1.0, 1.0, 1.0) if k == 0 else (0.0, 0.0, 0.0)
        color(label + " Tint", (1.0, 1.0, 1.0), "Multiplies the layer after scattering", panel)
        color(label + " Scatter Map", (0.8, 0.8, 0.8), "Link a texture to colour the layer: a flat region renders "
              "the texture's colour; Pre-Scatter says how much of it acts before scattering (S(wi)SS sets the "
              "unlinked value to the layer's own colour)", panel)
        color(label + " Map Reference", (0.8, 0.8, 0.8), "Set by S(wi)SS: the colour the layer's profile gives a "
              "flat region (its table's total reflectance); the map acts as Scatter Map / this", panel)
        number(label + " Pre-Scatter", 0.5, 0.0, 1.0, "Set by S(wi)SS from the layer's Pre-Scatter: the map's share "
               "(as an exponent) applied to the light entering, in the prepass; the rest tints the exit", panel,
               'FACTOR')
        if layer in preview_layers(components):
            color(label + " Preview Color", (0.8, 0.8, 0.8), "Random Walk albedo fitted to the profile", panel)
            item = new(group, label + " Preview Radius", 'INPUT', 'NodeSocketVector', parent=panel,
                       description="Random Walk radius fitted to the profile (Cycles' convention)")
            item.default_value = (1.0, 1.0, 1.0)
            item.min_value = 0.0
    if "diffuse" in components:
        panel = compat.new_interface_panel(group, "Diffuse")
        color("Diffuse Color", (0.8, 0.8, 0.8), "Lambert colour", panel)
        number("Diffuse Weight", 1.0, 0.0, 1.0, "Lambert weight", panel, 'FACTOR')
    for key, label in (("specular1", "Specular 1"), ("specular2", "Specular 2")):
        if key not in components:
            continue
        panel = compat.new_interface_panel(group, label)
        color(label + " Color", (1.0, 1.0, 1.0), "Glossy colour", panel)
        number(label + " Weight", 1.0, 0.0, 1.0, "Glossy weight (× Fresnel)", panel, 'FACTOR')
        number(label + " Glossiness", 0.7, 0.0, 1.0, "Phong glossiness; roughness = (2/((1−g)^−3.5+1))^¼",
               panel, 'FACTOR')
        number(label + " IOR", 1.4, 1.0, 5.0, "Fresnel index of refraction", panel)


def _view_cosine(b, geometry):
    """mu = |N · I|, the cosine between the surface normal and the direction it is seen from
    (Geometry: Normal, Incoming), at most 1."""
    dot = b.node("ShaderNodeVectorMath", 1, operation='DOT_PRODUCT')
    b.link(compat.socket(geometry.outputs, "Normal"), dot.inputs[0])
    b.link(compat.socket(geometry.outputs, "Incoming"), dot.inputs[1])
    return b.math('MINIMUM', b.math('ABSOLUTE', compat.socket(dot.outputs, "Value"), 0.0, 2), 1.0, 2)


def _exit_shape(b, mu, source, name=EXIT_INPUT):
    """sum_k c_k mu^k (Horner, one Multiply Add per degree) of the inputs ``name``.format(k) at the
    view cosine ``mu``, floored at 0."""
    value = source[name.format(EXIT_DEGREE)]
    for k in range(EXIT_DEGREE - 1, -1, -1):
        value = b.multiply_add(value, mu, source[name.format(k)], 2)
    floor = b.node("ShaderNodeVectorMath", 3, operation='MAXIMUM')
    b.link(value, floor.inputs[0])
    floor.inputs[1].default_value = (0.0, 0.0, 0.0)
    return compat.socket(floor.outputs, "Vector")


def _thin_part(b, geometry, source, view):
    """(T, thin exit) of the prepass's part attributes (core.contract.PART_ATTRIBUTES), per channel:
    T = T0^(1/cos θt), the light crossing the part along the view (T0 its transmittance at normal
    incidence, cos² θt = 1 − (1 − μ²)/η² = μ²/η² + 1 − 1/η² the refracted view cosine, ``view`` μ),
    and the exit shape of a thin part's light, (1 − T)(1 + E) (E = 1/N − 1:
    core.prepass_math.thin_exit), exactly 1 where the attributes are missing or 0 (a thick part, no
    Thin Parts, no prepass). The prepass writes T0 in [0, 1]. Every node here runs at every shading
    point of the object (nothing in it is constant), so it is kept to a few."""
    t0 = b.node("ShaderNodeAttribute", 1, label=TRANSMITTANCE_ATTRIBUTE, attribute_type='GEOMETRY',
                attribute_name=TRANSMITTANCE_ATTRIBUTE)
    norm = b.node("ShaderNodeAttribute", 1, label=THIN_EXIT_ATTRIBUTE, attribute_type='GEOMETRY',
                  attribute_name=THIN_EXIT_ATTRIBUTE)
    inverse = b.math('DIVIDE', 1.0, b.math('MULTIPLY', source["IOR"], source["IOR"], 1), 1)    # 1/η² (IOR >= 1)
    cosine2 = b.math('MULTIPLY_ADD', b.math('MULTIPLY', view, view, 1), inverse, 2,
                     c=b.math('SUBTRACT', 1.0, inverse, 1))
    cosine = b.math('MAXIMUM', b.math('SQRT', cosine2, 0.0, 2), 1e-3, 2)
    exponent = b.math('DIVIDE', 1.0, cosine, 2)
    through = b.power_colors(compat.socket(t0.outputs, "Color"), exponent, 3)
    lost = b.node("ShaderNodeVectorMath", 3, operation='SUBTRACT')          # 1 − T
    lost.inputs[0].default_value = (1.0, 1.0, 1.0)
    b.link(through, lost.inputs[1])
    extra = b.node("ShaderNodeVectorMath", 3, operation='MAXIMUM')         # max(E, 0)
    b.link(compat.socket(norm.outputs, "Color"), extra.inputs[0])
    extra.inputs[1].default_value = (0.0, 0.0, 0.0)
    lost = compat.socket(lost.outputs, "Vector")
    shape = b.multiply_add(compat.socket(extra.outputs, "Vector"), lost, lost, 4)    # (1 − T)(1 + E)
    return through, shape


def _see_through(b, through, source, inside):
    """The Transparent BSDF of the light crossing the part: (1 − F)² T per channel (``through``:
    _thin_part's T), F Fresnel at the IOR; 0 on the far side seen from inside (there the ray only
    leaves). Shadow rays never reach it (_build's last mix)."""
    fresnel = b.node("ShaderNodeFresnel", 5, label="See-Through Fresnel")
    b.link(source["IOR"], compat.socket(fresnel.inputs, "IOR"))
    crosses = b.math('SUBTRACT', 1.0, compat.socket(fresnel.outputs, "Fac"), 6, clamp=True)
    weight = b.math('MULTIPLY', crosses, crosses, 6)                # the two faces' (1 − F)
    weight = b.math('MULTIPLY', weight, b.math('SUBTRACT', 1.0, inside, 6, clamp=True), 7)
    transparent = b.node("ShaderNodeBsdfTransparent", 8, label="See-Through")
    b.link(b.scale_color(through, weight, 7), compat.socket(transparent.inputs, "Color"))
    return transparent.outputs[0]


def _build(group, components):
    see_through = SEE_THROUGH in components
    group.nodes.clear()
    compat.clear_interface(group)
    _inputs(group, components)
    b = _Builder(group)
    group_in = b.node("NodeGroupInput", 0)
    group_out = b.node("NodeGroupOutput", 9)
    source = {s.name: s for s in group_in.outputs if s.name}

    def out(name):
        return next(s for s in group_out.inputs if s.name == name)

    # The shading normal: the "Normal" input where linked (a zero vector where not), else the surface's.
    geometry = b.node("ShaderNodeNewGeometry", 0)
    length = b.node("ShaderNodeVectorMath", 0, operation='LENGTH')
    b.link(source["Normal"], length.inputs[0])
    linked = b.math('GREATER_THAN', compat.socket(length.outputs, "Value"), 1e-6, 1)
    choose = b.node("ShaderNodeMix", 1, label="shading normal", data_type='VECTOR')
    choose.clamp_factor = True
    b.link(linked, choose.inputs[0])
    b.link(compat.socket(geometry.outputs, "Normal"), choose.inputs[4])
    b.link(source["Normal"], choose.inputs[5])
    shading_normal = choose.outputs[1]

    # Where the Random Walk preview shows (Live Preview, or no prepass result: the flag reads 0), the
    # S(wi)SS AOVs and factors carry only the prepass's share of the beauty: keep = 1 - use_preview.
    use_preview = keep = None
    if preview_layers(components) and any(c in SSS_COMPONENTS for c in components):
        flag = b.node("ShaderNodeAttribute", 0, label=PREPASS_FLAG, attribute_type='GEOMETRY',
                      attribute_name=PREPASS_FLAG)
        missing = b.math('SUBTRACT', 1.0, compat.socket(flag.outputs, "Fac"), 1, clamp=True)
        use_preview = b.math('MAXIMUM', source["Live Preview"], missing, 2, clamp=True)
        keep = b.math('SUBTRACT', 1.0, use_preview, 3, clamp=True)

    # See-Through: a back face reached through a transparent surface is the part's far side seen
    # from inside (the ray crossed its front): there the surface only lets the light out.
    inside = light_path = None
    if see_through:
        light_path = b.node("ShaderNodeLightPath", 0)
        crossed = b.math('GREATER_THAN', compat.socket(light_path.outputs, "Transparent Depth"), 0.5, 1)
        inside = b.math('MULTIPLY', compat.socket(geometry.outputs, "Backfacing"), crossed, 1)
        outside = b.math('SUBTRACT', 1.0, inside, 2, clamp=True)
        keep = outside if keep is None else b.math('MULTIPLY', keep, outside, 3)

    def shown(color, column):
        return color if keep is None else b.scale_color(color, keep, column)

    # Exact SSS from the prepass attributes.
    sss_sum = aov_sum = None
    route = None
    post_scatter, exit_shapes, view = {}, {}, None
    through = thin_shape = None
    if any(c in SSS_COMPONENTS for c in components):
        view = _view_cosine(b, geometry)        # one for every component and the thin part
        through, thin_shape = _thin_part(b, geometry, source, view)
    for component in (c for c in components if c in SSS_COMPONENTS):
        attribute = b.node("ShaderNodeAttribute", 1, label=component, attribute_type='GEOMETRY',
                           attribute_name=component)
        if route is None:
            route = b.node("ShaderNodeAttribute", 0, label=UV_ROUTE_FLAG, attribute_type='GEOMETRY',
                           attribute_name=UV_ROUTE_FLAG)
        # The prepass image (UV route) where the object's flag is 1, the attribute elsewhere.
        mix = b.node("ShaderNodeMix", 1, label=component + " route", data_type='RGBA')
        mix.clamp_factor = True
        b.link(compat.socket(route.outputs, "Fac"), mix.inputs[0])
        b.link(compat.socket(attribute.outputs, "Color"), mix.inputs[6])
        b.link(source[TEXTURE_INPUT.format(component)], mix.inputs[7])
        label = LAYER_LABEL[COMPONENT_LAYER[component]]
        if label not in post_scatter:     # the map's share at the exit: (map / reference)^(1 − pre)
            exponent = b.math('SUBTRACT', 1.0, source[label + " Pre-Scatter"], 1, clamp=True)
            post_scatter[label] = b.multiply_colors(
                source[label + " Tint"], b.map_factor(source[label + " Scatter Map"], source[label + " Map Reference"],
                                                      exponent, 1), 3)
        # tint, exit map and weight first: with unlinked inputs Cycles folds them into one constant
        factor = b.scale_color(post_scatter[label], source[COMPONENT_WEIGHT[component]], 3)
        # the exit radiance is not Lambertian: × the exit shape (single scattering's, or the layer's
        # multiple scattering's; one per layer, shared by its front and back components)
        if component == "sss1_single":
            factor = b.multiply_colors(factor, _exit_shape(b, view, source), 3)
        else:
            if label not in exit_shapes:        # the layer's exit shape, and a thin part's (1 where thick)
                exit_shapes[label] = b.multiply_colors(
                    _exit_shape(b, view, source, LAYER_EXIT_INPUT.format(label, "{}")), thin_shape, 3)
            factor = b.multiply_colors(factor, exit_shapes[label], 3)
        weighted = b.multiply_colors(mix.outputs[2], factor, 4)
        b.link(shown(factor, 4), out(FACTOR_OUTPUT.format(component)))
        aov_value = shown(weighted, 4)
        b.aov(component, aov_value, 4)
        b.link(aov_value, out(component))
        sss_sum = weighted if sss_sum is None else b.add_colors(sss_sum, weighted, 4)
        aov_sum = aov_value if aov_sum is None else b.add_colors(aov_sum, aov_value, 4)
    exact = None
    if sss_sum is not None:
        b.aov("sss_combined", aov_sum, 5)
        b.link(aov_sum, out("sss_combined"))
        emission = b.node("ShaderNodeEmission", 5, label="SSS (prepass)")
        b.link(sss_sum, compat.socket(emission.inputs, "Color"))
        compat.socket(emission.inputs, "Strength").default_value = 1.0
        exact = emission.outputs[0]

    # Live preview: Cycles' Random Walk per layer, fitted to the layer's profile.
    preview = None
    for layer in preview_layers(components):
        label = LAYER_LABEL[layer]
        subsurface = b.node("ShaderNodeSubsurfaceScattering", 6, label=label + " preview", falloff='RANDOM_WALK')
        # The preview scatters on its own: the whole map ratio colours its albedo.
        ratio = b.map_factor(source[label + " Scatter Map"], source[label + " Map Reference"], 1.0, 3)
        albedo = b.multiply_colors(b.multiply_colors(source[label + " Preview Color"], source[label + " Tint"], 5),
                                   ratio, 5)
        b.link(albedo, compat.socket(subsurface.inputs, "Color"))
        b.link(source[label + " Preview Radius"], compat.socket(subsurface.inputs, "Radius"))
        compat.socket(subsurface.inputs, "Scale").default_value = 1.0
        b.link(source["IOR"], compat.socket(subsurface.inputs, "IOR"))
        b.link(shading_normal, compat.socket(subsurface.inputs, "Normal"))
        weight = source[COMPONENT_WEIGHT["sss1_front" if layer == "sss1" else
                                         ("sss2_front" if layer == "sss2" else "sss3_back")]] \
            if (layer != "sss1" or "sss1_front" in components) else source["SSS1 Back Weight"]
        scaled = b.mix_shaders(weight, None, subsurface.outputs[0], 7)
        preview = b.add_shaders(preview, scaled, 7)

    diffuse = None
    if "diffuse" in components:
        albedo = b.scale_color(source["Diffuse Color"], source["Diffuse Weight"], 5)
        b.aov("diffuse", albedo, 6)
        b.link(albedo, out("diffuse"))
        lambert = b.node("ShaderNodeBsdfDiffuse", 6, label="Lambert")
        b.link(albedo, compat.socket(lambert.inputs, "Color"))
        b.link(shading_normal, compat.socket(lambert.inputs, "Normal"))
        diffuse = lambert.outputs[0]

    if exact is not None and preview is not None:
        # Preview where asked, and where the object has no prepass result (the flag reads 0).
        sss = b.mix_shaders(use_preview, exact, preview, 8)
    else:
        sss = exact if exact is not None else preview
    base = b.add_shaders(sss, diffuse, 8)
    transparent = None
    if see_through:
        base = b.add_shaders(base, _see_through(b, through, source, inside), 8)
        transparent = b.node("ShaderNodeBsdfTransparent", 8, label="far side from inside")

    for key, label in (("specular2", "Specular 2"), ("specular1", "Specular 1")):
        if key not in components:
            continue
        one_minus = b.math('SUBTRACT', 1.0, source[label + " Glossiness"], 5)
        floored = b.math('MAXIMUM', one_minus, GLOSSINESS_FLOOR, 5)
        phong_plus_two = b.math('ADD', b.math('POWER', floored, -3.5, 6), 1.0, 6)
        alpha_squared = b.math('DIVIDE', 2.0, phong_plus_two, 7)  # divisor >= 2: no division by zero
        roughness = b.math('POWER', alpha_squared, 0.25, 7)
        glossy = b.node("ShaderNodeBsdfGlossy", 8, label=label, distribution='GGX')
        glossy_color = source[label + " Color"]
        if key == "specular2":
            # Muted (black, its mix kept) in the companion view layer of exact specular passes.
            mute = b.node("ShaderNodeAttribute", 5, label=SPECULAR_MUTE_ATTRIBUTE, attribute_type='VIEW_LAYER',
                          attribute_name=SPECULAR_MUTE_ATTRIBUTE)
            keep = b.math('SUBTRACT', 1.0, compat.socket(mute.outputs, "Fac"), 6, clamp=True)
            glossy_color = b.scale_color(glossy_color, keep, 7)
        b.link(glossy_color, compat.socket(glossy.inputs, "Color"))
        b.link(roughness, compat.socket(glossy.inputs, "Roughness"))
        b.link(shading_normal, compat.socket(glossy.inputs, "Normal"))
        fresnel = b.node("ShaderNodeFresnel", 6, label=label + " Fresnel")
        b.link(source[label + " IOR"], compat.socket(fresnel.inputs, "IOR"))
        b.link(shading_normal, compat.socket(fresnel.inputs, "Normal"))
        factor = b.math('MULTIPLY', compat.socket(fresnel.outputs, "Fac"), source[label + " Weight"], 7, clamp=True)
        specular_value = b.scale_color(source[label + " Color"], factor, 8)
        b.aov(key, specular_value, 8)
        b.link(specular_value, out(key))
        base = b.mix_shaders(factor, base, glossy.outputs[0], 9)

    if transparent is not None:
        # the far side seen from inside: the light goes on (the front applied the part's transmittance)
        base = b.mix_shaders(inside, base, transparent.outputs[0], 9)
        # Shadow rays: no closure, so the part is opaque to them; at factor 1 Cycles' SVM jumps over
        # the other side's nodes (the AOVs are camera rays' only), where a transparent closure in
        # the graph would have every shadow ray that meets the object evaluate all of it.
        base = b.mix_shaders(compat.socket(light_path.outputs, "Is Shadow Ray"), base, None, 9)
    if base is not None:
        b.link(base, out("Shader"))
    return group
