"""Step 2 of the prepass: Cycles bakes the irradiance at the samples of every object at once, with
the prepass's bake samples and one fixed seed (the same noise pattern every frame).

DIFFUSE direct + indirect, no colour filter, to a FLOAT_COLOR point attribute of each temporary
copy: B = E/π (BLENDER_NOTES.md §4); then the same bake once per light group, with only that
group's emitters lighting (``light_groups``). Meanwhile every S(wi)SS material renders as a Lambert of its
albedo (``core.prepass_math.bake_albedo``) and the originals are hidden from rendering. Each
temporary change registers its undo in ``restore`` (callables run in reverse by the job's cleanup),
so the scene comes back as it was, also on error or cancel.
"""
import bpy
import numpy as np

from . import compat
from .light_groups import isolated
from ..core import prepass_math as pm
from ..core.contract import LAYERS
from ..core.errors import SwissSSSError
from .material import read_settings, scene_materials
from .tables import material_luts

LAMBERT_NODE = "SwissSSS prepass Lambert"
EMISSION_NODE = "SwissSSS prepass map"
TOON_NODE = "SwissSSS prepass incidence"
MAP_ATTRIBUTE = "swiss_sss_prepass_map_{}"      # + layer key: the Scatter Map at the samples


BAKE_SEED = 0
# The incidence bake (Oblique Light) takes a sixteenth of the irradiance bake's samples (at least
# one): its value only sets the mean incident cosine, taken from B and T averaged over each sample's
# mesh neighbourhood (INCIDENCE_SMOOTHING one-ring means), which the gather then averages over the
# profile (docs/accuracy.md §8). An object whose samples refine its evaluated mesh has that mesh
# baked instead (``item.incidence_temp``, a sixteenth of the vertices after two refinements), at a
# quarter of the irradiance bake's samples (INCIDENCE_COARSE_SAMPLES_DIVISOR), and its T carried to
# the samples (prepass_math.prolong): the incident light's cosine changes over the mesh's own scale,
# and a Cycles bake's cost is its vertices' corners (the demo head: 0.8 -> 0.13 s).
INCIDENCE_SAMPLES_DIVISOR = 16
INCIDENCE_COARSE_SAMPLES_DIVISOR = 4
INCIDENCE_SMOOTHING = 1


def incidence_samples(samples, coarse=False):
    """The incidence bake's Cycles samples for an irradiance bake of ``samples`` (``coarse``: of
    the unrefined evaluated mesh)."""
    return max(1, int(samples) // (INCIDENCE_COARSE_SAMPLES_DIVISOR if coarse else INCIDENCE_SAMPLES_DIVISOR))


def incidence_smoothing(item):
    """The smoothing of B and T before their cosine (``prepass_math.incidence_cosine``): the
    sample mesh's one-ring mean, INCIDENCE_SMOOTHING times."""
    edges = item.sample_edges
    return lambda values: pm.smooth_over_mesh(values, edges, INCIDENCE_SMOOTHING)


def _bake_diffuse(context, scene, view_layer, temps, what):
    with context.temp_override(scene=scene, view_layer=view_layer, active_object=temps[0],
                                    object=temps[0], selected_objects=temps, selected_editable_objects=temps):
        result = bpy.ops.object.bake(type='DIFFUSE', pass_filter={'DIRECT', 'INDIRECT'},
                                     target='VERTEX_COLORS', use_selected_to_active=False, use_clear=True)
    if 'FINISHED' not in result:
        raise SwissSSSError("{} did not finish ({})".format(what, result))


def bake_irradiance(context, items, all_items, samples, albedo, restore, light_groups=(), incidence=False):
    """Bake ``items`` (those not read from the cache); ``all_items`` are hidden from rendering.
    Then once per light group in ``light_groups``, into ``item.group_irradiance[group]``; with
    ``incidence``, the bake of the incident radiance without the cosine (``item.incidence``)."""
    scene, view_layer = context.scene, context.view_layer
    for item in items:
        scene.collection.objects.link(item.temp)
        if incidence and item.incidence_temp is not None:     # seen only by its own bake
            item.incidence_temp.hide_render = True
            scene.collection.objects.link(item.incidence_temp)
    swap_materials(scene, all_items, albedo, restore)
    originals = [item.obj for item in all_items]
    hidden = [(obj, obj.hide_render) for obj in originals]
    restore.append(lambda: [setattr(o, "hide_render", h) for o, h in hidden])
    for obj in originals:
        obj.hide_render = True
    selection = [(obj, obj.select_get(view_layer=view_layer)) for obj in view_layer.objects]
    active = view_layer.objects.active
    restore.append(lambda: _restore_selection(selection, active))
    for obj in view_layer.objects:
        if obj.select_get(view_layer=view_layer):
            obj.select_set(False, view_layer=view_layer)
    temps = [item.temp for item in items]
    for obj in temps:
        obj.select_set(True, view_layer=view_layer)
    view_layer.objects.active = temps[0]
    cycles = scene.cycles
    kept = (scene.render.engine, cycles.samples, cycles.seed, cycles.use_animated_seed)
    restore.append(lambda: (setattr(scene.render, "engine", kept[0]), setattr(cycles, "samples", kept[1]),
                            setattr(cycles, "seed", kept[2]), setattr(cycles, "use_animated_seed", kept[3])))
    scene.render.engine = 'CYCLES'
    cycles.samples = samples                 # the prepass's bake samples, not the render's
    # One noise pattern for every frame, whatever the render's seed: an animated seed would
    # re-randomise the bake's noise per frame, and the SSS would flicker (tools/bench_temporal.py).
    cycles.seed = BAKE_SEED
    cycles.use_animated_seed = False
    _bake_diffuse(context, scene, view_layer, temps, "the Cycles bake")
    for item in items:
        item.irradiance = _read(item.temp.data, item.bake_attribute)
    # Per light group: the same bake with only the group's emitters lighting (light_groups.isolated).
    for group in light_groups:
        with isolated(scene, view_layer, group, restore):
            _bake_diffuse(context, scene, view_layer, temps, "the Cycles bake of light group {!r}".format(group))
            for item in items:
                item.group_irradiance[group] = _read(item.temp.data, item.bake_attribute)
            if incidence:                # the group's own incidence: its share is the prepass with its light only
                for item, values in _bake_incidence(context, scene, view_layer, temps, items, samples, restore,
                                                    " of light group {!r}".format(group)).items():
                    item.group_incidence[group] = values
    if incidence:
        for item, values in _bake_incidence(context, scene, view_layer, temps, items, samples, restore).items():
            item.incidence = values
    for layer_key in LAYERS:
        mapped = [(item, part) for item in items for part in item.parts if layer_key in part.maps]
        if mapped:
            _bake_map(context, scene, view_layer, temps, layer_key, items, mapped, restore)


def _read(mesh, name):
    attribute = mesh.color_attributes[name]
    values = np.empty(len(attribute.data) * 4, np.float32)
    attribute.data.foreach_get("color", values)
    return pm.sanitize(values.reshape(-1, 4)[:, :3]).astype(np.float64)


def _bake_incidence(context, scene, view_layer, temps, items, samples, restore, what=""):
    """Oblique Light: the same DIFFUSE bake with every S(wi)SS material a Toon diffuse of size 1 and
    smooth 0 (Cycles evaluates it as a constant over the hemisphere, without the cosine): T =
    ∫ L dω / 2π against the irradiance bake's B = ∫ L cos dω / π, so B / 2T is the mean incident
    cosine (the harmonic mean over the light; exact for one direction), ``prepass_math.incidence_cosine``.
    An item with an ``incidence_temp`` (its unrefined evaluated mesh) has that baked, with its refined
    copy hidden meanwhile (the two are one surface), and the values carried to the samples
    (``prepass_math.prolong``); the others their samples' mesh. Returns {item: (samples, 3) T}."""
    for material in scene_materials(scene):
        tree = material.node_tree
        lambert = tree.nodes.get(LAMBERT_NODE)
        output = compat.material_output_node(tree)
        if lambert is None or output is None:
            continue
        toon = tree.nodes.new("ShaderNodeBsdfToon")
        toon.name = toon.label = TOON_NODE
        toon.component = 'DIFFUSE'
        compat.socket(toon.inputs, "Size").default_value = 1.0
        compat.socket(toon.inputs, "Smooth").default_value = 0.0
        compat.socket(toon.inputs, "Color").default_value = compat.socket(lambert.inputs, "Color").default_value
        tree.links.new(toon.outputs[0], compat.socket(output.inputs, "Surface"))
        restore.append(lambda material=material, node_name=toon.name: _remove_node(material, node_name))
    kept = scene.cycles.samples
    out = {}
    try:
        for coarse in (True, False):
            chosen = [item for item in items if (item.incidence_temp is not None) == coarse]
            if not chosen:
                continue
            targets = [item.incidence_temp if coarse else item.temp for item in chosen]
            for item in items:            # the refined copy or the unrefined one: one surface at a time
                if item.incidence_temp is not None:
                    item.incidence_temp.hide_render = not coarse
                    item.temp.hide_render = coarse
            for obj in temps + [item.incidence_temp for item in items if item.incidence_temp is not None]:
                obj.select_set(obj in targets, view_layer=view_layer)
            view_layer.objects.active = targets[0]
            scene.cycles.samples = incidence_samples(samples, coarse)
            _bake_diffuse(context, scene, view_layer, targets, "the Cycles bake of the incident light" + what +
                          " (Oblique Light)")
            for item, target in zip(chosen, targets):
                values = _read(target.data, item.bake_attribute)
                item.info["incidence_bake"] = "evaluated mesh" if coarse else "samples"
                out[item] = pm.prolong(values, len(item.positions), item.sample_edges) if coarse else values
    finally:
        scene.cycles.samples = kept
        for item in items:
            if item.incidence_temp is not None:
                item.incidence_temp.hide_render, item.temp.hide_render = True, False
        for obj in temps:
            obj.select_set(True, view_layer=view_layer)
        view_layer.objects.active = temps[0]
    _lamberts_back(scene, TOON_NODE)
    return out


def _lamberts_back(scene, node_name):
    """Every S(wi)SS material's temporary ``node_name`` removed and its Lambert stand-in on the
    Surface again (after a bake that put another shader there)."""
    for material in scene_materials(scene):
        _remove_node(material, node_name)
        lambert = material.node_tree.nodes.get(LAMBERT_NODE)
        output = compat.material_output_node(material.node_tree)
        if lambert is not None and output is not None:
            material.node_tree.links.new(lambert.outputs[0], compat.socket(output.inputs, "Surface"))


def _bake_map(context, scene, view_layer, temps, layer_key, items, mapped, restore):
    """The layer's Scatter Map texture at every sample: an Emission bake (1 sample: it is exact) of
    what feeds the map input, each S(wi)SS material's Surface on it meanwhile (black without a map)."""
    name = MAP_ATTRIBUTE.format(layer_key)
    for item in items:
        mesh = item.temp.data
        attribute = mesh.color_attributes.get(name) or mesh.color_attributes.new(name, 'FLOAT_COLOR', 'POINT')
        mesh.color_attributes.active_color = attribute
    sources = {part.material.name: part.maps[layer_key] for _item, part in mapped}
    for material in scene_materials(scene):
        tree = material.node_tree
        output = compat.material_output_node(tree)
        emission = tree.nodes.new("ShaderNodeEmission")
        emission.name = emission.label = EMISSION_NODE
        compat.socket(emission.inputs, "Strength").default_value = 1.0
        colour = compat.socket(emission.inputs, "Color")
        colour.default_value = (0.0, 0.0, 0.0, 1.0)
        source = sources.get(material.name)
        if source is not None:
            tree.links.new(source, colour)
        tree.links.new(emission.outputs[0], compat.socket(output.inputs, "Surface"))
        restore.append(lambda material=material, node_name=emission.name: _remove_node(material, node_name))
    samples = scene.cycles.samples
    scene.cycles.samples = 1
    try:
        with context.temp_override(scene=scene, view_layer=view_layer, active_object=temps[0], object=temps[0],
                                   selected_objects=temps, selected_editable_objects=temps):
            result = bpy.ops.object.bake(type='EMIT', target='VERTEX_COLORS', use_selected_to_active=False,
                                         use_clear=True)
    finally:
        scene.cycles.samples = samples
    if 'FINISHED' not in result:
        raise SwissSSSError("the Cycles bake of the {} Scatter Map did not finish ({})".format(layer_key, result))
    for item, part in mapped:
        part.map_values[layer_key] = _read(item.temp.data, name)
    # the Lambert stand-ins again, for a later map bake's restore order (each undo removes its node)
    _lamberts_back(scene, EMISSION_NODE)


def _remove_node(material, node_name):
    node = material.node_tree.nodes.get(node_name)
    if node is not None:
        material.node_tree.nodes.remove(node)



def _restore_selection(selection, active):
    for obj, selected in selection:
        try:
            obj.select_set(selected)
        except (ReferenceError, RuntimeError):
            pass
    bpy.context.view_layer.objects.active = active


def swap_materials(scene, items, albedo, restore):
    """Every S(wi)SS material of the scene renders as a Lambert of its albedo during the bake
    ('material') or as white ('white')."""
    for material in scene_materials(scene):
        tree = material.node_tree
        output = compat.material_output_node(tree)
        created = output is None
        if created:
            output = tree.nodes.new("ShaderNodeOutputMaterial")
        surface = compat.socket(output.inputs, "Surface")
        previous = [(link.from_node.name, link.from_socket.identifier) for link in surface.links]
        lambert = tree.nodes.new("ShaderNodeBsdfDiffuse")
        lambert.name = lambert.label = LAMBERT_NODE
        settings = read_settings(material)
        colour = (1.0, 1.0, 1.0)
        if albedo == "material":
            part = next((p for i in items for p in i.parts if p.material == material and p.luts), None)
            luts = part.luts if part else None
            if luts is None:
                try:
                    luts = material_luts(material, settings, bake=False)
                except SwissSSSError:
                    luts = None
            if luts is not None:
                colour = pm.bake_albedo(settings, {key: lut.total for key, lut in luts.items()})
        compat.socket(lambert.inputs, "Color").default_value = colour + (1.0,)
        tree.links.new(lambert.outputs[0], surface)
        lambert_name, output_name = lambert.name, output.name

        def undo(material=material, lambert_name=lambert_name, output_name=output_name,
                 previous=previous, created=created):
            tree = material.node_tree
            node = tree.nodes.get(lambert_name)
            if node is not None:
                tree.nodes.remove(node)
            output = tree.nodes.get(output_name)
            if created and output is not None:
                tree.nodes.remove(output)
            elif output is not None:
                for from_name, identifier in previous:
                    if from_name in tree.nodes:
                        tree.links.new(compat.socket(tree.nodes[from_name].outputs, identifier),
                                       compat.socket(output.inputs, "Surface"))
        restore.append(undo)
