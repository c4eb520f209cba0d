"""What is baked and what is stale: hashes of the inputs that determine each layer's profile table.

A layer's table depends on its model, its medium (artist colour + radius, or coefficients), the
material IOR, the table tolerance and whether single scattering is split off (layer 1). The hash
of exactly those inputs is stored on the table's image when it is baked; a layer is stale when the
current hash differs. Weights, tints and speculars never make a table stale (they only change node
values). No bpy here: the functions take the settings dict of ``validation``.
"""
import hashlib
import json

LUT_FORMAT_VERSION = 2

BAKED, STALE, MISSING, OFF = "BAKED", "STALE", "MISSING", "OFF"


def model_key(model):
    """profiles model name of a settings model; ``AUTO`` stays "auto" (chosen at bake time)."""
    return {"AUTO": "auto", "DIPOLE": "dipole", "BETTER_DIPOLE": "better_dipole", "QD": "qd"}[model]


def includes_single(settings, layer_key):
    return layer_key == "sss1" and settings["sss1"]["single_weight"] > 0


def _rounded(values):
    return [float("{:.9g}".format(float(v))) for v in values]


def layer_inputs(settings, layer_key):
    """The plain inputs that determine a layer's profile tables."""
    layer = settings[layer_key]
    inputs = {"format": LUT_FORMAT_VERSION, "model": model_key(layer["model"]),
              "eta": _rounded([settings["ior"]])[0], "tolerance": _rounded([settings["lut_tolerance"]])[0],
              "single": includes_single(settings, layer_key), "mode": layer["input_mode"]}
    if layer["input_mode"] == "ARTIST":
        inputs["albedo"] = _rounded(layer["scatter_color"])
        inputs["mfp"] = _rounded([r * layer["radius_scale"] for r in layer["scatter_radius"]])
    else:
        inputs["sigma_a"] = _rounded(layer["sigma_a"])
        inputs["sigma_s_prime"] = _rounded(layer["sigma_s_prime"])
        inputs["g"] = _rounded(layer["g"])
    if inputs["model"] == "auto":
        inputs["auto_tolerance"] = _rounded([settings["auto_tolerance"]])[0]
    if near_source_allowed(settings, layer_key):
        inputs["near_source"] = True
    return inputs


def near_source_allowed(settings, layer_key):
    """The kappa correction pairs with single scattering (as in photon beam diffusion): only the basic
    layer with single scattering and QD (or Auto, which may choose it) uses it, when switched on."""
    return (bool(settings.get("near_source", False)) and includes_single(settings, layer_key)
            and model_key(settings[layer_key]["model"]) in ("qd", "auto"))


def layer_hash(settings, layer_key):
    text = json.dumps(layer_inputs(settings, layer_key), sort_keys=True)
    return hashlib.sha1(text.encode("utf-8")).hexdigest()


def layer_needed(settings, layer_key):
    """A layer needs tables when it is enabled with any non-zero weight."""
    layer = settings[layer_key]
    return bool(layer["enabled"]) and (layer["weight"] > 0 or
                                       (layer_key == "sss1" and (layer["back_weight"] > 0 or layer["single_weight"] > 0)))


def components(settings):
    """The present components of a settings dict (validation.DEFAULTS shape), in contract order:
    what the node group is built with (nodes.signature) and what the prepass computes."""
    present = []
    sss1, sss2, sss3 = settings["sss1"], settings["sss2"], settings["sss3"]
    if sss1["enabled"]:
        if sss1["weight"] > 0:
            present.append("sss1_front")
        if sss1["back_weight"] > 0:
            present.append("sss1_back")
        if sss1["single_weight"] > 0:
            present.append("sss1_single")
    if sss2["enabled"] and sss2["weight"] > 0:
        present.append("sss2_front")
    if sss3["enabled"] and sss3["weight"] > 0:
        present.append("sss3_back")
    if settings["diffuse_weight"] > 0:
        present.append("diffuse")
    for key in ("specular1", "specular2"):
        if settings[key]["weight"] > 0:
            present.append(key)
    return tuple(present)


SSS_COMPONENTS = ("sss1_front", "sss1_back", "sss1_single", "sss2_front", "sss3_back")


def prepass_hash(settings):
    """Hash of every needed layer's table inputs and of the SSS components the prepass computes: a
    prepass made with other tables, or without a component now switched on (a weight raised from
    0), is stale. Weights that stay non-zero do not change it."""
    parts = [layer_hash(settings, key) for key in ("sss1", "sss2", "sss3") if layer_needed(settings, key)]
    parts.append(" ".join(c for c in components(settings) if c in SSS_COMPONENTS))
    return hashlib.sha1("|".join(parts).encode("utf-8")).hexdigest()
