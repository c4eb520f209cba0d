"""Properties > Material panel for Cycles, with sub-panels in the order of the paper's interface;
Properties > Render > S(wi)SS (what plain renders do) and the Render menu's S(wi)SS entries."""
import bpy

from ..core import state
from ..swiss_sss_addon import load_api, look_dev, render_guard

ACTION_OPERATORS = ("bake_prepass", "setup_passes", "build_compositor", "render")
NOT_SET_UP = "Not set up: press Set Up S(wi)SS Material"


class SWISS_SSS_MT_presets(bpy.types.Menu):
    bl_idname = "SWISS_SSS_MT_presets"
    bl_label = "S(wi)SS Presets"

    def draw(self, context):
        layout = self.layout
        catalogue = load_api().preset_catalogue()
        for key, preset in catalogue.items():
            if key.startswith("measured_"):
                continue
            layout.operator("swiss_sss.apply_preset", text=preset["label"]).preset = key
        measured = [(k, p) for k, p in catalogue.items() if k.startswith("measured_")]
        if measured:
            layout.separator()
            layout.label(text="Measured (Jensen et al. 2001)")
            for key, preset in measured:
                layout.operator("swiss_sss.apply_preset", text=preset["label"]).preset = key


class _MaterialPanel:
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    bl_context = "material"
    COMPAT_ENGINES = {'CYCLES'}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES and getattr(context, "material", None) is not None


class _SubPanel(_MaterialPanel):
    bl_parent_id = "SWISS_SSS_PT_material"
    bl_options = {'DEFAULT_CLOSED'}

    @classmethod
    def poll(cls, context):
        return super().poll(context) and context.material.swiss_sss.enabled


class SWISS_SSS_PT_material(_MaterialPanel, bpy.types.Panel):
    bl_label = "S(wi)SS"

    def draw_header(self, context):
        self.layout.prop(context.material.swiss_sss, "enabled", text="")

    def draw(self, context):
        api = load_api()
        layout = self.layout
        material = context.material
        settings = material.swiss_sss
        row = layout.row(align=True)
        row.operator("swiss_sss.setup_material", icon='MATERIAL')
        row.menu("SWISS_SSS_MT_presets", text="Presets", icon='PRESET')
        if not api.group_nodes(material) and not material.library:
            # The checkbox (or settings alone) adds no nodes: say what makes the material render.
            box = layout.box()
            box.label(text=NOT_SET_UP, icon='INFO')
            box.label(text="(the checkbox and settings alone add no node group)")
            if any(n.bl_idname == "ShaderNodeBsdfPrincipled" for n in getattr(material.node_tree, "nodes", ())):
                box.operator("swiss_sss.convert_principled", icon='DUPLICATE')
            users = api.objects_using(material)
            if len(users) > 1:
                box.label(text="Used by {} objects: setting it up converts all of them".format(len(users)),
                          icon='ERROR')
                box.operator("swiss_sss.setup_material", text="Set Up for All {} Objects".format(len(users)),
                             icon='MATERIAL').allow_shared = True
        if not settings.enabled:
            return
        column = layout.column(align=True)
        plain = api.read_settings(material)
        for layer_key in api.LAYER_KEYS:
            what = api.layer_state(material, layer_key, plain)
            if what != state.OFF:
                icon = {'BAKED': 'CHECKMARK', 'STALE': 'ERROR', 'MISSING': 'CANCEL'}[what]
                column.label(text="{} profile: {}".format(layer_key, what.lower()), icon=icon)
        prepass, reason = api.prepass_details(material, plain, context.scene, panel=True)
        preview = prepass == "DONE" and any(api.preview_quality(ob) for ob in api.objects_using(material))
        column.label(text="Prepass: {}".format({"NONE": "not run (Random Walk preview)", "DONE": "done",
                                                "STALE": "stale"}[prepass] + (" (preview quality)" if preview else "")),
                     icon='CHECKMARK' if prepass == "DONE" else 'INFO')
        if reason:
            column.label(text=reason + ": Update Preview, or Bake Prepass for the final", icon='INFO')
        last = look_dev.last_auto()
        if last is not None and (last[0] in ("refused", "failed") or
                                 (last[0] == "paused" and not context.scene.swiss_sss.auto_preview)):
            column.label(text="Auto Update: " + last[1], icon='ERROR')
        for message in api.warnings_for(material, context.scene):
            column.label(text=message, icon='ERROR')
        row = layout.row(align=True)
        row.operator("swiss_sss.bake_profiles", icon='IMAGE_DATA')
        row.operator("swiss_sss.update_preview", icon='SHADING_RENDERED')
        row.prop(context.scene.swiss_sss, "auto_preview", text="Auto", toggle=True)
        row.prop(settings, "live_preview", toggle=True)
        row = layout.row(align=True)
        for name in ACTION_OPERATORS:
            row.operator("swiss_sss." + name)


class SWISS_SSS_PT_general(_SubPanel, bpy.types.Panel):
    bl_label = "General"

    def draw(self, context):
        settings = context.material.swiss_sss
        layout = self.layout
        layout.use_property_split = True
        layout.prop(settings, "ior")
        layout.prop(settings, "illumination_source")
        row = layout.row()
        row.enabled = settings.illumination_source == 'MANUAL'
        row.prop(settings, "illumination_density")
        layout.prop(settings, "lut_tolerance")
        layout.prop(settings, "auto_tolerance")
        layout.prop(settings, "near_source")
        layout.prop(settings, "thin_parts")
        row = layout.row()
        row.active = settings.thin_parts
        row.prop(settings, "slab_shapes")
        row = layout.row()
        row.active = settings.thin_parts
        row.prop(settings, "thin_auto")
        layout.prop(settings, "oblique_light")
        layout.prop(settings, "see_through")


def _draw_layer(layout, layer, basic):
    layout.use_property_split = True
    layout.active = layer.enabled
    layout.prop(layer, "model")
    layout.prop(layer, "input_mode", expand=True)
    if layer.input_mode == 'ARTIST':
        layout.prop(layer, "scatter_color")
        layout.prop(layer, "scatter_radius")
        layout.prop(layer, "radius_scale")
    else:
        layout.prop(layer, "sigma_a")
        layout.prop(layer, "sigma_s_prime")
        layout.prop(layer, "g")
    layout.prop(layer, "weight")
    if basic:
        layout.prop(layer, "back_weight")
        layout.prop(layer, "single_weight")
    layout.prop(layer, "pre_scatter")


class _LayerPanel(_SubPanel):
    layer_key = "sss1"

    def draw_header(self, context):
        self.layout.prop(getattr(context.material.swiss_sss, self.layer_key), "enabled", text="")

    def draw(self, context):
        _draw_layer(self.layout, getattr(context.material.swiss_sss, self.layer_key), self.layer_key == "sss1")


class SWISS_SSS_PT_sss1(_LayerPanel, bpy.types.Panel):
    bl_label = "Basic Layer (front, back, single)"
    layer_key = "sss1"


class SWISS_SSS_PT_sss2(_LayerPanel, bpy.types.Panel):
    bl_label = "Second Layer"
    layer_key = "sss2"


class SWISS_SSS_PT_sss3(_LayerPanel, bpy.types.Panel):
    bl_label = "Back-Scatter Layer"
    layer_key = "sss3"


class SWISS_SSS_PT_diffuse(_SubPanel, bpy.types.Panel):
    bl_label = "Diffuse"

    def draw(self, context):
        settings = context.material.swiss_sss
        self.layout.use_property_split = True
        self.layout.prop(settings, "diffuse_color")
        self.layout.prop(settings, "diffuse_weight")


class _SpecularPanel(_SubPanel):
    specular_key = "specular1"

    def draw(self, context):
        specular = getattr(context.material.swiss_sss, self.specular_key)
        layout = self.layout
        layout.use_property_split = True
        for name in ("color", "weight", "glossiness", "ior"):
            layout.prop(specular, name)


class SWISS_SSS_PT_specular1(_SpecularPanel, bpy.types.Panel):
    bl_label = "Specular 1"
    specular_key = "specular1"


class SWISS_SSS_PT_specular2(_SpecularPanel, bpy.types.Panel):
    bl_label = "Specular 2"
    specular_key = "specular2"


class SWISS_SSS_PT_render(bpy.types.Panel):
    """Properties > Render > S(wi)SS: what renders outside the S(wi)SS commands do."""
    bl_label = "S(wi)SS"
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    bl_context = "render"
    bl_options = {'DEFAULT_CLOSED'}

    @classmethod
    def poll(cls, context):
        return context.engine == 'CYCLES' and getattr(context, "scene", None) is not None

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        settings = context.scene.swiss_sss
        layout.prop(settings, "plain_renders")
        layout.prop(settings, "prepass_samples")
        layout.prop(settings, "auto_preview")
        layout.prop(settings, "exact_specular")
        layout.prop(settings, "light_group_passes")
        column = layout.column(align=True)
        column.operator("swiss_sss.render_image", icon='RENDER_STILL')
        column.operator("swiss_sss.render", icon='RENDER_ANIMATION')
        last = next((entry for entry in reversed(render_guard.history) if entry[1] != "shown in the UI"), None)
        if last is not None and last[1] in ("stale in the UI", "failed"):
            layout.label(text="Last render, frame {}: stale SSS (see the console)".format(last[0]), icon='ERROR')


def draw_render_menu(menu, _context):
    """Topbar > Render: the S(wi)SS entries below Blender's own."""
    layout = menu.layout
    layout.separator()
    layout.operator("swiss_sss.render_image", icon='RENDER_STILL')
    layout.operator("swiss_sss.render", icon='RENDER_ANIMATION')


def draw_object_apply_menu(menu, _context):
    """3D Viewport > Object > Apply: S(wi)SS Make Instances Real below Blender's own entries."""
    menu.layout.separator()
    menu.layout.operator("swiss_sss.make_instances_real")


CLASSES = (SWISS_SSS_MT_presets, SWISS_SSS_PT_material, SWISS_SSS_PT_general, SWISS_SSS_PT_sss1,
           SWISS_SSS_PT_sss2, SWISS_SSS_PT_sss3, SWISS_SSS_PT_diffuse, SWISS_SSS_PT_specular1,
           SWISS_SSS_PT_specular2, SWISS_SSS_PT_render)
