"""Every Blender 4.x-vs-5.x API difference the extension meets, in one place (BLENDER_NOTES.md).

Callers ask this module, never ``bpy.app.version``.
"""
import math
import os
import warnings

import bpy

from ..core.exr import PASS_LONG_NAMES

VERSION = tuple(bpy.app.version)
IS_5X = VERSION >= (5, 0, 0)
# A folder property that takes Blender's "//" (relative to the .blend): 4.5 added the option and 5.x
# warns without it ('does not support blend relative "//" prefix'); older versions do not know it.
BLEND_RELATIVE_PATH = {'PATH_SUPPORTS_BLEND_RELATIVE'} if VERSION >= (4, 5, 0) else set()
# Compositor trees take Vector Math nodes from 4.5 on; the 4.3 executable refuses them ("Cannot add
# node of type ShaderNodeVectorMath"). By version, not by trying: a refused nodes.new prints an error
# line of its own, and poll() says False even on 4.5.
COMPOSITOR_VECTOR_MATH = VERSION >= (4, 5, 0)

# Vector Math's Power (per channel): in 4.5 and 5.x, not in 4.2 (read from the operation's RNA enum,
# which creates nothing).
VECTOR_POWER = 'POWER' in {item.identifier for item in
                           bpy.types.ShaderNodeVectorMath.bl_rna.properties['operation'].enum_items}

# Cycles' Random Walk subsurface reads its Radius input as 4π × mean free path up to Blender 5.2
# (``bssrdf_setup_radius`` scaled it by 1/(4π)); Cycles commit e5f416414 ("Removing legacy scaling of
# the subsurface radius to match MaterialX", June 2026) removed that scaling for RANDOM_WALK, and
# Blender 5.3 ships it: its Subsurface Scale default dropped from 0.05 to 0.005 (checked in bpy 5.3).
RANDOM_WALK_RADIUS_PER_MFP = 1.0 if VERSION >= (5, 3, 0) else 4.0 * math.pi


# Which measured Random Walk reflectance table (profiles.preview_fit.CYCLES_RW_REFLECTANCE) applies:
# measured on 4.5 and 5.3; 5.0-5.2 (multi-bounce random walk since 5.0) use the 5.3 table, unmeasured.
RANDOM_WALK_TABLE = "5.3" if IS_5X else "4.5"


def shading_nodes(id_block):
    """The node tree a light or the world shades with, or None. 5.x always shades with it and
    deprecates ``use_nodes`` ("expected to be removed in Blender 6.0", warned on every read)."""
    tree = getattr(id_block, "node_tree", None)
    if tree is None or (not IS_5X and not id_block.use_nodes):
        return None
    return tree


def ensure_node_tree(material):
    """The material's shader node tree; 4.x needs ``use_nodes`` (deprecated on 5.x, always on)."""
    if material.node_tree is None or not IS_5X:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            if not material.use_nodes:
                material.use_nodes = True
    return material.node_tree


def socket(sockets, identifier):
    """A node socket by identifier: display names differ between versions ('Fac' vs 'Factor')."""
    for candidate in sockets:
        if candidate.identifier == identifier:
            return candidate
    raise KeyError("no socket with identifier {!r} in {}".format(identifier, [s.identifier for s in sockets]))


def set_emission_sampling_none(material):
    """No light-sampling of the SSS emission: it doubled render time for no noise gain (DESIGN §7)."""
    cycles = getattr(material, "cycles", None)
    if cycles is not None and hasattr(cycles, "emission_sampling"):
        cycles.emission_sampling = 'NONE'


def new_interface_socket(tree, name, in_out, socket_type, parent=None, description=""):
    """``tree.interface.new_socket`` (4.0+ interface API, the same on 4.5 and 5.3)."""
    item = tree.interface.new_socket(name, in_out=in_out, socket_type=socket_type, parent=parent)
    item.description = description
    return item


def new_interface_panel(tree, name, default_closed=False):
    return tree.interface.new_panel(name, default_closed=default_closed)


def clear_interface(tree):
    tree.interface.clear()


def is_linked_data(id_block):
    """True when a datablock is read-only: linked from a library (an override is editable)."""
    return id_block.library is not None


def material_output_node(tree):
    """The Material Output that Cycles renders: the active one for ALL or CYCLES targets."""
    outputs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]
    for node in outputs:
        if node.is_active_output and node.target in {'ALL', 'CYCLES'}:
            return node
    for node in outputs:
        if node.target in {'ALL', 'CYCLES'}:
            return node
    return None


# -- render passes and the compositor (BLENDER_NOTES §2, §5; used by passes.py, compositor.py) ------
# Cycles light passes by their 4.x short names (EXR layer = RLayers socket on 4.x) -> 5.x long names:
# core.exr.PASS_LONG_NAMES, shared with the EXR reader.

def pass_socket_name(short_name):
    """The Render Layers output socket of a Cycles pass ('DiffDir' on 4.x, 'Diffuse Direct' on 5.x;
    the Combined pass is the socket 'Image' on both)."""
    if short_name == "Combined":
        return "Image"
    return PASS_LONG_NAMES.get(short_name, short_name) if IS_5X else short_name


def set_multilayer_exr(image_format, color_depth='32'):
    """Multilayer OpenEXR on an ImageFormatSettings (5.x: the media type must be set first, P3)."""
    if hasattr(image_format, "media_type"):
        image_format.media_type = 'MULTI_LAYER_IMAGE'
    image_format.file_format = 'OPEN_EXR_MULTILAYER'
    image_format.color_depth = color_depth


def set_single_exr(image_format, color_depth='32'):
    """Single-layer RGBA OpenEXR (the composited beauty)."""
    if hasattr(image_format, "media_type"):
        image_format.media_type = 'IMAGE'
    image_format.file_format = 'OPEN_EXR'
    image_format.color_mode = 'RGBA'
    image_format.color_depth = color_depth


def scene_compositor_tree(scene, create=True):
    """The scene's compositing node tree: 4.x ``scene.node_tree`` (use_nodes on), 5.x
    ``scene.compositing_node_group`` (created when missing). None if not create. Headless
    (``bpy.app.background``) the compositor is put on the CPU (5.x defaults to GPU: EGL/Vulkan
    errors and slow start headless, P6); in the UI the artist's device choice is left alone."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        if create and bpy.app.background and hasattr(scene.render, "compositor_device"):
            scene.render.compositor_device = 'CPU'
        if IS_5X:
            tree = scene.compositing_node_group
            if tree is None and create:
                tree = bpy.data.node_groups.new("Compositing Node Tree", 'CompositorNodeTree')
                scene.compositing_node_group = tree
            return tree
        if not scene.use_nodes:
            if not create:
                return scene.node_tree
            scene.use_nodes = True
        return scene.node_tree


COMPOSITOR_GROUP_NODE = "CompositorNodeGroup"
COMPOSITOR_RLAYERS_NODE = "CompositorNodeRLayers"
COMPOSITOR_FILE_OUTPUT_NODE = "CompositorNodeOutputFile"


def scene_output_socket(tree):
    """The input that becomes the scene's composited image: 4.x the Composite node's Image (node
    created when missing), 5.x the tree's Group Output 'Image' (interface socket and node created
    when missing). Returns (node, socket)."""
    if IS_5X:
        items = [i for i in tree.interface.items_tree if getattr(i, "in_out", None) == 'OUTPUT'
                 and i.item_type == 'SOCKET']
        if not any(i.name == "Image" for i in items):
            tree.interface.new_socket("Image", in_out='OUTPUT', socket_type='NodeSocketColor')
        node = next((n for n in tree.nodes if n.bl_idname == "NodeGroupOutput" and n.is_active_output), None)
        node = node or next((n for n in tree.nodes if n.bl_idname == "NodeGroupOutput"), None)
        if node is None:
            node = tree.nodes.new("NodeGroupOutput")
        return node, next(s for s in node.inputs if s.name == "Image")
    node = next((n for n in tree.nodes if n.bl_idname == "CompositorNodeComposite"), None)
    if node is None:
        node = tree.nodes.new("CompositorNodeComposite")
    return node, node.inputs["Image"]


def configure_file_output(node, directory, file_name, layer_names):
    """A File Output node writing one multilayer EXR with these layers (in this order), and
    returns {layer name: input socket}. 4.x: base_path = directory/file_name, layer_slots; it
    appends the frame number always. 5.x: directory, file_name, file_output_items; it appends the
    frame number only for animations (P8)."""
    set_multilayer_exr(node.format)
    if IS_5X:
        node.directory = directory
        node.file_name = file_name
        items = node.file_output_items
        if [i.name for i in items] != list(layer_names):
            items.clear()
            for name in layer_names:
                items.new('RGBA', name)
        return {name: next(s for s in node.inputs if s.name == name) for name in layer_names}
    node.base_path = os.path.join(directory, file_name)
    # 4.x: slots are renamed in place and only surplus ones removed: Blender 4.5 leaks every
    # removed slot ("Not freed memory blocks: 1" at exit per slot, BLENDER_NOTES P10). A slot's
    # socket keeps its old name until the tree updates, so sockets are matched by position.
    slots = node.layer_slots
    for index, name in enumerate(layer_names):
        if index < len(slots):
            if slots[index].name != name:
                slots[index].name = name
        else:
            slots.new(name)
    while len(slots) > len(layer_names):
        slots.remove(node.inputs[len(slots) - 1])
    return {name: node.inputs[index] for index, name in enumerate(layer_names)}


def file_output_directory(node):
    """Where a File Output node writes (the folder part)."""
    return node.directory if IS_5X else os.path.dirname(node.base_path)


def set_file_output_directory(node, directory):
    """Point a File Output node at another folder, keeping its file name."""
    if IS_5X:
        node.directory = directory
    else:
        node.base_path = os.path.join(directory, os.path.basename(node.base_path))


def save_render_result(scene, filepath):
    """Write the composited Render Result as a single-layer 32-bit RGBA OpenEXR, with the scene's
    output format restored afterwards (``Image.save_render`` uses the scene's format)."""
    settings = scene.render.image_settings
    saved = {name: getattr(settings, name) for name in ("media_type", "file_format", "color_mode", "color_depth")
             if hasattr(settings, name)}
    try:
        set_single_exr(settings)
        bpy.data.images["Render Result"].save_render(filepath, scene=scene)
    finally:
        for name in ("media_type", "file_format", "color_mode", "color_depth"):
            if name in saved:
                try:
                    setattr(settings, name, saved[name])
                except (TypeError, ValueError):
                    pass


def set_alpha_replace(node):
    """A compositor Set Alpha node in 'replace alpha' mode (4.x: ``mode``; 5.x: the menu input 'Type')."""
    if hasattr(node, "mode"):
        node.mode = 'REPLACE_ALPHA'
    else:
        socket(node.inputs, "Type").default_value = 'Replace Alpha'
