"""Settings as plain data: defaults, limits, validation, and what they switch on (no bpy).

``material.swiss_sss`` is read into and written from this nested-dict form by
``swiss_sss_addon.material``; everything is validated here *before* any Blender data is touched, so
a rejected edit changes nothing. The questions every layer asks of a settings dict are answered
here once: which components are present (``components``), which layers need tables
(``layer_needed``) and a layer's mean free path (``layer_mfp``); a layer's medium (coefficients
from the artist's colour and radius) is ``core.medium.layer_medium``. Light to import: the
material properties use it when Blender starts.
"""
import copy
import math

import numpy as np

from .contract import COMPONENT_WEIGHT_SETTING, LAYERS, SEE_THROUGH, SPECULARS, SSS_COMPONENTS

MODELS = ("AUTO", "DIPOLE", "BETTER_DIPOLE", "QD")
INPUT_MODES = ("ARTIST", "PHYSICAL")
ILLUMINATION_SOURCES = ("AUTO", "MANUAL")

IOR_RANGE = (1.0, 2.5)           # PHYSICS.md §8a: the Fresnel-moment fits break down beyond ~2.5
SPECULAR_IOR_RANGE = (1.0, 5.0)
G_LIMIT = 0.99                   # |g| < 1: g = ±1 is a delta phase function (σs = σs′/(1 − g) diverges)
# Lengths and coefficients beyond this are not a medium but a clamped infinity: Blender stores an
# ``inf`` typed into a property as the largest float32, 3.4e38, which then renders black SSS.
MAX_LENGTH = 1e15                # scene units: a layer's mean free path (Scatter Radius × Radius Scale)
MAX_COEFFICIENT = 1e15           # 1/scene unit: σa, σs′
# Blender stores these settings as float32: a value at a documented bound comes back up to half a
# float32 step beyond it (1e-6 is stored as 9.99999997e-7). Bounds are checked with that slack, so
# a material never fails its own check after a round trip through its properties.
FLOAT32_SLACK = 2.0 ** -23

_LAYER_DEFAULTS = {
    "enabled": True, "model": "AUTO", "input_mode": "ARTIST",
    "scatter_color": (0.8, 0.8, 0.8), "scatter_radius": (1.0, 1.0, 1.0), "radius_scale": 0.001,
    "weight": 1.0, "back_weight": 0.0, "single_weight": 0.0, "pre_scatter": 0.5,
    "sigma_a": (1.0, 1.0, 1.0), "sigma_s_prime": (100.0, 100.0, 100.0), "g": (0.0, 0.0, 0.0),
}

DEFAULTS = {
    "enabled": True, "ior": 1.3, "illumination_source": "AUTO", "illumination_density": 4.0,
    "live_preview": False, "lut_tolerance": 1e-3, "auto_tolerance": 0.10, "near_source": True,
    "thin_parts": True, "slab_shapes": True, "thin_auto": True, "oblique_light": True, "see_through": True,
    "sss1": dict(_LAYER_DEFAULTS),
    "sss2": dict(_LAYER_DEFAULTS, enabled=False),
    "sss3": dict(_LAYER_DEFAULTS, enabled=False),
    "diffuse_color": (0.8, 0.8, 0.8), "diffuse_weight": 0.0,
    "specular1": {"color": (1.0, 1.0, 1.0), "weight": 0.5, "glossiness": 0.7, "ior": 1.4},
    "specular2": {"color": (1.0, 1.0, 1.0), "weight": 0.0, "glossiness": 0.9, "ior": 1.4},
}


def merged(base, changes):
    """Deep copy of ``base`` with ``changes`` (a nested dict) applied; unknown keys raise ValueError."""
    out = copy.deepcopy(base)
    for key, value in changes.items():
        if key not in out:
            raise ValueError("unknown setting {!r}".format(key))
        if isinstance(out[key], dict):
            if not isinstance(value, dict):
                raise ValueError("setting {!r} must be a dict of its fields".format(key))
            out[key] = merged(out[key], value)
        else:
            out[key] = value
    return out


def as_stored(settings):
    """A copy of a settings dict with every float as Blender stores it (float32), so that what is
    validated is what the material will hold (a tiny radius that float32 rounds to 0 is refused
    before it is written, not at the next bake). Booleans, strings and ints stay as they are."""
    out = {}
    for key, value in settings.items():
        if isinstance(value, dict):
            out[key] = as_stored(value)
        elif isinstance(value, float):
            out[key] = float(np.float32(value)) if math.isfinite(value) else value
        elif isinstance(value, tuple) and all(isinstance(v, float) for v in value):
            out[key] = tuple(float(np.float32(v)) if math.isfinite(v) else v for v in value)
        else:
            out[key] = value
    return out


def _finite_triple(value):
    try:
        triple = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        return None
    return triple if len(triple) == 3 and all(math.isfinite(v) for v in triple) else None


def _within(number, low, high):
    """low <= number <= high, with the float32 slack of FLOAT32_SLACK at each bound."""
    return low - abs(low) * FLOAT32_SLACK <= number <= high + abs(high) * FLOAT32_SLACK


def _check_number(errors, name, value, low, high):
    if isinstance(value, bool):
        errors.append("{} must be a number, not {!r}".format(name, value))
        return
    try:
        number = float(value)
    except (TypeError, ValueError):
        errors.append("{} must be a number (got {!r})".format(name, value))
        return
    if not (math.isfinite(number) and _within(number, low, high)):
        errors.append("{} must be within [{}, {}] (got {})".format(name, low, high, value))


def _check_color(errors, name, value):
    triple = _finite_triple(value)
    if triple is None:
        errors.append("{} must be three finite numbers (got {!r})".format(name, value))
    elif not all(0.0 <= v <= 1.0 for v in triple):
        errors.append("{} must be within [0, 1] in every channel (got {})".format(name, triple))


def _check_choice(errors, name, value, choices):
    if value not in choices:
        errors.append("{} must be one of {} (got {!r})".format(name, ", ".join(choices), value))


def validate(settings):
    """Every problem with a full settings dict, as clear messages; [] when it is valid."""
    errors = []
    _check_number(errors, "ior", settings["ior"], *IOR_RANGE)
    _check_choice(errors, "illumination_source", settings["illumination_source"], ILLUMINATION_SOURCES)
    _check_number(errors, "illumination_density", settings["illumination_density"], 1e-6, 1e6)
    _check_number(errors, "lut_tolerance", settings["lut_tolerance"], 1e-6, 0.1)
    _check_number(errors, "auto_tolerance", settings["auto_tolerance"], 1e-3, 1.0)
    if not isinstance(settings["near_source"], bool):
        errors.append("near_source must be True or False (got {!r})".format(settings["near_source"]))
    for flag in ("thin_parts", "slab_shapes", "thin_auto", "oblique_light", "see_through"):
        if not isinstance(settings[flag], bool):
            errors.append("{} must be True or False (got {!r})".format(flag, settings[flag]))
    for key in LAYERS:
        layer = settings[key]
        _check_choice(errors, key + ".model", layer["model"], MODELS)
        _check_choice(errors, key + ".input_mode", layer["input_mode"], INPUT_MODES)
        for weight in ("weight", "back_weight", "single_weight", "pre_scatter"):
            _check_number(errors, "{}.{}".format(key, weight), layer[weight], 0.0, 1.0)
        if not layer["enabled"]:
            continue
        if layer["input_mode"] == "ARTIST":
            _check_color(errors, key + ".scatter_color", layer["scatter_color"])
            radius = _finite_triple(layer["scatter_radius"])
            if radius is None or not all(r > 0.0 for r in radius):
                errors.append("{}.scatter_radius must be > 0 in every channel (got {!r})".format(key, layer["scatter_radius"]))
            scale = layer["radius_scale"]
            if isinstance(scale, bool) or not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0.0):
                errors.append("{}.radius_scale must be a length > 0 (got {!r})".format(key, scale))
            elif radius is not None and max(radius) * scale > MAX_LENGTH:
                errors.append("{}: the mean free path scatter_radius × radius_scale must be at most {:g} scene units "
                              "(got {:g}; an infinite value typed into the panel is stored as 3.4e38)".format(
                                  key, MAX_LENGTH, max(radius) * scale))
        else:
            sigma_a = _finite_triple(layer["sigma_a"])
            sigma_s_prime = _finite_triple(layer["sigma_s_prime"])
            g = _finite_triple(layer["g"])
            if sigma_a is None or min(sigma_a) < 0.0:
                errors.append("{}.sigma_a must be >= 0 in every channel (got {!r})".format(key, layer["sigma_a"]))
            if sigma_s_prime is None or min(sigma_s_prime) < 0.0:
                errors.append("{}.sigma_s_prime must be >= 0 in every channel (got {!r})".format(key, layer["sigma_s_prime"]))
            elif sigma_a is not None and not all(a + s > 0.0 for a, s in zip(sigma_a, sigma_s_prime)):
                errors.append("{}: sigma_a + sigma_s_prime must be > 0 in every channel".format(key))
            for name, values in (("sigma_a", sigma_a), ("sigma_s_prime", sigma_s_prime)):
                if values is not None and max(values) > MAX_COEFFICIENT:
                    errors.append("{}.{} must be at most {:g} per scene unit (got {:g}; an infinite value typed "
                                  "into the panel is stored as 3.4e38)".format(key, name, MAX_COEFFICIENT, max(values)))
            if g is None or not all(_within(v, -G_LIMIT, G_LIMIT) for v in g):
                errors.append("{}.g must be within [-{}, {}] (got {!r})".format(key, G_LIMIT, G_LIMIT, layer["g"]))
    _check_color(errors, "diffuse_color", settings["diffuse_color"])
    _check_number(errors, "diffuse_weight", settings["diffuse_weight"], 0.0, 1.0)
    for key in SPECULARS:
        specular = settings[key]
        _check_color(errors, key + ".color", specular["color"])
        _check_number(errors, key + ".weight", specular["weight"], 0.0, 1.0)
        _check_number(errors, key + ".glossiness", specular["glossiness"], 0.0, 1.0)
        _check_number(errors, key + ".ior", specular["ior"], *SPECULAR_IOR_RANGE)
    return errors


# -- what a settings dict switches on ------------------------------------------------------------

PROFILE_MODEL = {"AUTO": "auto", "DIPOLE": "dipole", "BETTER_DIPOLE": "better_dipole", "QD": "qd"}


def model_key(model):
    """profiles model name of a settings model; ``AUTO`` stays "auto" (chosen at bake time)."""
    return PROFILE_MODEL[model]


def includes_single(settings, layer_key):
    """Layer 1's single scattering is split off into a table of its own when its weight is > 0."""
    return layer_key == "sss1" and settings["sss1"]["single_weight"] > 0


def near_source_allowed(settings, layer_key):
    """The kappa correction pairs with single scattering (as in photon beam diffusion, Habel et al.
    2013): only the basic layer with single scattering and QD (or Auto, which may choose it) uses
    it, when switched on."""
    return (bool(settings.get("near_source", False)) and includes_single(settings, layer_key)
            and model_key(settings[layer_key]["model"]) in ("qd", "auto"))


def component_weight(settings, component):
    """The settings weight of an SSS component (e.g. sss1_back -> settings["sss1"]["back_weight"])."""
    layer, field = COMPONENT_WEIGHT_SETTING[component]
    return settings[layer][field]


def components(settings):
    """The present components of a settings dict, in contract order: an SSS component of an
    enabled layer with a non-zero weight, diffuse and each specular with a non-zero weight. What
    the node group is built with and what the prepass computes."""
    present = [c for c in SSS_COMPONENTS
               if settings[COMPONENT_WEIGHT_SETTING[c][0]]["enabled"] and component_weight(settings, c) > 0]
    if settings["diffuse_weight"] > 0:
        present.append("diffuse")
    present.extend(key for key in SPECULARS if settings[key]["weight"] > 0)
    return tuple(present)


def group_structure(settings):
    """What the material's node group is built with: its components, then SEE_THROUGH where
    See-Through is on and an SSS layer is present (it attenuates the layers' medium)."""
    present = components(settings)
    if settings["see_through"] and any(c in SSS_COMPONENTS for c in present):
        present += (SEE_THROUGH,)
    return present


def layer_needed(settings, layer_key):
    """A layer needs tables when it is enabled with any non-zero weight."""
    return any(COMPONENT_WEIGHT_SETTING[c][0] == layer_key for c in components(settings) if c in SSS_COMPONENTS)


def needed_layers(settings):
    return [key for key in LAYERS if layer_needed(settings, key)]


def layer_mfp(layer):
    """A layer's mean free path 1/σt′ per RGB channel (3,), scene units: Scatter Radius × Radius
    Scale for artist input (the profiles.invert convention), 1/(σa + σs′) for physical input."""
    if layer["input_mode"] == "ARTIST":
        return np.array(layer["scatter_radius"], float) * float(layer["radius_scale"])
    sigma_t_prime = np.array(layer["sigma_a"], float) + np.array(layer["sigma_s_prime"], float)
    with np.errstate(divide="ignore"):
        return np.where(sigma_t_prime > 0, 1.0 / np.where(sigma_t_prime > 0, sigma_t_prime, 1.0), np.inf)


def smallest_mean_free_path(settings):
    """The smallest finite mean free path over the channels of every needed layer (None if none)."""
    values = [v for key in needed_layers(settings) for v in layer_mfp(settings[key]) if v > 0 and math.isfinite(v)]
    return min(values) if values else None
