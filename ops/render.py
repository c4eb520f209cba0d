"""Operator ``swiss_sss.render``: frames with the per-frame prepass; a thin wrapper over batch."""
import bpy
from bpy.props import BoolProperty, IntProperty, StringProperty


class SWISS_SSS_OT_render(bpy.types.Operator):
    """Render a frame or a frame range with the S(wi)SS prepass per frame (multilayer EXR, beauty, components)"""

    bl_idname = "swiss_sss.render"
    bl_label = "Render S(wi)SS Frames"
    bl_options = {'REGISTER'}

    output_dir: StringProperty(name="Output Folder", subtype='DIR_PATH', default="//swiss_sss_render")
    frame_start: IntProperty(name="Start", default=-1, description="First frame (-1: the scene's)")
    frame_end: IntProperty(name="End", default=-1, description="Last frame (-1: the scene's; = start for one frame)")
    overwrite: BoolProperty(name="Overwrite", default=False, description="Render frames whose files exist")
    use_prepass: BoolProperty(name="Prepass", default=True, description="Run the prepass before each frame")
    setup: BoolProperty(name="Set Up Passes and Compositor", default=True)

    @classmethod
    def poll(cls, context):
        return getattr(context, "scene", None) is not None

    def execute(self, context):
        from ..swiss_sss_addon import batch
        scene = context.scene
        start = scene.frame_start if self.frame_start < 0 else self.frame_start
        end = (scene.frame_end if self.frame_start < 0 else start) if self.frame_end < 0 else self.frame_end
        if end < start:
            self.report({'ERROR'}, "bad frame range: {} comes after {}".format(start, end))
            return {'CANCELLED'}
        try:
            report = batch.render_frames(scene, range(start, end + 1), bpy.path.abspath(self.output_dir),
                                         overwrite=self.overwrite, prepass=self.use_prepass, setup=self.setup,
                                         log=lambda message: print(message, flush=True))
        except batch.BatchError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        if report["failed"]:
            self.report({'ERROR'}, "frames failed: " + "; ".join(
                "{}: {}".format(f, m) for f, m in sorted(report["failed"].items())))
            return {'CANCELLED'}
        self.report({'INFO'}, "{} frames rendered, {} skipped".format(len(report["rendered"]),
                                                                      len(report["skipped"])))
        return {'FINISHED'}


CLASSES = (SWISS_SSS_OT_render,)
