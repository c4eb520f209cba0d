"""Registration, the entry layer: one ordered tuple of classes, registered in order and unregistered in reverse.

It sits above everything it registers (``swiss_sss_addon.properties``, ``ops``, ``ui``); nothing
below imports it. Handlers: ``load_post`` re-syncs every S(wi)SS material of an opened file, so
a file from an older version of the extension (older node group) or another Blender (other Random
Walk radius convention) is brought up to date; ``render_pre`` (``swiss_sss_addon.render_guard``)
keeps plain renders from rendering stale results; ``depsgraph_update_post``, ``frame_change_post``
and ``load_post`` count scene changes (``swiss_sss_addon.changes``: the panel's stale state); in a
window a timer keeps a Rendered viewport's preview current (``swiss_sss_addon.look_dev``: Auto Update).
unregister() removes them again: bpy 4.5 hangs at exit while a Python handler is registered
(BLENDER_NOTES P1).
"""
import bpy

from . import ops, ui
from .swiss_sss_addon import changes, load_api, look_dev, prepass, properties, render_guard

CLASSES = properties.CLASSES + ops.CLASSES + ui.CLASSES
# After these the panel's stale state is computed again (changes, scene_state.panel_scene_digest).
CHANGE_HANDLERS = ("depsgraph_update_post", "frame_change_post", "load_post")


@bpy.app.handlers.persistent
def sync_after_load(*_args):
    api = load_api()
    for material in bpy.data.materials:
        if api.is_swiss_material(material):
            api.sync(material)          # a linked (library) material is left as it is


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Material.swiss_sss = bpy.props.PointerProperty(type=properties.SWISS_SSS_PG_settings)
    bpy.types.Scene.swiss_sss = bpy.props.PointerProperty(type=properties.SWISS_SSS_PG_scene)
    bpy.app.handlers.load_post.append(sync_after_load)
    for name in CHANGE_HANDLERS:
        getattr(bpy.app.handlers, name).append(changes.scene_changed)
    render_guard.install()
    look_dev.install()
    bpy.types.TOPBAR_MT_render.append(ui.draw_render_menu)
    bpy.types.VIEW3D_MT_object_apply.append(ui.draw_object_apply_menu)


def unregister():
    bpy.types.VIEW3D_MT_object_apply.remove(ui.draw_object_apply_menu)
    bpy.types.TOPBAR_MT_render.remove(ui.draw_render_menu)
    look_dev.uninstall()
    render_guard.uninstall()
    while sync_after_load in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(sync_after_load)
    for name in CHANGE_HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        while changes.scene_changed in handlers:
            handlers.remove(changes.scene_changed)
    prepass.clear_caches()
    del bpy.types.Scene.swiss_sss
    del bpy.types.Material.swiss_sss
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
