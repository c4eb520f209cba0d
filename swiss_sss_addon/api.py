"""The Python API of S(wi)SS: plain functions that the operators wrap (DESIGN.md §4).

    from bl_ext.<repo>.swiss_sss.swiss_sss_addon import api
    material = api.setup_material(obj, preset="skin")
    api.configure(material, {"sss1": {"weight": 0.6}})
    api.bake_profiles(material)

Every function validates everything before it touches Blender data and raises ``SwissSSSError``
(a ValueError) with a clear message; then nothing has changed.
"""
import contextlib
import hashlib
import json
import math
import warnings as _python_warnings

import bpy
import numpy as np

from . import compat, nodes, presets, state, validation

LAYER_KEYS = validation.LAYERS
LUT_IMAGE_PROPERTY = {"sss1": "lut_sss1", "sss1_single": "lut_sss1_single", "sss2": "lut_sss2", "sss3": "lut_sss3"}
LUT_ROWS = 2  # row 0: Rd(r_k) RGB in 1/unit²; row 1: cumulative energy ∫_0^{r_k} 2πr Rd dr RGB
FLOAT32_MAX = float(np.finfo(np.float32).max)


class SwissSSSError(ValueError):
    """A request S(wi)SS refuses; the message says why. Nothing was changed."""


_suspended = 0


@contextlib.contextmanager
def _updates_suspended():
    """Batch edits: property update callbacks do nothing until the block ends."""
    global _suspended
    _suspended += 1
    try:
        yield
    finally:
        _suspended -= 1


def _physics():
    """The bpy-free physics package (``profiles``), or a clear error while it is missing."""
    try:
        from .. import profiles
    except ImportError as error:
        raise SwissSSSError("the physics package (profiles/) is not available: {}".format(error))
    missing = [name for name in ("invert", "bake_lut", "validity") if not hasattr(profiles, name)]
    if missing:
        raise SwissSSSError("the physics package (profiles/) lacks {}".format(", ".join(missing)))
    return profiles


def measured_table():
    """profiles.presets.MEASURED when the physics package has it, else {}."""
    try:
        from ..profiles import presets as measured
        return dict(measured.MEASURED)
    except (ImportError, AttributeError):
        return {}


def preset_catalogue():
    """{key: preset} of every preset (artist looks first, then measured materials)."""
    return presets.all_presets(measured_table())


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
    """material.swiss_sss as a plain nested dict (the shape of validation.DEFAULTS)."""
    return _read_group(material.swiss_sss, validation.DEFAULTS)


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
    the panel or Python), validation.DEFAULTS for the ones never set. The bare properties' own
    defaults cannot stand in: one PropertyGroup serves all three layers (and both speculars), so a
    never-touched material would read as three enabled layers and two speculars."""
    return _kept_group(material.swiss_sss, validation.DEFAULTS)


def _check_editable(material):
    if material is None:
        raise SwissSSSError("no material: select an object with a material, or pass one")
    if compat.is_linked_data(material):
        raise SwissSSSError("material {!r} is linked from library {!r} and is read-only; make it local "
                            "or add a library override first".format(material.name, material.library.filepath))


def _checked(material, changes):
    try:
        settings = validation.merged(read_settings(material), changes)
    except ValueError as error:
        raise SwissSSSError("material {!r}: {}".format(material.name, error))
    errors = validation.validate(settings)
    if errors:
        raise SwissSSSError("material {!r}: {}".format(material.name, "; ".join(errors)))
    return settings


def configure(material, changes):
    """Edit settings from a nested dict, e.g. {"sss1": {"weight": 0.5}}; validated first."""
    _check_editable(material)
    settings = _checked(material, changes)
    with _updates_suspended():
        _write_group(material.swiss_sss, settings)
    sync(material)
    return settings


def preset_settings(name, scene=None):
    """Full settings dict of a preset, lengths converted to the scene's units."""
    catalogue = preset_catalogue()
    if name not in catalogue:
        raise SwissSSSError("unknown preset {!r}; choose one of {}".format(name, ", ".join(catalogue)))
    scene = scene or bpy.context.scene
    metres_per_unit = scene.unit_settings.scale_length if scene is not None else 1.0
    scaled = presets.scale_lengths(catalogue[name]["settings"], metres_per_unit or 1.0)
    return validation.merged(validation.DEFAULTS, dict(scaled, enabled=True))


def apply_preset(material, name, scene=None, allow_shared=False):
    """Replace every setting by a preset's (validated first).

    A material without the S(wi)SS group (never set up) is set up with the preset, exactly as
    setup_material(material, ..., allow_shared) does, with its refusals (shared, linked): settings
    alone would switch S(wi)SS on without anything that renders it.
    """
    _check_editable(material)
    settings = preset_settings(name, scene)
    if not group_nodes(material):
        setup_material(material, settings=settings, allow_shared=allow_shared)
        return read_settings(material)
    return configure(material, settings)


# -- setup ------------------------------------------------------------------------------------

def objects_using(material):
    return [ob for ob in bpy.data.objects
            if any(slot.material == material for slot in getattr(ob, "material_slots", ()))]


def group_nodes(material):
    """The material's S(wi)SS group nodes (ours are marked; a user's copy of the group counts too)."""
    tree = material.node_tree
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
            raise SwissSSSError("object {!r} is linked from a library and is read-only".format(obj.name))
    if material is not None:
        _check_editable(material)
        users = objects_using(material)
        if len(users) > 1 and not allow_shared:
            raise SwissSSSError("material {!r} is used by {} objects ({}); converting it changes all of them. "
                                "Make it single-user, or pass allow_shared=True".format(
                                    material.name, len(users), ", ".join(o.name for o in users[:5])))
    base = preset_settings(preset, context.scene) if preset else validation.merged(
        validation.DEFAULTS, {"enabled": True})
    try:
        wanted = validation.merged(base, settings or {})
    except ValueError as error:
        raise SwissSSSError(str(error))
    errors = validation.validate(wanted)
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
    with _updates_suspended():
        _write_group(material.swiss_sss, wanted)
    _ensure_group_node(material, nodes.signature(wanted))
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


# -- live node values ----------------------------------------------------------------------------

def _random_walk_fit(total, mean_distance, ior):
    from ..profiles import preview_fit
    return preview_fit.fit_moments(np.asarray(total, float), np.asarray(mean_distance, float), ior,
                                   preview_fit.CYCLES_RW_REFLECTANCE[compat.RANDOM_WALK_TABLE])


def _fallback_preview(settings, layer_key):
    """Preview before a table is baked: the artist colour (calibrated) with the mean free path as is."""
    from ..profiles import preview_fit
    layer = settings[layer_key]
    table = preview_fit.CYCLES_RW_REFLECTANCE[compat.RANDOM_WALK_TABLE]
    if layer["input_mode"] == "ARTIST":
        total = np.array(layer["scatter_color"])
        mfp = np.array(layer["scatter_radius"]) * layer["radius_scale"]
    else:
        sigma_a, sigma_s_prime = np.array(layer["sigma_a"]), np.array(layer["sigma_s_prime"])
        sigma_t_prime = np.maximum(sigma_a + sigma_s_prime, 1e-12)
        total = sigma_s_prime / sigma_t_prime
        try:
            model = state.model_key(layer["model"])
            total = np.asarray(_physics().rd_total("qd" if model == "auto" else model, sigma_a,
                                                   sigma_s_prime, settings["ior"]), float)
        except (SwissSSSError, ValueError, AttributeError):
            pass
        mfp = 1.0 / sigma_t_prime
    return preview_fit.calibrated_albedo(np.clip(total, 0.0, 1.0), settings["ior"], table), mfp


def preview_parameters(material, settings, layer_key):
    """(albedo (3,), mean free path (3,), source) of a layer's live preview; source 'fit' or 'fallback'.

    'fit': from the baked table's total reflectance and mean scatter distance (profiles.preview_fit),
    calibrated for this Blender's Random Walk; 'fallback': before the table is baked.
    """
    image = getattr(material.swiss_sss, LUT_IMAGE_PROPERTY[layer_key])
    if image is not None and image.get("swiss_sss_hash") == state.layer_hash(settings, layer_key) \
            and "mean_distance" in image:
        albedo, mfp, _ = _random_walk_fit(image["total"], image["mean_distance"], settings["ior"])
        return albedo, np.maximum(mfp, 1e-6 * float(image["r_max"])), "fit"
    albedo, mfp = _fallback_preview(settings, layer_key)
    return albedo, mfp, "fallback"


def _set_input(node, name, value):
    socket = next((s for s in node.inputs if s.name == name), None)
    if socket is None:
        return
    if isinstance(value, (tuple, list, np.ndarray)):
        value = tuple(float(v) for v in value)
        if len(socket.default_value) == 4 and len(value) == 3:
            value = value + (1.0,)
    socket.default_value = value


def node_values(material, settings=None):
    """{group input name: value} that the material's group node gets (also used by tests)."""
    settings = settings or read_settings(material)
    values = {"Live Preview": 1.0 if settings["live_preview"] else 0.0, "IOR": settings["ior"]}
    sss1 = settings["sss1"]
    values.update({"SSS1 Weight": sss1["weight"], "SSS1 Back Weight": sss1["back_weight"],
                   "SSS1 Single Weight": sss1["single_weight"], "SSS2 Weight": settings["sss2"]["weight"],
                   "SSS3 Weight": settings["sss3"]["weight"]})
    components = nodes.signature(settings)
    for layer_key in nodes.preview_layers(components):
        albedo, mfp, _ = preview_parameters(material, settings, layer_key)
        label = nodes.LAYER_LABEL[layer_key]
        values[label + " Preview Color"] = tuple(np.clip(albedo, 0.0, 1.0))
        values[label + " Preview Radius"] = tuple(np.maximum(mfp, 0.0) * compat.RANDOM_WALK_RADIUS_PER_MFP)
    values["Diffuse Color"] = settings["diffuse_color"]
    values["Diffuse Weight"] = settings["diffuse_weight"]
    for key, label in (("specular1", "Specular 1"), ("specular2", "Specular 2")):
        specular = settings[key]
        values.update({label + " Color": specular["color"], label + " Weight": specular["weight"],
                       label + " Glossiness": specular["glossiness"], label + " IOR": specular["ior"]})
    return values


def sync(material):
    """Bring the material's group (structure) and group-node values up to date with its settings."""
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
    components = nodes.signature(settings)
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
    values = node_values(material, settings)
    for node in group_nodes(material):
        for name, value in values.items():
            _set_input(node, name, value)


def settings_changed(material):
    """Property update callback: live node values (staleness follows from the hashes)."""
    if _suspended or material is None:
        return
    sync(material)


# -- profile tables ------------------------------------------------------------------------------

def layer_profile(settings, layer_key, physics=None):
    """(model, sigma_a (3,), sigma_s_prime (3,), eta, near_source) of a layer, 1/scene unit.

    ``AUTO`` asks profiles.choose_model for the cheapest choice within ``auto_tolerance``; with
    artist input the colour is first inverted with QD (the most accurate model) to find the medium,
    then again with the chosen model so that the chosen model reproduces the artist's colour.
    The near-source correction is used only where state.near_source_allowed says so (basic layer
    with single scattering, QD or Auto).
    """
    physics = physics or _physics()
    layer = settings[layer_key]
    model = state.model_key(layer["model"])
    eta = settings["ior"]
    single = state.includes_single(settings, layer_key)
    allowed = state.near_source_allowed(settings, layer_key)
    near = allowed and model == "qd"

    def inverted(with_model, with_near):
        mfp = np.array(layer["scatter_radius"], float) * layer["radius_scale"]
        try:
            return physics.invert(with_model, np.array(layer["scatter_color"], float), mfp, eta,
                                  include_single=single, near_source=with_near)
        except ValueError as error:
            raise SwissSSSError("{}: albedo inversion failed: {}".format(layer_key, error))

    if layer["input_mode"] == "ARTIST":
        sigma_a, sigma_s_prime = inverted("qd" if model == "auto" else model, near)
    else:
        sigma_a, sigma_s_prime = np.array(layer["sigma_a"], float), np.array(layer["sigma_s_prime"], float)
    if model == "auto":
        model, near, _ = physics.choose_model(sigma_a, sigma_s_prime, eta, tolerance=settings["auto_tolerance"])
        near = near and allowed
        if layer["input_mode"] == "ARTIST" and (model != "qd" or near):
            sigma_a, sigma_s_prime = inverted(model, near)
    return model, np.asarray(sigma_a, float), np.asarray(sigma_s_prime, float), eta, near


def layer_coefficients(settings, layer_key, physics=None):
    """(model, sigma_a (3,), sigma_s_prime (3,), eta) of a layer (see layer_profile)."""
    return layer_profile(settings, layer_key, physics)[:4]


def layer_state(material, layer_key, settings=None):
    """state.BAKED / STALE / MISSING / OFF for one layer's table."""
    settings = settings or read_settings(material)
    if not state.layer_needed(settings, layer_key):
        return state.OFF
    image = getattr(material.swiss_sss, LUT_IMAGE_PROPERTY[layer_key])
    if image is None:
        return state.MISSING
    return state.BAKED if image.get("swiss_sss_hash") == state.layer_hash(settings, layer_key) else state.STALE


def lut_image_name(material, table_key):
    return "SwissSSS LUT {} {}".format(material.name, table_key)


def _write_lut_image(material, table_key, lut, digest, model, tolerance, warnings):
    n = len(lut.r)
    prop = LUT_IMAGE_PROPERTY[table_key]
    image = getattr(material.swiss_sss, prop)
    if image is not None and tuple(image.size) != (n, LUT_ROWS):
        # Image.scale() does not resize a packed image's buffer: replace the datablock instead.
        setattr(material.swiss_sss, prop, None)
        if image.users == 0:
            bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(lut_image_name(material, table_key), n, LUT_ROWS, alpha=True, float_buffer=True)
        setattr(material.swiss_sss, prop, image)
    image.colorspace_settings.name = 'Non-Color'
    pixels = np.ones((LUT_ROWS, n, 4), np.float32)
    pixels[0, :, :3] = np.clip(np.nan_to_num(lut.values, nan=0.0, posinf=FLOAT32_MAX), 0.0, FLOAT32_MAX)
    pixels[1, :, :3] = np.clip(np.nan_to_num(lut.cumulative, nan=0.0, posinf=FLOAT32_MAX), 0.0, FLOAT32_MAX)
    image.pixels.foreach_set(pixels.ravel())
    image.file_format = 'OPEN_EXR'
    image.pack()
    image["swiss_sss_hash"] = digest
    image["swiss_sss_layout"] = ("row 0: Rd(r_k) RGB, 1/unit^2; row 1: energy within r_k RGB; "
                                 "r_k = r_max (k/(n-1))^2, k = column")
    image["r_max"] = float(lut.r_max)
    image["tolerance"] = float(tolerance)
    image["model"] = model
    image["total"] = [float(v) for v in lut.total]
    image["energy_left_out"] = [float(v) for v in lut.energy_left_out]
    image["warnings"] = "\n".join(warnings)
    return image


def bake_profiles(material, force=False):
    """Bake the profile table of every needed layer (and layer 1's single scattering) into packed
    float images on the material; only stale tables are rebaked unless force. Returns
    {table key: 'baked' | 'up to date'}.
    """
    from ..profiles import preview_fit
    _check_editable(material)
    settings = read_settings(material)
    errors = validation.validate(settings)
    if errors:
        raise SwissSSSError("material {!r}: {}".format(material.name, "; ".join(errors)))
    physics = _physics()
    tolerance = settings["lut_tolerance"]
    planned = []
    for layer_key in LAYER_KEYS:
        if not state.layer_needed(settings, layer_key):
            continue
        digest = state.layer_hash(settings, layer_key)
        tables = [layer_key] + (["sss1_single"] if state.includes_single(settings, layer_key) else [])
        fresh = all(getattr(material.swiss_sss, LUT_IMAGE_PROPERTY[t]) is not None and
                    getattr(material.swiss_sss, LUT_IMAGE_PROPERTY[t]).get("swiss_sss_hash") == digest for t in tables)
        if fresh and not force:
            planned.append((layer_key, tables, digest, None))
            continue
        # Compute everything before writing anything: a failure leaves the material as it was.
        model, sigma_a, sigma_s_prime, eta, near = layer_profile(settings, layer_key, physics)
        try:
            warnings = list(physics.validity(model, sigma_a, sigma_s_prime, eta))
            with _python_warnings.catch_warnings():
                # The same validity messages are stored on the image and shown in the panel.
                _python_warnings.simplefilter("ignore", getattr(physics, "ValidityWarning", Warning))
                luts = {layer_key: physics.bake_lut(model, sigma_a, sigma_s_prime, eta, tolerance=tolerance,
                                                    near_source=near)}
                if "sss1_single" in tables:
                    # Physical input carries g per channel (σs = σs′/(1 − g)); artist input has g = 0.
                    g = np.array(settings[layer_key]["g"], float) \
                        if settings[layer_key]["input_mode"] == "PHYSICAL" else 0.0
                    luts["sss1_single"] = physics.bake_lut("single", sigma_a, sigma_s_prime, eta,
                                                           tolerance=tolerance, g=g)
        except ValueError as error:
            raise SwissSSSError("{}: {}".format(layer_key, error))
        planned.append((layer_key, tables, digest, (model, near, warnings, luts)))
    result = {}
    for layer_key, tables, digest, baked in planned:
        if baked is None:
            result.update({t: "up to date" for t in tables})
            continue
        model, near, warnings, luts = baked
        for table_key, lut in luts.items():
            image = _write_lut_image(material, table_key, lut, digest,
                                     "single" if table_key.endswith("single") else model, tolerance, warnings)
            image["near_source"] = bool(near and table_key == layer_key)
            if table_key == layer_key:
                fit = preview_fit.fit_lut(lut, settings["ior"],
                                          preview_fit.CYCLES_RW_REFLECTANCE[compat.RANDOM_WALK_TABLE])
                image["mean_distance"] = [float(v) for v in fit.mean_distance]
                image["preview_cdf_error"] = [float(v) for v in fit.cdf_error]
                image["preview_reflectance_error"] = [float(v) for v in fit.reflectance_error]
            result[table_key] = "baked"
    sync(material)
    return result


# -- state for the panel ---------------------------------------------------------------------------

SCENE_PROPERTY = "swiss_sss_prepass_scene"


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
                        if m.name != "S(wi)SS Prepass"]]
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
    ``state.prepass_hash(settings)`` on the object as ``swiss_sss_prepass_hash`` (tables and
    components) and ``scene_fingerprint`` as ``swiss_sss_prepass_scene`` (frame, camera, lights,
    placement). With ``scene`` None the context's scene is used.
    """
    settings = settings or read_settings(material)
    digest = state.prepass_hash(settings)
    scene = scene if scene is not None else getattr(bpy.context, "scene", None)
    found = False
    for ob in objects_using(material):
        data = getattr(ob, "data", None)
        attributes = getattr(data, "attributes", None)
        if attributes is None or not any(name in attributes for name in nodes.SSS_COMPONENTS):
            continue
        found = True
        if ob.get("swiss_sss_prepass_hash") != digest:
            return "STALE", "{}: made with other profile tables or components".format(ob.name)
        if scene is not None and ob.get(SCENE_PROPERTY) is not None and \
                ob.get(SCENE_PROPERTY) != scene_fingerprint(scene, ob):
            return "STALE", "{}: the frame, camera, lights or the object changed since".format(ob.name)
    return ("DONE" if found else "NONE"), ""


def prepass_state(material, settings=None, scene=None):
    """'NONE', 'DONE' or 'STALE': see prepass_details."""
    return prepass_details(material, settings, scene)[0]


def warnings_for(material, scene):
    """Short messages for the panel: missing camera, models outside their validity."""
    messages = []
    if scene is not None and scene.camera is None:
        messages.append("No active camera: front/back classification needs one")
    settings = read_settings(material)
    for layer_key in LAYER_KEYS:
        image = getattr(material.swiss_sss, LUT_IMAGE_PROPERTY[layer_key])
        if state.layer_needed(settings, layer_key) and image is not None and image.get("warnings"):
            messages.extend("{}: {}".format(layer_key, w) for w in image["warnings"].split("\n") if w)
    errors = validation.validate(settings)
    messages.extend(errors)
    return messages


def roughness_of(glossiness):
    """The documented glossiness → roughness mapping (nodes.glossiness_to_roughness)."""
    if not (0.0 <= glossiness <= 1.0) or math.isnan(glossiness):
        raise SwissSSSError("glossiness must be within [0, 1] (got {})".format(glossiness))
    return nodes.glossiness_to_roughness(glossiness)
