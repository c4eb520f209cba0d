"""Profile tables of a material: what is baked and stale, baking them, and reading them back.

``bake_profiles`` computes every needed table (``core.medium.layer_medium`` → ``profiles.bake_lut``)
before it writes any (``lut_images``), so a failure leaves the material as it was; only stale
tables are rebaked. ``material_luts`` gives the prepass the tables as ``profiles.LUT`` objects.
"""
import warnings as python_warnings

import numpy as np

from . import compat, lut_images, material as materials
from ..core import settings as plain_settings, state
from ..core.medium import layer_medium
from ..core._physics import preview_fit, profiles
from ..core.contract import SINGLE_TABLE
from ..core.errors import SwissSSSError


def tables_of(settings, layer_key):
    """The table keys of a layer: its own, and layer 1's single scattering when that is on."""
    return [layer_key] + ([SINGLE_TABLE] if plain_settings.includes_single(settings, layer_key) else [])


def layer_state(material, layer_key, settings=None):
    """state.BAKED / STALE / MISSING / OFF for one layer's table."""
    settings = settings or materials.read_settings(material)
    if not plain_settings.layer_needed(settings, layer_key):
        return state.OFF
    image = lut_images.table_image(material, layer_key)
    if image is None:
        return state.MISSING
    return state.BAKED if image.get("swiss_sss_hash") == state.layer_hash(settings, layer_key) else state.STALE


def bake_profiles(material, force=False):
    """Bake the profile table of every needed layer (and layer 1's single scattering) into packed
    float images on the material; only stale tables are rebaked unless force. Returns
    {table key: 'baked' | 'up to date'}.
    """
    materials.check_editable(material)
    settings = materials.read_settings(material)
    errors = plain_settings.validate(settings)
    if errors:
        raise SwissSSSError("material {!r}: {}".format(material.name, "; ".join(errors)))
    tolerance = settings["lut_tolerance"]
    planned = []
    for layer_key in plain_settings.needed_layers(settings):
        digest = state.layer_hash(settings, layer_key)
        tables = tables_of(settings, layer_key)
        fresh = all(lut_images.is_current(material, t, digest) for t in tables)
        if fresh and not force:
            planned.append((layer_key, tables, digest, None))
            continue
        # Compute everything before writing anything: a failure leaves the material as it was.
        model, sigma_a, sigma_s_prime, eta, near = layer_medium(settings, layer_key)
        try:
            warnings = list(profiles.validity(model, sigma_a, sigma_s_prime, eta))
            with python_warnings.catch_warnings():
                # The same validity messages are stored on the image and shown in the panel.
                python_warnings.simplefilter("ignore", profiles.ValidityWarning)
                # Physical input carries g per channel (σs = σs′/(1 − g)); artist input has g = 0.
                # Single scattering uses it, and the near-source correction's parameters depend on it.
                g = np.array(settings[layer_key]["g"], float) \
                    if settings[layer_key]["input_mode"] == "PHYSICAL" else 0.0
                luts = {layer_key: profiles.bake_lut(model, sigma_a, sigma_s_prime, eta, tolerance=tolerance,
                                                    near_source=near, g=g if near else 0.0)}
                if SINGLE_TABLE in tables:
                    luts[SINGLE_TABLE] = profiles.bake_lut("single", sigma_a, sigma_s_prime, eta,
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
            image = lut_images.write_table(material, table_key, lut, digest,
                                           "single" if table_key == SINGLE_TABLE else model, warnings)
            image["near_source"] = bool(near and table_key == layer_key)
            image["near_source_fit"] = near if near and table_key == layer_key else ""
            if table_key == layer_key:
                fit = preview_fit.fit_lut(lut, settings["ior"],
                                          preview_fit.CYCLES_RW_REFLECTANCE[compat.RANDOM_WALK_TABLE])
                image["mean_distance"] = [float(v) for v in fit.mean_distance]
                image["preview_cdf_error"] = [float(v) for v in fit.cdf_error]
                image["preview_reflectance_error"] = [float(v) for v in fit.reflectance_error]
            result[table_key] = "baked"
    materials.sync(material)
    return result




def material_luts(material, settings=None, bake=True):
    """{table key: profiles.LUT} of a material, read back from its baked table images.

    Stale or missing tables are baked first (bake_profiles) when ``bake``; otherwise they raise
    SwissSSSError. The images hold Rd and the cumulative energy as float32 (core.lut_codec).
    """
    settings = settings or materials.read_settings(material)
    needed = plain_settings.needed_layers(settings)
    stale = [k for k in needed if layer_state(material, k, settings) != state.BAKED]
    if stale:
        if not bake:
            raise SwissSSSError("material {!r}: profile tables {} are not baked; run bake_profiles".format(
                material.name, ", ".join(stale)))
        bake_profiles(material)
    luts = {}
    for key in (t for layer_key in needed for t in tables_of(settings, layer_key)):
        luts[key] = lut_images.read_table(material, key)
        if luts[key] is None:
            raise SwissSSSError("material {!r}: table {} is missing after baking".format(material.name, key))
    return luts
