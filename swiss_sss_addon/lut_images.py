"""The profile tables of a material as packed float images (the layout: ``core.lut_codec``).

One image per table (``core.contract.TABLE_KEYS``), referenced by the material's settings
(``lut_sss1`` ...), packed into the .blend so that a farm needs nothing else. The image carries
the hash of the inputs it was baked from (``core.state.layer_hash``) as ``swiss_sss_hash``.
"""
import hashlib

import bpy
import numpy as np

from ..core import lut_codec
from ..core.contract import datablock_name

LUT_IMAGE_PROPERTY = {"sss1": "lut_sss1", "sss1_single": "lut_sss1_single", "sss2": "lut_sss2", "sss3": "lut_sss3"}
HASH_KEY = "swiss_sss_hash"


def table_image(material, table_key):
    """The material's image of a table, or None."""
    return getattr(material.swiss_sss, LUT_IMAGE_PROPERTY[table_key])


def is_current(material, table_key, digest):
    image = table_image(material, table_key)
    return image is not None and image.get(HASH_KEY) == digest


def lut_image_name(material, table_key):
    return datablock_name("SwissSSS LUT {} {}".format(material.name, table_key))


def write_table(material, table_key, lut, digest, model, warnings):
    """Store a table as the material's packed float image (replaced when its size changed)."""
    pixels, properties = lut_codec.encode(lut)
    rows, n = pixels.shape[:2]
    prop = LUT_IMAGE_PROPERTY[table_key]
    image = getattr(material.swiss_sss, prop)
    if image is not None and tuple(image.size) != (n, rows):
        # Image.scale() does not resize a packed image's buffer: replace the datablock instead.
        setattr(material.swiss_sss, prop, None)
        if image.users == 0:
            bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(lut_image_name(material, table_key), n, rows, alpha=True, float_buffer=True)
        setattr(material.swiss_sss, prop, image)
    image.colorspace_settings.name = 'Non-Color'
    image.pixels.foreach_set(pixels.ravel())
    image.file_format = 'OPEN_EXR'
    image.pack()
    image[HASH_KEY] = digest
    for key, value in properties.items():
        image[key] = value
    image["model"] = model
    image["warnings"] = "\n".join(warnings)
    return image


# Tables read back, by their content: a table read again with the same pixels and properties is the
# same profiles.LUT object, so that what the prepass computed from it (core.prepass_gather.GatherCache:
# keyed by the table objects) serves the next prepass. A few tables per material; cleared when full.
_READ = {}
READ_TABLES_KEPT = 64


def read_table(material, table_key):
    """The profiles.LUT of a table image, or None when the material has none."""
    image = table_image(material, table_key)
    if image is None:
        return None
    width, height = image.size
    pixels = np.empty(width * height * 4, np.float32)
    image.pixels.foreach_get(pixels)
    values = [image.get(name) for name in lut_codec.PROPERTIES]
    properties = repr([v if v is None or isinstance(v, (str, int, float)) else list(v) for v in values])
    key = hashlib.sha1(pixels.tobytes() + "{}|{}|{}|{}".format(width, height, table_key, properties).encode()).hexdigest()
    lut = _READ.get(key)
    if lut is None:
        lut = lut_codec.decode(pixels, width, height, image, default_model=table_key)
        if len(_READ) >= READ_TABLES_KEPT:
            _READ.clear()
        _READ[key] = lut
    return lut
