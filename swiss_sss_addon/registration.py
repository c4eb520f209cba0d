"""Registration: one ordered tuple of classes, registered in order and unregistered in reverse."""
import bpy

from . import properties
from .. import ops, ui

CLASSES = properties.CLASSES + ops.CLASSES + ui.CLASSES


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Material.swiss_sss = bpy.props.PointerProperty(type=properties.SWISS_SSS_PG_settings)


def unregister():
    del bpy.types.Material.swiss_sss
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
