"""Material operators: set up, apply a preset, configure, bake profiles (thin wrappers over the API)."""
import json

import bpy
from bpy.props import BoolProperty, EnumProperty, StringProperty

from ..core.errors import SharedMaterialError
from ..swiss_sss_addon import compat, load_api
from .reporting import ReportingOperator

_preset_items_cache = []


def preset_items(self, context):
    """Enum items of every preset; kept alive in a module list (Blender needs the strings to stay)."""
    items = [("NONE", "Keep Settings", "Keep the material's current S(wi)SS settings")]
    items += [(key, preset["label"], preset["description"]) for key, preset in load_api().preset_catalogue().items()]
    _preset_items_cache[:] = items
    return _preset_items_cache


SHARED_HINT = (" (in the panel: Set Up S(wi)SS Material asks to convert it for all of them, or use "
               "the panel's Set Up for All button; in Python: allow_shared=True, the option "
               "Allow Shared Material)")


def _target_material(target):
    return target.active_material if isinstance(target, bpy.types.Object) else target


def _shared_users(target):
    """Objects using the material that Set Up would convert (target: an Object or a Material)."""
    material = _target_material(target)
    return load_api().objects_using(material) if material is not None else []


def _material(context):
    material = getattr(context, "material", None)
    if material is None and getattr(context, "object", None) is not None:
        material = context.object.active_material
    return material


class SWISS_SSS_OT_setup_material(ReportingOperator, bpy.types.Operator):
    """Create or convert the active material to S(wi)SS; the existing nodes are kept"""

    HINTS = {SharedMaterialError: SHARED_HINT}

    bl_idname = "swiss_sss.setup_material"
    bl_label = "Set Up S(wi)SS Material"
    bl_options = {'REGISTER', 'UNDO'}

    # SKIP_SAVE: the button always starts from Keep Settings and asks again for a shared material
    # (otherwise Blender reuses the last call's preset and allow_shared).
    preset: EnumProperty(name="Preset", items=preset_items, options={'SKIP_SAVE'},
                         description="Settings to start from (Keep Settings: the material's current ones)")
    allow_shared: BoolProperty(name="Allow Shared Material", default=False, options={'SKIP_SAVE'},
                               description="Convert a material even when several objects use it")

    @classmethod
    def poll(cls, context):
        return getattr(context, "object", None) is not None or getattr(context, "material", None) is not None

    def _target(self, context):
        return context.object if getattr(context, "object", None) is not None else context.material

    def invoke(self, context, event):
        """With a window: a material used by several objects asks to convert it for all of them
        (that is the Allow Shared Material option). Headless (no window, background): execute."""
        if context.window is None or bpy.app.background or self.allow_shared:
            return self.execute(context)
        material = _target_material(self._target(context))
        users = _shared_users(self._target(context))
        if len(users) < 2 or compat.is_linked_data(material):
            return self.execute(context)   # nothing to confirm (a linked material is refused there)
        self.allow_shared = True  # what "Convert for All" confirms; Cancel changes nothing
        return context.window_manager.invoke_confirm(
            self, event, title="Convert a Shared Material",
            message="Material {!r} is used by {} objects ({}); converting it changes all of them".format(
                material.name, len(users), ", ".join(o.name for o in users[:5])),
            confirm_text="Convert for All", icon='WARNING')

    def execute(self, context):
        api = load_api()
        target = self._target(context)
        material = _target_material(target)
        settings = None
        if self.preset == 'NONE' and material is not None:
            # Keep Settings: the material's own settings (validated by setup_material); only the
            # node group is (re)built. Setting up switches S(wi)SS on.
            settings = dict(api.kept_settings(material), enabled=True)
        try:
            material = api.setup_material(target, preset=None if self.preset == 'NONE' else self.preset,
                                          settings=settings, allow_shared=self.allow_shared, context=context)
        except self.REFUSALS as error:
            return self.refuse(error)
        return self.done("S(wi)SS set up on material {!r}".format(material.name))


class SWISS_SSS_OT_apply_preset(ReportingOperator, bpy.types.Operator):
    """Replace the material's S(wi)SS settings by a preset; a material not set up yet is set up"""

    HINTS = {SharedMaterialError: SHARED_HINT}

    bl_idname = "swiss_sss.apply_preset"
    bl_label = "Apply S(wi)SS Preset"
    bl_options = {'REGISTER', 'UNDO'}

    preset: EnumProperty(name="Preset", items=preset_items)

    @classmethod
    def poll(cls, context):
        return _material(context) is not None

    def execute(self, context):
        if self.preset == 'NONE':
            self.report({'INFO'}, "Keep Settings: nothing to apply")
            return {'CANCELLED'}
        try:
            load_api().apply_preset(_material(context), self.preset, context.scene)
        except self.REFUSALS as error:
            return self.refuse(error)
        return {'FINISHED'}


class SWISS_SSS_OT_configure(ReportingOperator, bpy.types.Operator):
    """Edit S(wi)SS settings from a JSON object, e.g. {"sss1": {"weight": 0.5}} (scripts and farms)"""

    bl_idname = "swiss_sss.configure"
    bl_label = "Configure S(wi)SS"
    bl_options = {'REGISTER', 'UNDO'}

    settings: StringProperty(name="Settings", description="JSON object of settings to change")

    @classmethod
    def poll(cls, context):
        return _material(context) is not None

    def execute(self, context):
        try:
            changes = json.loads(self.settings or "{}")
        except ValueError as error:
            return self.refuse("settings is not valid JSON: {}".format(error))
        if not isinstance(changes, dict):
            return self.refuse("settings must be a JSON object")
        try:
            load_api().configure(_material(context), changes)
        except self.REFUSALS as error:
            return self.refuse(error)
        return {'FINISHED'}


class SWISS_SSS_OT_bake_profiles(ReportingOperator, bpy.types.Operator):
    """Bake the profile lookup tables of every layer into packed float images (only stale ones)"""

    bl_idname = "swiss_sss.bake_profiles"
    bl_label = "Bake Profiles"
    bl_options = {'REGISTER', 'UNDO'}

    force: BoolProperty(name="Force", default=False, description="Rebake tables that are up to date too")

    @classmethod
    def poll(cls, context):
        material = _material(context)
        return material is not None and material.swiss_sss.enabled

    def execute(self, context):
        try:
            result = load_api().bake_profiles(_material(context), force=self.force)
        except self.REFUSALS as error:
            return self.refuse(error)
        baked = [key for key, what in result.items() if what == "baked"]
        return self.done("baked {}".format(", ".join(baked)) if baked else "profiles are up to date")


class SWISS_SSS_OT_convert_principled(ReportingOperator, bpy.types.Operator):
    """Make an S(wi)SS copy of the active Principled BSDF material with the same look (radius conventions, textures, coat); the original is kept"""

    bl_idname = "swiss_sss.convert_principled"
    bl_label = "Convert from Principled BSDF"
    bl_options = {'REGISTER', 'UNDO'}

    assign: BoolProperty(name="Assign", default=True,
                         description="Put the new material in the object's slots that used the original")

    @classmethod
    def poll(cls, context):
        return getattr(context, "object", None) is not None or getattr(context, "material", None) is not None

    def execute(self, context):
        api = load_api()
        target = context.object if getattr(context, "object", None) is not None else context.material
        try:
            material, notes = api.convert_principled(target, assign=self.assign, context=context)
        except self.REFUSALS as error:
            return self.refuse(error)
        for note in notes:
            self.report({'WARNING'}, note)
        return self.done("S(wi)SS material {!r} made from {!r} (the original is kept); run Bake Prepass".format(
            material.name, material.get("swiss_sss_converted_from", "")))


CLASSES = (SWISS_SSS_OT_setup_material, SWISS_SSS_OT_apply_preset, SWISS_SSS_OT_configure,
           SWISS_SSS_OT_bake_profiles, SWISS_SSS_OT_convert_principled)
