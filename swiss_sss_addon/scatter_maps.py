"""Scatter Maps that act before the gather: which are linked, and a signature of what feeds them.

A texture linked to a layer's "<SSSn> Scatter Map" group input with Pre-Scatter > 0 changes what the
prepass gathers (docs/material.md §3), so the prepass hash of an object, and with it its cache key
and stale state, includes a signature of the node tree upstream of that input: every node's type,
name and settings, every unlinked input's value, images by name, file, size, source and packed size.
Not seen: painting into an image without saving it (Blender's pixels are not hashed: that costs
tenths of a second per 4K image on every panel redraw).
"""
import hashlib
import json

from . import nodes
from ..core.contract import LAYERS
from ..core.settings import layer_needed
from .material import group_nodes

SKIPPED = {"location", "width", "height", "width_hidden", "select", "show_options", "show_preview",
           "show_texture", "hide", "label", "color", "use_custom_color", "dimensions", "rna_type", "parent",
           "warning_propagation", "location_absolute"}


def scatter_maps(material, settings):
    """{layer key: the socket linked into the group's "<SSSn> Scatter Map" input} of the layers that
    need the map before the gather (a texture linked there and Pre-Scatter > 0)."""
    groups = group_nodes(material)
    if not groups:
        return {}
    out = {}
    for layer_key in LAYERS:
        if not layer_needed(settings, layer_key) or settings[layer_key]["pre_scatter"] <= 0.0:
            continue
        name = nodes.LAYER_LABEL[layer_key] + " Scatter Map"
        socket = next((s for s in groups[0].inputs if s.name == name), None)
        if socket is not None and socket.is_linked:
            out[layer_key] = socket.links[0].from_socket
    return out


def _plain(value):
    if hasattr(value, "__len__") and not isinstance(value, str):
        return [_plain(v) for v in value]
    if isinstance(value, float):
        return round(value, 7)
    return value if isinstance(value, (int, str, bool)) or value is None else str(value)


def _image(image):
    if image is None:
        return None
    packed = image.packed_file
    return [image.name, image.filepath, list(image.size), image.source, packed.size if packed else 0,
            bool(image.is_dirty), _plain(getattr(image, "generated_color", None)), getattr(image, "generated_type", "")]


def _node(node, seen, out):
    if node.name in seen:
        return
    seen.add(node.name)
    entry = [node.bl_idname, node.name]
    for prop in node.bl_rna.properties:
        key = prop.identifier
        if key in SKIPPED or prop.type in {'COLLECTION'}:
            continue
        value = getattr(node, key, None)
        if prop.type == 'POINTER':
            if key == "image":
                entry.append([key, _image(value)])
            elif key == "node_tree" and value is not None:
                entry.append([key, value.name, len(value.nodes)])
            continue
        entry.append([key, _plain(value)])
    for socket in node.inputs:
        if socket.is_linked:
            link = socket.links[0]
            entry.append([socket.identifier, "<-", link.from_node.name, link.from_socket.identifier])
            _node(link.from_node, seen, out)
        elif hasattr(socket, "default_value"):
            entry.append([socket.identifier, _plain(socket.default_value)])
    out.append(entry)


def map_signature(material, settings):
    """A hash of what feeds the material's pre-scatter maps ('' without any)."""
    maps = scatter_maps(material, settings)
    if not maps:
        return ""
    described = []
    for layer_key in sorted(maps):
        socket = maps[layer_key]
        out = []
        _node(socket.node, set(), out)
        described.append([layer_key, socket.identifier, out])
    return hashlib.sha1(json.dumps(described, sort_keys=True, default=str).encode("utf-8")).hexdigest()
