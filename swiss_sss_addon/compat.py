"""Every Blender 4.x-vs-5.x API difference the extension meets, in one place (BLENDER_NOTES.md).

Callers ask this module, never ``bpy.app.version``.
"""
import math
import warnings

import bpy

VERSION = tuple(bpy.app.version)
IS_5X = VERSION >= (5, 0, 0)

# Cycles' Random Walk subsurface reads its Radius input as 4π × mean free path up to Blender 5.2
# (``bssrdf_setup_radius`` scaled it by 1/(4π)); Cycles commit e5f416414 ("Removing legacy scaling of
# the subsurface radius to match MaterialX", June 2026) removed that scaling for RANDOM_WALK, and
# Blender 5.3 ships it: its Subsurface Scale default dropped from 0.05 to 0.005 (checked in bpy 5.3).
RANDOM_WALK_RADIUS_PER_MFP = 1.0 if VERSION >= (5, 3, 0) else 4.0 * math.pi


# Which measured Random Walk reflectance table (profiles.preview_fit.CYCLES_RW_REFLECTANCE) applies:
# measured on 4.5 and 5.3; 5.0-5.2 (multi-bounce random walk since 5.0) use the 5.3 table, unmeasured.
RANDOM_WALK_TABLE = "5.3" if IS_5X else "4.5"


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
