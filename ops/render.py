"""Operators ``swiss_sss.render`` (frames with the per-frame prepass; a thin wrapper over batch) and
``swiss_sss.render_image`` (the prepass, then Blender's own Render Image: F12 with current results)."""
import os

import bpy
from bpy.props import BoolProperty, IntProperty, StringProperty

from ..core import output
from ..core.errors import BatchError
from ..swiss_sss_addon import load_api
from ..swiss_sss_addon.compat import BLEND_RELATIVE_PATH
from .reporting import ReportingOperator


class SWISS_SSS_OT_render(ReportingOperator, bpy.types.Operator):
    """Render a frame or a frame range with the S(wi)SS prepass per frame (multilayer EXR, beauty, components)"""

    bl_idname = "swiss_sss.render"
    bl_label = "Render S(wi)SS Frames"
    bl_options = {'REGISTER'}

    output_dir: StringProperty(name="Output Folder", subtype='DIR_PATH', default="//swiss_sss_render",
                               options=BLEND_RELATIVE_PATH,
                               description="Where the EXRs go; // is the saved .blend's folder "
                                           "(an unsaved file needs an absolute folder)")
    # SKIP_SAVE: the dialog starts from the scene's current range each time.
    frame_start: IntProperty(name="Start", default=-1, options={'SKIP_SAVE'},
                             description="First frame (-1: the scene's)")
    frame_end: IntProperty(name="End", default=-1, options={'SKIP_SAVE'},
                           description="Last frame (-1: the scene's; = start for one frame)")
    overwrite: BoolProperty(name="Overwrite", default=False, description="Render frames whose files exist")
    use_prepass: BoolProperty(name="Prepass", default=True, description="Run the prepass before each frame")
    setup: BoolProperty(name="Set Up Passes and Compositor", default=True,
                        description="Run Set Up S(wi)SS Passes and Build S(wi)SS Compositor first")

    @classmethod
    def poll(cls, context):
        return getattr(context, "scene", None) is not None

    def invoke(self, context, event):
        """With a window: a dialog (frames, folder, options) before anything renders; the frames
        start as the scene's range. Headless (no window, background): execute as called."""
        if context.window is None or bpy.app.background:
            return self.execute(context)
        scene = context.scene
        if self.frame_start < 0:
            self.frame_start = scene.frame_start
            if self.frame_end < 0:
                self.frame_end = scene.frame_end
        return context.window_manager.invoke_props_dialog(self, width=360, title=self.bl_label,
                                                          confirm_text="Render")

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "output_dir")
        if not os.path.isabs(bpy.path.abspath(self.output_dir)):
            layout.label(text="Save the file first, or choose an absolute folder", icon='ERROR')
        row = layout.row(align=True)
        row.prop(self, "frame_start")
        row.prop(self, "frame_end")
        for name in ("overwrite", "use_prepass", "setup"):
            layout.prop(self, name)

    def execute(self, context):
        scene = context.scene
        if min(self.frame_start, self.frame_end) < -1:
            return self.refuse("bad frame range: Start and End take frames >= 0, or -1 for the scene's range "
                               "(got {} to {})".format(self.frame_start, self.frame_end))
        start = scene.frame_start if self.frame_start < 0 else self.frame_start
        end = (scene.frame_end if self.frame_start < 0 else start) if self.frame_end < 0 else self.frame_end
        if end < start:
            return self.refuse("bad frame range: {} comes after {}".format(start, end))
        typed = self.output_dir.strip()
        try:
            output_dir = output.check_output_dir(bpy.path.abspath(typed) if typed else None,
                                                 unsaved_file=not bpy.data.filepath, as_typed=self.output_dir)
            report = load_api().render_frames(scene, range(start, end + 1), output_dir, overwrite=self.overwrite,
                                              prepass=self.use_prepass, setup=self.setup,
                                              log=lambda message: print(message, flush=True))
        except BatchError as error:
            return self.refuse(error)
        if report["failed"]:
            return self.refuse("frames failed: " + "; ".join(
                "{}: {}".format(f, m) for f, m in sorted(report["failed"].items())))
        return self.done("{} frames rendered, {} skipped".format(len(report["rendered"]), len(report["skipped"])))


class SWISS_SSS_OT_render_image(ReportingOperator, bpy.types.Operator):
    """Run the S(wi)SS prepass for the current frame, then Render Image (F12): the render shows this frame's SSS"""

    bl_idname = "swiss_sss.render_image"
    bl_label = "S(wi)SS Prepass + Render Image"
    bl_options = {'REGISTER'}

    @classmethod
    def poll(cls, context):
        return getattr(context, "scene", None) is not None

    def execute(self, context):
        scene = context.scene
        api = load_api()
        if api.scene_materials(scene):
            try:
                report = api.bake_scene(scene, samples=scene.swiss_sss.prepass_samples, use_cache=True)
            except self.REFUSALS as error:
                return self.refuse(error)
            for message in report["warnings"]:
                self.report({'WARNING'}, message)
        if context.window is not None and not bpy.app.background:
            return bpy.ops.render.render('INVOKE_DEFAULT')
        return bpy.ops.render.render(write_still=bool(scene.render.filepath))


CLASSES = (SWISS_SSS_OT_render, SWISS_SSS_OT_render_image)
