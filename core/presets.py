"""Artist presets and measured-material presets as plain data (no bpy).

A preset is a nested dict in the shape of ``material.swiss_sss`` (see ``core.settings.DEFAULTS``);
keys it leaves out keep their defaults. Lengths in a preset are in millimetres
(``LENGTH_UNIT``): ``radius_scale`` in mm and ``sigma_a`` / ``sigma_s_prime`` in 1/mm. The API
converts them to scene units when it applies a preset, so a preset looks the same whatever the
scene's unit scale.

Artist radii are mean free paths 1/σt′ (the ``profiles.invert`` convention) and colours are total
diffuse reflectances; values are chosen to look right, with the measured data of Jensen et al.
2001 (PHYSICS.md §7) as the guide for scale.
"""
from ._physics import profiles
from .contract import LAYERS

LENGTH_UNIT = "mm"
MILLIMETRE_IN_METRES = 1e-3

_WHITE = (1.0, 1.0, 1.0)


def _layer(color, radius_mm, weight=1.0, model="AUTO", **extra):
    """One artist layer; radius_mm is the RGB mean free path in mm (stored as RGB × scale)."""
    scale = max(radius_mm)
    layer = {"enabled": True, "model": model, "input_mode": "ARTIST", "scatter_color": tuple(color),
             "scatter_radius": tuple(r / scale for r in radius_mm), "radius_scale": scale, "weight": weight}
    layer.update(extra)
    return layer


def _specular(weight, glossiness, ior, color=_WHITE):
    return {"color": tuple(color), "weight": weight, "glossiness": glossiness, "ior": ior}


_OFF = {"enabled": False}

ARTIST = {
    "skin": {
        "label": "Skin", "description": "Three-layer skin: shallow, mid and deep back-scatter layers",
        "settings": {
            "ior": 1.4,
            "sss1": _layer((0.85, 0.62, 0.50), (0.50, 0.25, 0.12), 0.5, back_weight=0.0, single_weight=0.1),
            "sss2": _layer((0.80, 0.40, 0.25), (1.5, 0.6, 0.3), 0.35),
            "sss3": _layer((0.70, 0.15, 0.05), (4.0, 1.2, 0.6), 0.15),
            "diffuse_weight": 0.0,
            "specular1": _specular(0.8, 0.55, 1.4), "specular2": _specular(0.3, 0.85, 1.4)}},
    "marble": {
        "label": "Marble", "description": "White marble, one layer, polished",
        "settings": {"ior": 1.5, "sss1": _layer((0.87, 0.83, 0.80), (0.46, 0.38, 0.33), 1.0),
                     "sss2": _OFF, "sss3": _OFF, "diffuse_weight": 0.0,
                     "specular1": _specular(1.0, 0.9, 1.5), "specular2": _specular(0.0, 0.5, 1.5)}},
    "milk": {
        "label": "Milk", "description": "Whole milk",
        "settings": {"ior": 1.3, "sss1": _layer((0.91, 0.88, 0.76), (0.39, 0.31, 0.26), 1.0),
                     "sss2": _OFF, "sss3": _OFF, "diffuse_weight": 0.0,
                     "specular1": _specular(0.5, 0.7, 1.3), "specular2": _specular(0.0, 0.5, 1.3)}},
    "ketchup": {
        "label": "Ketchup", "description": "Deep red, strongly absorbing in green and blue",
        "settings": {"ior": 1.3, "sss1": _layer((0.16, 0.01, 0.005), (4.1, 1.0, 0.67), 1.0),
                     "sss2": _OFF, "sss3": _OFF, "diffuse_weight": 0.0,
                     "specular1": _specular(1.0, 0.8, 1.35), "specular2": _specular(0.0, 0.5, 1.35)}},
    "apple": {
        "label": "Apple", "description": "Apple flesh with a waxy skin highlight",
        "settings": {"ior": 1.3, "sss1": _layer((0.85, 0.84, 0.53), (0.44, 0.42, 0.50), 1.0),
                     "sss2": _OFF, "sss3": _OFF, "diffuse_weight": 0.0,
                     "specular1": _specular(0.7, 0.65, 1.4), "specular2": _specular(0.2, 0.85, 1.4)}},
    "jade": {
        "label": "Jade", "description": "Translucent green stone, long scattering, polished",
        "settings": {"ior": 1.66, "sss1": _layer((0.35, 0.75, 0.45), (3.0, 5.0, 3.0), 0.8),
                     "sss2": _OFF, "sss3": _layer((0.20, 0.60, 0.30), (8.0, 12.0, 8.0), 0.2),
                     "diffuse_weight": 0.0,
                     "specular1": _specular(1.0, 0.92, 1.66), "specular2": _specular(0.0, 0.5, 1.66)}},
    "wax": {
        "label": "Wax", "description": "Candle wax: warm, soft and waxy",
        "settings": {"ior": 1.45, "sss1": _layer((0.90, 0.75, 0.45), (2.0, 1.5, 0.8), 0.7),
                     "sss2": _layer((0.85, 0.60, 0.30), (5.0, 3.5, 2.0), 0.3), "sss3": _OFF,
                     "diffuse_weight": 0.0,
                     "specular1": _specular(0.5, 0.6, 1.45), "specular2": _specular(0.0, 0.5, 1.45)}},
}


def measured_presets(measured):
    """Presets from measured coefficients, e.g. ``profiles.presets.MEASURED`` (Jensen et al. 2001).

    measured: {name: {"sigma_s_prime": rgb, "sigma_a": rgb, "eta": float, "unit": "mm", "source": str}}.
    Each becomes one physical-input layer with g = 0 (the data are reduced coefficients).
    """
    presets = {}
    for name, data in sorted(measured.items()):
        if data.get("unit", LENGTH_UNIT) != LENGTH_UNIT:
            raise ValueError("measured preset {!r}: unit {!r} is not {!r}".format(name, data.get("unit"), LENGTH_UNIT))
        eta = float(data["eta"])
        presets["measured_" + name] = {
            "label": name.capitalize() + " (measured)",
            "description": "{}: σa, σs′ per mm, η = {}".format(data.get("source", "measured"), eta),
            "settings": {
                "ior": eta,
                "sss1": {"enabled": True, "model": "AUTO", "input_mode": "PHYSICAL",
                         "sigma_a": tuple(data["sigma_a"]), "sigma_s_prime": tuple(data["sigma_s_prime"]),
                         "g": (0.0, 0.0, 0.0), "weight": 1.0, "back_weight": 0.0, "single_weight": 0.0},
                "sss2": _OFF, "sss3": _OFF, "diffuse_weight": 0.0,
                "specular1": _specular(0.5, 0.75, eta), "specular2": _specular(0.0, 0.5, eta)}}
    return presets


def all_presets(measured=None):
    """Artist presets, then measured ones when a measured table is given; {key: preset}."""
    presets = dict(ARTIST)
    if measured:
        presets.update(measured_presets(measured))
    return presets


def catalogue():
    """{key: preset} of every preset: artist looks first, then the measured materials of
    profiles.presets.MEASURED (Jensen et al. 2001, measured)."""
    return all_presets(profiles.presets.MEASURED)


def scale_lengths(settings, metres_per_unit):
    """A copy of a preset's settings with mm lengths converted to scene units.

    metres_per_unit: the length of one scene unit in metres (``scene.unit_settings.scale_length``).
    """
    mm_in_units = MILLIMETRE_IN_METRES / metres_per_unit
    out = {}
    for key, value in settings.items():
        if key in LAYERS:
            layer = dict(value)
            if "radius_scale" in layer:
                layer["radius_scale"] = layer["radius_scale"] * mm_in_units
            for coefficient in ("sigma_a", "sigma_s_prime"):
                if coefficient in layer:
                    layer[coefficient] = tuple(c / mm_in_units for c in layer[coefficient])
            out[key] = layer
        else:
            out[key] = value
    return out
