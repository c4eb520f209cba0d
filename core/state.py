"""What is baked and what is stale: hashes of the inputs that determine each layer's profile table.

A layer's table depends on its model, its medium (artist colour + radius, or coefficients), the
material IOR, the table tolerance and whether single scattering is split off (layer 1). The hash
of exactly those inputs is stored on the table's image when it is baked; a layer is stale when the
current hash differs. Weights, tints and speculars never make a table stale (they only change node
values). No bpy here: the functions take the settings dict of ``core.settings``.
"""
import hashlib
import json

from .contract import LAYERS, SSS_COMPONENTS
from .settings import components, includes_single, layer_mfp, layer_needed, model_key, near_source_allowed

LUT_FORMAT_VERSION = 2
# The near-source correction's definition: 1 = pbrt-v3's kappa on every channel; 2 = its scale and
# weight measured per channel (profiles/near_source_fit.py). Tables baked with another are stale.
NEAR_SOURCE_VERSION = 2
# Physical input's "total" fit: 3 = with its radial residual (near_source_fit.RESIDUAL); tables of
# physical layers baked before it are stale, artist layers' (the "shape" fit) are not.
NEAR_SOURCE_TOTAL_VERSION = 3
# Thin Parts' slab ratios: 2 = the multipole with Grosjean's diffusion coefficient (profiles/slab.py);
# results made with the classical one are stale.
THIN_PARTS_VERSION = 2
# Oblique Light's incident cosine: 3 = a refined object's incidence bake made on its unrefined
# evaluated mesh at a quarter of the samples, carried to the samples (swiss_sss_addon/prepass_bake.py);
# 2 = on the samples at a sixteenth, B and T averaged over the sample mesh's one-ring first; 1 = a
# quarter, not averaged. Results made with the earlier ones are stale.
OBLIQUE_LIGHT_VERSION = 3
# The gather itself (core.prepass_gather): 2 = the energy cap's kernel sums at their own error bound
# (ENERGY_ERROR_BOUND); 1 = at the gathers' bound. Every prepass made before is stale.
GATHER_VERSION = 2

BAKED, STALE, MISSING, OFF = "BAKED", "STALE", "MISSING", "OFF"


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
        inputs["mfp"] = _rounded(layer_mfp(layer))
    else:
        inputs["sigma_a"] = _rounded(layer["sigma_a"])
        inputs["sigma_s_prime"] = _rounded(layer["sigma_s_prime"])
        inputs["g"] = _rounded(layer["g"])
    if inputs["model"] == "auto":
        inputs["auto_tolerance"] = _rounded([settings["auto_tolerance"]])[0]
    if near_source_allowed(settings, layer_key):
        inputs["near_source"] = NEAR_SOURCE_VERSION if layer["input_mode"] == "ARTIST" else NEAR_SOURCE_TOTAL_VERSION
    return inputs


def layer_hash(settings, layer_key):
    text = json.dumps(layer_inputs(settings, layer_key), sort_keys=True)
    return hashlib.sha1(text.encode("utf-8")).hexdigest()


def prepass_hash(settings):
    """Hash of every needed layer's table inputs and of the SSS components the prepass computes: a
    prepass made with other tables, or without a component now switched on (a weight raised from
    0), or with another Pre-Scatter share, is stale. Weights that stay non-zero do not change it."""
    parts = [layer_hash(settings, key) for key in LAYERS if layer_needed(settings, key)]
    parts.append("gather {}".format(GATHER_VERSION))
    parts.append(" ".join(c for c in components(settings) if c in SSS_COMPONENTS))
    # How much of a layer's scatter-colour map acts before the gather (docs/material.md): it changes
    # what is gathered where a map is linked.
    parts.append(" ".join("{:.6g}".format(settings[key]["pre_scatter"]) for key in LAYERS if layer_needed(settings, key)))
    # Thin Parts (light through the part, core.prepass_gather) is another gather: results made
    # without it (off, or before the setting existed) are stale where it is on.
    if settings.get("thin_parts"):
        parts.append("thin_parts {}".format(THIN_PARTS_VERSION))
        parts.append("part_attributes")       # the thin exit's values (core.contract.PART_ATTRIBUTES)
        # Slab Shapes (the thin samples' light handed out with the slab's own radial shapes)
        if settings.get("slab_shapes"):
            parts.append("slab_shapes")
        # Auto (per object, the cheapest option within the tolerance: profiles.auto.choose_thin_option)
        if settings.get("thin_auto"):
            parts.append("thin_auto {:.6g}".format(settings["auto_tolerance"]))
    # Oblique Light (each sample's light raised for its incidence, profiles.oblique): another gather.
    if settings.get("oblique_light"):
        parts.append("oblique_light {}".format(OBLIQUE_LIGHT_VERSION))
    # See-Through: the prepass writes each vertex's transmittance (results without it are stale)
    if settings.get("see_through"):
        parts.append("see_through")
    return hashlib.sha1("|".join(parts).encode("utf-8")).hexdigest()


def object_prepass_hash(parts):
    """The prepass hash of an object from its S(wi)SS materials, ``parts`` = [(slot indices,
    settings[, map signature])] in slot order: with one material it is that material's
    ``prepass_hash`` (the same key as an object had before several materials were allowed); with
    several, a hash of each material's hash and the slots it covers (a material moved to another slot
    changes which faces hold what). A material's map signature (the textures feeding its pre-scatter
    Scatter Maps, '' without) joins its hash. Materials with no SSS component switched on are not
    computed and are left out."""
    def digest(settings, signature):
        own = prepass_hash(settings)
        return own if not signature else hashlib.sha1((own + "|maps:" + signature).encode("utf-8")).hexdigest()

    digests = [(list(part[0]), digest(part[1], part[2] if len(part) > 2 else "")) for part in parts
               if any(c in SSS_COMPONENTS for c in components(part[1]))]
    if len(digests) == 1:
        return digests[0][1]
    text = "|".join("{}:{}".format(",".join(str(s) for s in slots), digest) for slots, digest in digests)
    return hashlib.sha1(("materials|" + text).encode("utf-8")).hexdigest()
