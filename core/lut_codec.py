"""A profile table (``profiles.LUT``) as the pixels of a float image, and back (no bpy).

The tables travel inside the .blend as packed 32-bit float images (docs/material.md §4), so a
render farm needs nothing but the file. Both halves of that encoding live here, so the layout is
written down once:

    width n (the table's samples), height LUT_ROWS = 2, RGBA float32
    row 0: Rd(r_k) RGB, 1/unit^2                           (alpha 1)
    row 1: cumulative energy ∫_0^{r_k} 2πr Rd dr RGB        (alpha 1)
    r_k = r_max (k/(n-1))^2, k = column                    (profiles.lut: dense near the source)

and the scalars beside it (model, r_max, tolerance, total, energy left out) as image properties.
Non-finite values never reach the image: NaN -> 0, +inf -> the largest float32.
"""
import numpy as np

from ._physics import profiles

LUT_ROWS = 2
FLOAT32_MAX = float(np.finfo(np.float32).max)
LAYOUT = "row 0: Rd(r_k) RGB, 1/unit^2; row 1: energy within r_k RGB; r_k = r_max (k/(n-1))^2, k = column"


def _finite(values):
    return np.clip(np.nan_to_num(np.asarray(values, np.float64), nan=0.0, posinf=FLOAT32_MAX), 0.0, FLOAT32_MAX)


def encode(lut):
    """(pixels (LUT_ROWS, n, 4) float32, properties {name: value}) of a table."""
    n = len(lut.r)
    pixels = np.ones((LUT_ROWS, n, 4), np.float32)
    pixels[0, :, :3] = _finite(lut.values)
    pixels[1, :, :3] = _finite(lut.cumulative)
    properties = {"swiss_sss_layout": LAYOUT, "r_max": float(lut.r_max), "tolerance": float(lut.tolerance),
                  "model": lut.model, "total": [float(v) for v in lut.total],
                  "energy_left_out": [float(v) for v in lut.energy_left_out]}
    return pixels, properties


PROPERTIES = ("model", "r_max", "total", "energy_left_out", "tolerance")     # what decode reads besides the pixels


def decode(pixels, width, height, properties, default_model=""):
    """The profiles.LUT of an image's flat RGBA pixels (width × height × 4) and its properties."""
    if height != LUT_ROWS or width < 2:
        raise ValueError("a profile table image is n × {} pixels (got {} × {})".format(LUT_ROWS, width, height))
    rows = np.asarray(pixels, np.float32).reshape(height, width, 4).astype(np.float64)
    return profiles.LUT(properties.get("model", default_model), float(properties["r_max"]), rows[0, :, :3],
                        rows[1, :, :3], np.array(properties["total"], float),
                        np.array(properties["energy_left_out"], float), float(properties["tolerance"]),
                        np.zeros(3), {})
