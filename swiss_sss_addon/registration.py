"""Registration: one ordered tuple of classes, registered in order and unregistered in reverse.

One handler: ``load_post`` re-syncs every S(wi)SS material of an opened file, so a file from an
older version of the extension (older node group) or another Blender (other Random Walk radius
convention) is brought up to date. unregister() removes it again: bpy 4.5 hangs at exit while a
Python handler is registered (BLENDER_NOTES P1).
"""
import bpy

from . import properties
from .. import ops, ui
from ..ops import passes as ops_passes, prepass as ops_prepass, render as ops_render

CLASSES = (properties.CLASSES + ops.CLASSES + ops_passes.CLASSES + ops_prepass.CLASSES + ops_render.CLASSES
           + ui.CLASSES)


@bpy.app.handlers.persistent
def sync_after_load(*_args):
    from . import api
    for material in bpy.data.materials:
        settings = getattr(material, "swiss_sss", None)
        if settings is not None and settings.enabled and material.library is None:
            api.sync(material)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Material.swiss_sss = bpy.props.PointerProperty(type=properties.SWISS_SSS_PG_settings)
    bpy.app.handlers.load_post.append(sync_after_load)


def unregister():
    while sync_after_load in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(sync_after_load)
    del bpy.types.Material.swiss_sss
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
