"""OpenEXR for S(wi)SS without Blender (numpy + OpenEXR 3.x): multilayer renders and prepass caches.

Blender writes its passes in two styles (BLENDER_NOTES §2, P3):

* 4.x: one part, short pass names: ``ViewLayer.DiffDir.R``, ``ViewLayer.Emit.G``, ...
* 5.x: one part per pass (multi-part), long names: ``ViewLayer.Diffuse Direct.R``, ``ViewLayer.Emission.G``.

``read_passes`` reads every part and returns the passes of one view layer under the 4.x short
names (AOVs keep their names), so callers see one vocabulary. Errors (missing, unreadable,
truncated or corrupt files, no view layer) raise ``ExrError`` with a message naming the file.
"""
import os

import numpy as np

from . import exr_plain
from .contract import SPECULAR_VIEW_LAYER_SUFFIX
from .errors import ExrError

# Cycles light passes by their 4.x short names -> 5.x long names.
PASS_LONG_NAMES = {
    "Combined": "Combined", "DiffDir": "Diffuse Direct", "DiffInd": "Diffuse Indirect",
    "DiffCol": "Diffuse Color", "GlossDir": "Glossy Direct", "GlossInd": "Glossy Indirect",
    "GlossCol": "Glossy Color", "Emit": "Emission", "Env": "Environment",
    "TransDir": "Transmission Direct", "TransInd": "Transmission Indirect", "TransCol": "Transmission Color",
    "VolumeDir": "Volume Direct", "VolumeInd": "Volume Indirect", "AO": "Ambient Occlusion",
    "Shadow": "Shadow", "Depth": "Depth", "Normal": "Normal", "Vector": "Vector",
}
SHORT_NAMES = {long: short for short, long in PASS_LONG_NAMES.items()}
CHANNEL_ORDER = ("R", "G", "B", "A", "X", "Y", "Z", "W", "V")


def _openexr():
    try:
        import OpenEXR
    except ImportError as error:
        raise ExrError("the OpenEXR Python module (3.x) is needed: pip install OpenEXR ({})".format(error))
    return OpenEXR


def read_channels(path):
    """{full channel name: (H, W) float32} over every part of an EXR file."""
    if not os.path.isfile(path):
        raise ExrError("{}: no such file".format(path))
    OpenEXR = _openexr()
    try:
        # The headers first: OpenEXR 3.x's reader silently drops parts whose pixels it cannot read
        # (a truncated multi-part file comes back with fewer parts, measured), so compare.
        with OpenEXR.File(path, header_only=True) as exr:
            expected = [sorted(getattr(c, "name", c) for c in part.header.get("channels", ())) for part in exr.parts]
        with OpenEXR.File(path, separate_channels=True) as exr:
            channels = {}
            found = []
            for part in exr.parts:
                found.append(sorted(part.channels))
                for name, channel in part.channels.items():
                    if channel.pixels is None:
                        raise ExrError("{}: channel {} has no pixel data: truncated or corrupt".format(path, name))
                    channels[name] = np.array(channel.pixels, dtype=np.float32)
    except ExrError:
        raise
    except Exception as error:  # OpenEXR raises RuntimeError / ValueError / others on bad data
        raise ExrError("{}: not a readable OpenEXR file ({}: {})".format(
            path, type(error).__name__, str(error).strip() or "no detail"))
    if found != expected:
        lost = sorted(set(n for names in expected for n in names) - set(channels))
        raise ExrError("{}: truncated or corrupt: {} of {} parts and {} channels could not be read{}".format(
            path, len(expected) - len(found), len(expected), len(lost),
            " ({}{})".format(", ".join(lost[:4]), ", ..." if len(lost) > 4 else "") if lost else ""))
    if not channels:
        raise ExrError("{}: the EXR has no channels".format(path))
    shapes = {c.shape for c in channels.values()}
    if len(shapes) != 1 or len(next(iter(shapes))) != 2:
        raise ExrError("{}: channels of different sizes {}".format(path, sorted(shapes)))
    return channels


def verify(path, required=()):
    """Raise ExrError (naming the file and the fault) unless ``path`` is a complete, readable EXR
    (every part's header, pixels and channels, read_channels) with channels of every layer or pass
    named in ``required`` ("Combined": any ``*.Combined.*`` channel; "Image": ``Image.*``).
    What batch resume checks before it skips a frame, and what the regrade tool reads."""
    channels = read_channels(path)
    for wanted in required:
        if not any(wanted in name.split(".")[:-1] for name in channels):
            raise ExrError("{}: no {} channels: not a finished S(wi)SS render".format(path, wanted))


def split_name(name):
    """'ViewLayer.Diffuse Direct.R' -> ('ViewLayer', 'Diffuse Direct', 'R'); 'R' -> ('', '', 'R');
    'ViewLayer.001.Combined.R' -> ('ViewLayer.001', 'Combined', 'R') (Blender's second view layer:
    the pass is the last part before the channel, pass names have no dots)."""
    head, _, channel = name.rpartition(".")
    layer, _, pass_name = head.rpartition(".")
    if not pass_name:
        layer, pass_name = "", head
    return layer, pass_name, channel


def layers_of(channels):
    """{view layer: {pass (short name): {channel: (H, W)}}}."""
    layers = {}
    for name, pixels in channels.items():
        layer, pass_name, channel = split_name(name)
        pass_name = SHORT_NAMES.get(pass_name, pass_name)
        layers.setdefault(layer, {}).setdefault(pass_name, {})[channel] = pixels
    return layers


def _stack(channels):
    names = [c for c in CHANNEL_ORDER if c in channels] + sorted(c for c in channels if c not in CHANNEL_ORDER)
    return np.stack([channels[c] for c in names], axis=-1), tuple(names)


def read_passes(path, view_layer=None, layers=None):
    """(view layer name, {pass short name or AOV name: (H, W, C) float32}) of one view layer.

    The view layer is the one asked for, else the first (sorted) that has a Combined pass; the
    'Composite' layer of a composited render and the companion view layers of exact specular
    passes are never chosen. ``layers``: layers_of(read_channels(path)) when already read."""
    layers = layers_of(read_channels(path)) if layers is None else layers
    candidates = sorted(name for name, passes in layers.items() if "Combined" in passes and name != "Composite"
                        and not name.endswith(SPECULAR_VIEW_LAYER_SUFFIX))
    if view_layer is not None:
        if view_layer not in layers:
            raise ExrError("{}: no view layer {!r} (found: {})".format(path, view_layer, ", ".join(
                sorted(repr(n) for n in layers)) or "none"))
        chosen = view_layer
    elif candidates:
        chosen = candidates[0]
    else:
        raise ExrError("{}: no view layer with a Combined pass: not a Blender multilayer render "
                       "(layers found: {})".format(path, ", ".join(sorted(repr(n) for n in layers)) or "none"))
    return chosen, {name: _stack(chans)[0] for name, chans in layers[chosen].items()}


def rgb(passes, name, shape=None):
    """A pass's first three channels as (H, W, 3) float32; zeros of ``shape`` when it is missing."""
    if name not in passes:
        return None if shape is None else np.zeros(tuple(shape[:2]) + (3,), np.float32)
    pixels = passes[name]
    if pixels.shape[-1] == 1:
        pixels = np.repeat(pixels, 3, axis=-1)
    return np.ascontiguousarray(pixels[..., :3], dtype=np.float32)


def _write_atomically(path, header, channels):
    """Write an EXR under a temporary name and rename it when complete: a reader never sees half a file."""
    OpenEXR = _openexr()
    temporary = path + ".partial.exr"
    try:
        with OpenEXR.File(header, channels) as exr:
            exr.write(temporary)
        os.replace(temporary, path)
    except Exception:
        if os.path.exists(temporary):
            os.remove(temporary)
        raise


def write_layers(path, layers):
    """Write {layer name: (H, W, 3|4) float32} as one single-part 32-bit float EXR, channels
    '<layer>.R' … (a layer named '' writes bare R, G, B, A). Written to a temporary name first."""
    OpenEXR = _openexr()
    channels = {}
    for layer, pixels in layers.items():
        pixels = np.asarray(pixels, dtype=np.float32)
        for index, channel in enumerate("RGBA"[:pixels.shape[-1]]):
            key = "{}.{}".format(layer, channel) if layer else channel
            channels[key] = np.ascontiguousarray(pixels[..., index])
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    try:
        _write_atomically(path, header, channels)
    except Exception as error:
        raise ExrError("{}: could not write ({}: {})".format(path, type(error).__name__, error))


# -- prepass cache files: per-vertex results of one object and frame (docs/prepass.md §7) --------

CACHE_WIDTH = 1024      # values per row: a cache of N vertices is ceil(N / 1024) rows


def write_cache(path, values, digest, frame):
    """Per-vertex results {component: (N, 3)} as a float EXR: channels <component>.R/G/B,
    row-major, CACHE_WIDTH wide, with the digest, vertex count, frame and components in the header.
    Written by core.exr_plain (numpy alone: it works inside every Blender build) under a temporary
    name first."""
    count = next(iter(values.values())).shape[0]
    width = max(1, min(CACHE_WIDTH, count))
    height = max(1, -(-count // width))
    channels = {}
    for name, array in values.items():
        padded = np.zeros((height * width, 3), np.float32)
        padded[:count] = array[:, :3]
        for c, letter in enumerate("RGB"):
            channels["{}.{}".format(name, letter)] = padded[:, c].reshape(height, width)
    attributes = {"swiss_sss_hash": digest, "swiss_sss_vertices": int(count), "swiss_sss_frame": int(frame),
                  "swiss_sss_components": " ".join(values)}
    os.makedirs(os.path.dirname(path), exist_ok=True)
    exr_plain.write(path, attributes, channels)


def read_cache(path, digest=None, count=None):
    """{component: (count, 3)} from a cache file, or None when absent or made with other inputs
    (another digest).

    A file that is there but cannot be trusted raises ExrError naming the file and what is wrong:
    unreadable, truncated, empty or corrupt, not a prepass cache (another EXR: compressed, or
    without the S(wi)SS header), the inputs' digest but another vertex count, a component without
    its channels, fewer values than vertices, or NaN, infinite or negative values (the prepass then
    warns and recomputes).
    """
    if not os.path.exists(path):
        return None
    try:
        header, channels = exr_plain.read(path)
    except ExrError as error:
        raise ExrError("{}: not a readable prepass cache ({})".format(path, str(error).replace(path + ": ", "")))
    stored_digest = header.get("swiss_sss_hash")
    n = header.get("swiss_sss_vertices", -1)
    components = str(header.get("swiss_sss_components", "")).split()
    if stored_digest is None:
        raise ExrError("{}: not a S(wi)SS prepass cache (its header has no swiss_sss_hash)".format(path))
    if digest is not None and stored_digest != digest:
        return None                      # made with other inputs: an old cache, computed again
    if count is not None and n != count:  # the inputs' digest but another mesh: copied or edited
        raise ExrError("{}: the prepass cache is for {} vertices, the mesh has {}".format(path, n, count))
    if not components:
        raise ExrError("{}: the prepass cache names no components".format(path))
    out = {}
    for name in components:
        keys = ["{}.{}".format(name, c) for c in "RGB"]
        missing = [k for k in keys if k not in channels]
        if missing:
            raise ExrError("{}: incomplete prepass cache: no channel {}".format(path, missing[0]))
        values = np.stack([channels[k].ravel()[:max(n, 0)] for k in keys], axis=1)
        if values.shape[0] != n:
            raise ExrError("{}: the prepass cache holds {} values of {}, not {}".format(path, values.shape[0], name, n))
        if not (np.all(np.isfinite(values)) and np.all(values >= 0)):
            raise ExrError("{}: the prepass cache holds NaN, infinite or negative values in {}".format(path, name))
        out[name] = values
    return out
