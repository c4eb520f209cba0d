"""The Python API of S(wi)SS: the plain functions that the operators wrap (DESIGN.md §4).

    from bl_ext.<repo>.swiss_sss.swiss_sss_addon import api
    material = api.setup_material(obj, preset="skin")
    api.configure(material, {"sss1": {"weight": 0.6}})
    api.bake_profiles(material)
    report = api.bake_prepass()
    api.setup_passes(bpy.context.scene); api.build_compositor(bpy.context.scene)

One import for scripts and farms; each function is defined in the module that owns its concept
(docs/architecture.md) and listed here. Every function validates everything before it touches
Blender data and raises ``SwissSSSError`` (a ValueError; ``SharedMaterialError`` and
``LinkedDataError`` are kinds of it) with a clear message; then nothing has changed.
"""
from ..core.contract import LAYERS as LAYER_KEYS
from ..core.errors import LinkedDataError, SharedMaterialError, SwissSSSError
from ..core.medium import layer_medium
from .batch import render_frames
from .compositor import build_compositor
from .convert import convert_principled
from .instances import instanced, make_instances_real
from .look_dev import update_preview
from .lut_images import LUT_IMAGE_PROPERTY, lut_image_name
from .material import (apply_preset, configure, group_nodes, is_swiss_material, kept_settings, objects_using,
                       preset_catalogue, preset_settings, read_settings, restore_previous_surface, scene_materials,
                       settings_changed, setup_material, swiss_materials, sync)
from .node_values import node_values, preview_parameters
from .nodes import roughness_of
from .passes import setup_passes
from .prepass import PrepassJob, bake_prepass, bake_scene, log as prepass_log, view_layer_jobs
from .scene_state import (prepass_details, prepass_state, preview_quality, results_not_current, scene_fingerprint,
                          warnings_for)
from .tables import bake_profiles, layer_state, material_luts

__all__ = [
    "LAYER_KEYS", "LUT_IMAGE_PROPERTY", "PrepassJob", "prepass_log", "LinkedDataError", "SharedMaterialError", "SwissSSSError", "apply_preset",
    "bake_prepass", "bake_profiles", "bake_scene", "build_compositor", "configure", "convert_principled", "group_nodes", "is_swiss_material",
    "instanced", "kept_settings", "make_instances_real", "layer_medium", "layer_state", "lut_image_name", "material_luts", "node_values",
    "objects_using", "preset_catalogue", "preset_settings", "prepass_details", "preview_parameters", "prepass_state", "preview_quality", "read_settings",
    "render_frames", "results_not_current", "restore_previous_surface", "roughness_of", "scene_fingerprint", "scene_materials",
    "settings_changed", "setup_material", "setup_passes", "swiss_materials", "sync", "update_preview", "view_layer_jobs", "warnings_for",
]
