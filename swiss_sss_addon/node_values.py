"""The values of a material's S(wi)SS group inputs: weights, colours, the live-preview fit.

``node_values`` maps a settings dict (and the material's baked tables, for the preview) to
{group input name: value}; ``set_inputs`` writes them to a group node. The live preview is Cycles'
Random Walk fitted per layer to the baked profile (``profiles.preview_fit``); before a table is
baked it falls back to the artist colour (calibrated) and the layer's mean free path.
"""
import numpy as np

from . import compat, lut_images, nodes
from ..core import medium, settings as plain_settings, state
from ..core.errors import SwissSSSError
from ..core._physics import oblique, preview_fit, profiles


def _random_walk_fit(total, mean_distance, ior):
    return preview_fit.fit_moments(np.asarray(total, float), np.asarray(mean_distance, float), ior,
                                   preview_fit.CYCLES_RW_REFLECTANCE[compat.RANDOM_WALK_TABLE])


def _fallback_preview(settings, layer_key):
    """Preview before a table is baked: the artist colour (calibrated) with the mean free path as is."""
    layer = settings[layer_key]
    table = preview_fit.CYCLES_RW_REFLECTANCE[compat.RANDOM_WALK_TABLE]
    mfp = plain_settings.layer_mfp(layer)
    if layer["input_mode"] == "ARTIST":
        total = np.array(layer["scatter_color"])
    else:
        sigma_a, sigma_s_prime = np.array(layer["sigma_a"]), np.array(layer["sigma_s_prime"])
        mfp = np.minimum(mfp, 1e12)      # a channel with σt′ = 0 (validation refuses it) stays finite
        total = sigma_s_prime / np.maximum(sigma_a + sigma_s_prime, 1e-12)
        try:
            model = plain_settings.model_key(layer["model"])
            total = np.asarray(profiles.rd_total("qd" if model == "auto" else model, sigma_a,
                                                 sigma_s_prime, settings["ior"]), float)
        except ValueError:  # outside what the model accepts: the single-scattering albedo stands in
            pass
    return preview_fit.calibrated_albedo(np.clip(total, 0.0, 1.0), settings["ior"], table), mfp


def preview_parameters(material, settings, layer_key):
    """(albedo (3,), mean free path (3,), source) of a layer's live preview; source 'fit' or 'fallback'.

    'fit': from the baked table's total reflectance and mean scatter distance (profiles.preview_fit),
    calibrated for this Blender's Random Walk; 'fallback': before the table is baked.
    """
    image = lut_images.table_image(material, layer_key)
    if image is not None and image.get("swiss_sss_hash") == state.layer_hash(settings, layer_key) \
            and "mean_distance" in image:
        albedo, mfp, _ = _random_walk_fit(image["total"], image["mean_distance"], settings["ior"])
        return albedo, np.maximum(mfp, 1e-6 * float(image["r_max"])), "fit"
    albedo, mfp = _fallback_preview(settings, layer_key)
    return albedo, mfp, "fallback"


def map_reference(material, settings, layer_key):
    """The colour the layer's profile gives a flat, uniformly lit region: its baked table's total
    reflectance (what the prepass divides a Scatter Map by), before the bake the artist colour (or
    the physical medium's total). A Scatter Map of this colour changes nothing."""
    image = lut_images.table_image(material, layer_key)
    if image is not None and image.get("swiss_sss_hash") == state.layer_hash(settings, layer_key) and "total" in image:
        return tuple(float(v) for v in np.clip(np.asarray(image["total"], float)[:3], 0.0, 1.0))
    layer = settings[layer_key]
    if layer["input_mode"] == "ARTIST":
        return tuple(float(v) for v in layer["scatter_color"])
    sigma_a, sigma_s_prime = np.array(layer["sigma_a"]), np.array(layer["sigma_s_prime"])
    return tuple(float(v) for v in np.clip(sigma_s_prime / np.maximum(sigma_a + sigma_s_prime, 1e-12), 0.0, 1.0))


def set_inputs(node, values):
    """Write {input name: value} to a group node's inputs (inputs it lacks are skipped; an RGB value
    fills an RGBA socket with alpha 1)."""
    sockets = {s.name: s for s in node.inputs}
    for name, value in values.items():
        socket = sockets.get(name)
        if socket is None:
            continue
        if isinstance(value, (tuple, list, np.ndarray)):
            value = tuple(float(v) for v in value)
            if len(socket.default_value) == 4 and len(value) == 3:
                value = value + (1.0,)
        socket.default_value = value


def exit_coefficients(settings):
    """(EXIT_DEGREE + 1, 3): single scattering's exit shape as sum_k c_k mu^k (profiles.oblique.
    exit_polynomial at the single-scattering table's g — physical input's, artist input 0 — and the
    IOR) with Oblique Light on; off, 1 (the Lambertian exit the tables assume)."""
    if settings["oblique_light"]:
        layer = settings["sss1"]
        g = layer["g"] if layer["input_mode"] == "PHYSICAL" else (0.0, 0.0, 0.0)
        return oblique.exit_polynomial(g, settings["ior"])
    coefficients = np.zeros((nodes.EXIT_DEGREE + 1, 3))
    coefficients[0] = 1.0
    return coefficients


def layer_exit_coefficients(settings, layer_key):
    """(EXIT_DEGREE + 1, 3): the layer's multiple scattering's exit shape as sum_k c_k mu^k
    (profiles.oblique.exit_polynomial at the reduced albedo of its medium, core.medium.layer_medium,
    and the IOR) with Oblique Light on; off, 1. Kept per layer setup (the inversion and the fit
    once, not per redraw)."""
    coefficients = np.zeros((nodes.EXIT_DEGREE + 1, 3))
    coefficients[0] = 1.0
    if not settings["oblique_light"]:
        return coefficients
    key = state.layer_hash(settings, layer_key)     # the layer's table inputs (the IOR among them)
    if key not in _LAYER_EXITS:
        try:
            _model, sigma_a, sigma_s_prime = medium.layer_medium(settings, layer_key)[:3]
        except SwissSSSError:
            return coefficients             # the bake reports the failed inversion
        total = np.asarray(sigma_a, float) + np.asarray(sigma_s_prime, float)
        alpha = np.where(total > 0, np.asarray(sigma_s_prime, float) / np.where(total > 0, total, 1.0), 0.0)
        if len(_LAYER_EXITS) > 256:
            _LAYER_EXITS.clear()
        _LAYER_EXITS[key] = oblique.exit_polynomial(0.0, float(settings["ior"]), alpha_prime=alpha)
    return _LAYER_EXITS[key].copy()


_LAYER_EXITS = {}   # {layer hash: the layer's exit coefficients}


def exit_values(settings):
    """{"SSS1 Single Exit k" and "<layer> Exit k": (3,)}: ``exit_coefficients`` and each needed
    layer's ``layer_exit_coefficients`` as the group's inputs."""
    values = {nodes.EXIT_INPUT.format(k): tuple(float(v) for v in row)
              for k, row in enumerate(exit_coefficients(settings))}
    for layer_key, label in nodes.LAYER_LABEL.items():
        if plain_settings.layer_needed(settings, layer_key):
            values.update({nodes.LAYER_EXIT_INPUT.format(label, k): tuple(float(v) for v in row)
                           for k, row in enumerate(layer_exit_coefficients(settings, layer_key))})
    return values


def node_values(material, settings):
    """{group input name: value} that the material's group node gets (also used by tests)."""
    values = {"Live Preview": 1.0 if settings["live_preview"] else 0.0, "IOR": settings["ior"]}
    values.update({nodes.COMPONENT_WEIGHT[c]: plain_settings.component_weight(settings, c)
                   for c in nodes.COMPONENT_WEIGHT})
    components = plain_settings.components(settings)
    for layer_key in nodes.preview_layers(components):
        albedo, mfp, _ = preview_parameters(material, settings, layer_key)
        label = nodes.LAYER_LABEL[layer_key]
        values[label + " Preview Color"] = tuple(np.clip(albedo, 0.0, 1.0))
        values[label + " Preview Radius"] = tuple(np.maximum(mfp, 0.0) * compat.RANDOM_WALK_RADIUS_PER_MFP)
    for layer_key, label in nodes.LAYER_LABEL.items():
        if plain_settings.layer_needed(settings, layer_key):
            reference = map_reference(material, settings, layer_key)
            values[label + " Map Reference"] = reference
            values[label + " Scatter Map"] = reference        # unlinked: the ratio is 1
            values[label + " Pre-Scatter"] = settings[layer_key]["pre_scatter"]
    values.update(exit_values(settings))
    values["Diffuse Color"] = settings["diffuse_color"]
    values["Diffuse Weight"] = settings["diffuse_weight"]
    for key, label in (("specular1", "Specular 1"), ("specular2", "Specular 2")):
        specular = settings[key]
        values.update({label + " Color": specular["color"], label + " Weight": specular["weight"],
                       label + " Glossiness": specular["glossiness"], label + " IOR": specular["ior"]})
    return values
