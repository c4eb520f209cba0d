"""A minimal OpenEXR codec in numpy alone: one part, scanlines, no compression, 32-bit float channels,
string and int header attributes. It is the prepass cache's file format (core.exr.write_cache,
read_cache), so caches are written and read in every Blender build: a distribution's Blender links
its own OpenEXR library, and the OpenEXR Python wheel inside it cannot write ("Cannot initialize
output part "0". Unable to set long name support flag", Debian's 4.3.2, BLENDER_NOTES P11). The
files are standard OpenEXR: the OpenEXR library reads them, and this reader reads the library's
uncompressed single-part scanline files.

    write(path, {"swiss_sss_hash": "ab12", "swiss_sss_vertices": 10}, {"sss1_front.R": (H, W) float32, ...})
    attributes, channels = read(path)        # ExrError for anything else (compressed, tiled, truncated)

Layout (OpenEXR file layout document): magic 20000630, version 2 (+ the long-names flag when a
name exceeds 31 bytes), the header (name, type, size, value per attribute; a 0 byte ends it), one
64-bit offset per scanline, then per scanline its y, its byte count and each channel's row, the
channels in name order.
"""
import os
import struct

import numpy as np

from .errors import ExrError

MAGIC = 20000630
VERSION = 2
LONG_NAMES = 0x400
UNSUPPORTED = {0x200: "tiled", 0x800: "deep", 0x1000: "multi-part"}
FLOAT = 2                         # the channel list's pixel type of a 32-bit float channel
NO_COMPRESSION = 0


def _attribute(name, kind, value):
    return name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(value)) + value


def write(path, attributes, channels):
    """Write ``channels`` {name: (H, W)} (all one size, stored as float32) with ``attributes``
    {name: str or int} under a temporary name, then rename it to ``path``."""
    names = sorted(channels)
    if not names:
        raise ExrError("{}: no channels to write".format(path))
    arrays = [np.ascontiguousarray(channels[n], dtype="<f4") for n in names]
    height, width = arrays[0].shape
    if any(a.shape != (height, width) for a in arrays):
        raise ExrError("{}: channels of different sizes".format(path))
    chlist = b"".join(n.encode() + b"\0" + struct.pack("<iB3xii", FLOAT, 0, 1, 1) for n in names) + b"\0"
    window = struct.pack("<iiii", 0, 0, width - 1, height - 1)
    header = [_attribute("channels", "chlist", chlist),
              _attribute("compression", "compression", bytes([NO_COMPRESSION])),
              _attribute("dataWindow", "box2i", window), _attribute("displayWindow", "box2i", window),
              _attribute("lineOrder", "lineOrder", b"\0"), _attribute("pixelAspectRatio", "float", struct.pack("<f", 1)),
              _attribute("screenWindowCenter", "v2f", struct.pack("<ff", 0, 0)),
              _attribute("screenWindowWidth", "float", struct.pack("<f", 1))]
    for key, value in sorted(attributes.items()):
        if isinstance(value, bool) or not isinstance(value, (str, int)):
            raise ExrError("{}: attribute {} must be a string or an int".format(path, key))
        header.append(_attribute(key, "string", value.encode()) if isinstance(value, str)
                      else _attribute(key, "int", struct.pack("<i", value)))
    long_names = any(len(n.encode()) > 31 for n in list(attributes) + names)
    head = struct.pack("<ii", MAGIC, VERSION | (LONG_NAMES if long_names else 0)) + b"".join(header) + b"\0"
    row_bytes = 4 * width * len(names)
    first = len(head) + 8 * height
    offsets = struct.pack("<{}Q".format(height), *(first + y * (8 + row_bytes) for y in range(height)))
    rows = np.stack(arrays, axis=1)                                     # (H, channels, W)
    temporary = path + ".partial.exr"
    try:
        with open(temporary, "wb") as handle:
            handle.write(head + offsets)
            for y in range(height):
                handle.write(struct.pack("<ii", y, row_bytes) + rows[y].tobytes())
        os.replace(temporary, path)
    except OSError:
        if os.path.exists(temporary):
            os.remove(temporary)
        raise


def _cstring(data, at, path):
    end = data.find(b"\0", at)
    if end < 0:
        raise ExrError("{}: truncated header".format(path))
    return data[at:end].decode("utf-8", "replace"), end + 1


def read(path):
    """({attribute: str or int}, {channel: (H, W) float32}) of an uncompressed single-part scanline
    EXR of float channels; ExrError naming the file and the fault for any other file."""
    try:
        return _read(path)
    except ExrError:
        raise
    except (struct.error, ValueError, IndexError, OverflowError, MemoryError) as error:   # bytes that lie
        raise ExrError("{}: corrupt EXR ({}: {})".format(path, type(error).__name__, error))


def _read(path):
    try:
        with open(path, "rb") as handle:
            data = handle.read()
    except OSError as error:
        raise ExrError("{}: cannot be read ({})".format(path, error.strerror or error))
    if len(data) < 8 or struct.unpack_from("<i", data)[0] != MAGIC:
        raise ExrError("{}: not an OpenEXR file".format(path))
    flags = struct.unpack_from("<i", data, 4)[0]
    for bit, kind in UNSUPPORTED.items():
        if flags & bit:
            raise ExrError("{}: a {} EXR, not a S(wi)SS cache".format(path, kind))
    at, raw = 8, {}
    while True:
        name, at = _cstring(data, at, path)
        if not name:
            break
        kind, at = _cstring(data, at, path)
        if at + 4 > len(data):
            raise ExrError("{}: truncated header".format(path))
        size = struct.unpack_from("<i", data, at)[0]
        if size < 0 or at + 4 + size > len(data):
            raise ExrError("{}: truncated header".format(path))
        raw[name] = (kind, data[at + 4:at + 4 + size])
        at += 4 + size
    if raw.get("compression", ("", b"\1"))[1] != bytes([NO_COMPRESSION]):
        raise ExrError("{}: compressed, not a S(wi)SS cache".format(path))
    if "channels" not in raw or "dataWindow" not in raw:
        raise ExrError("{}: no channel list or data window".format(path))
    names, chlist, c = [], raw["channels"][1], 0
    while c < len(chlist) and chlist[c:c + 1] != b"\0":
        name, c = _cstring(chlist, c, path)
        if c + 16 > len(chlist) or struct.unpack_from("<i", chlist, c)[0] != FLOAT:
            raise ExrError("{}: channel {} is not 32-bit float".format(path, name))
        names.append(name)
        c += 16
    x0, y0, x1, y1 = struct.unpack("<iiii", raw["dataWindow"][1])
    width, height = x1 - x0 + 1, y1 - y0 + 1
    if width < 1 or height < 1 or not names:
        raise ExrError("{}: empty image".format(path))
    row_bytes = 4 * width * len(names)
    if at + 8 * height > len(data) or height * (8 + row_bytes) > len(data):
        raise ExrError("{}: truncated (offset table)".format(path))
    offsets = struct.unpack_from("<{}Q".format(height), data, at)
    rows = np.empty((height, len(names), width), "<f4")
    for index, offset in enumerate(offsets):
        if offset + 8 + row_bytes > len(data):
            raise ExrError("{}: truncated (scanline {} of {})".format(path, index, height))
        y, size = struct.unpack_from("<ii", data, offset)
        if size != row_bytes or not y0 <= y <= y1:
            raise ExrError("{}: corrupt scanline {}".format(path, index))
        rows[y - y0] = np.frombuffer(data, "<f4", width * len(names), offset + 8).reshape(len(names), width)
    attributes = {}
    for key, (kind, value) in raw.items():
        if kind == "string":
            attributes[key] = value.decode("utf-8", "replace")
        elif kind == "int" and len(value) == 4:
            attributes[key] = struct.unpack("<i", value)[0]
    return attributes, {name: rows[:, i, :].astype(np.float32) for i, name in enumerate(names)}
