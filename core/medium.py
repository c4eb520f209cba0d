"""A layer's medium: its absorption and reduced scattering coefficients, from settings (no bpy).

The one place where a settings dict meets the physics (``profiles``): the profile tables are
baked from ``layer_medium``, the prepass and the tests read coefficients from it.
"""
import numpy as np

from ._physics import profiles
from .errors import SwissSSSError
from .settings import includes_single, layer_mfp, model_key, near_source_allowed, needed_layers


def layer_medium(settings, layer_key):
    """(model, sigma_a (3,), sigma_s_prime (3,), eta, near_source) of a layer, 1/scene unit.

    Artist input (colour = total diffuse reflectance, radius = mean free path) is inverted to
    coefficients with the layer's own model (profiles.invert), so the model reproduces the artist's
    colour. ``AUTO`` asks profiles.choose_model for the cheapest model within ``auto_tolerance``;
    with artist input the colour is first inverted with QD (the most accurate model) to find the
    medium, then again with the chosen model. The near-source correction is used only where
    near_source_allowed says so (basic layer with single scattering, QD or Auto); ``near_source`` is
    then the fit it uses (profiles/near_source_fit.py): "shape" for artist input (the inversion sets
    the total), "total" for physical input (the coefficients do); False where it is not used.
    """
    layer = settings[layer_key]
    model = model_key(layer["model"])
    eta = settings["ior"]
    single = includes_single(settings, layer_key)
    allowed = near_source_allowed(settings, layer_key)
    fit = "shape" if layer["input_mode"] == "ARTIST" else "total"
    near = fit if allowed and model == "qd" else False

    def inverted(with_model, with_near):
        try:
            return profiles.invert(with_model, np.array(layer["scatter_color"], float), layer_mfp(layer), eta,
                                   include_single=single, near_source=with_near)
        except ValueError as error:
            raise SwissSSSError("{}: albedo inversion failed: {}".format(layer_key, error))

    if layer["input_mode"] == "ARTIST":
        sigma_a, sigma_s_prime = inverted("qd" if model == "auto" else model, near)
    else:
        sigma_a, sigma_s_prime = np.array(layer["sigma_a"], float), np.array(layer["sigma_s_prime"], float)
    if model == "auto":
        model, near, _ = profiles.choose_model(sigma_a, sigma_s_prime, eta, tolerance=settings["auto_tolerance"])
        near = fit if near and allowed else False
        if layer["input_mode"] == "ARTIST" and (model != "qd" or near):
            sigma_a, sigma_s_prime = inverted(model, near)
    return model, np.asarray(sigma_a, float), np.asarray(sigma_s_prime, float), eta, near


def densest_extinction(settings):
    """(3,) the extinction coefficient sigma_t = sigma_a + sigma_s per RGB channel, 1/scene unit, of
    a part's light along a straight path: what See-Through attenuates the light crossing a thin part
    with (Beer-Lambert, no scattering: the light the diffusion tables leave out) and what a thin
    part's light leaving it is attenuated with on its way out (its exit shape, core.prepass_math.thin_exit).

    The densest of the needed layers per channel: a part is see-through (or thin) only where every
    medium the material is modelled with lets the light through. sigma_s = sigma_s' / (1 - g) (physical input's
    anisotropy; artist input is inverted at g = 0, where sigma_s = sigma_s')."""
    sigma_t = np.zeros(3)
    for layer_key in needed_layers(settings):
        _model, sigma_a, sigma_s_prime = layer_medium(settings, layer_key)[:3]
        layer = settings[layer_key]
        g = np.array(layer["g"], float) if layer["input_mode"] == "PHYSICAL" else np.zeros(3)
        sigma_t = np.maximum(sigma_t, sigma_a + sigma_s_prime / (1.0 - g))
    return sigma_t
