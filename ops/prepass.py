"""``bpy.ops.swiss_sss.bake_prepass``: the illumination-map prepass for the current frame.

A thin wrapper over ``swiss_sss_addon.prepass.PrepassJob`` (through the API). From the UI it runs modally, one step per timer
tick, with the window manager's progress bar and console lines; Esc cancels and leaves the scene as
it was. Headless (scripts, farms) ``execute`` runs every step at once.
"""
import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty, StringProperty

from ..core.contract import DEFAULT_BAKE_SAMPLES, MAX_BAKE_SAMPLES
from ..swiss_sss_addon import load_api
from ..swiss_sss_addon.compat import BLEND_RELATIVE_PATH
from .reporting import ReportingOperator


class SWISS_SSS_OT_bake_prepass(ReportingOperator, bpy.types.Operator):
    """Illumination-map prepass for the current frame: samples, Cycles irradiance, front/back, gather"""

    bl_idname = "swiss_sss.bake_prepass"
    bl_label = "Bake Prepass"
    bl_options = {'REGISTER'}

    scope: EnumProperty(name="Objects", default='ALL',
                        items=(('ALL', "All", "Every object of the view layer using an S(wi)SS material"),
                               ('SELECTED', "Selected", "Only the selected objects using an S(wi)SS material")))
    samples: IntProperty(name="Bake Samples", default=DEFAULT_BAKE_SAMPLES, min=1, soft_max=256, max=MAX_BAKE_SAMPLES,
                         description="Cycles samples of the irradiance bake")
    use_cache: BoolProperty(name="Use Cache", default=False,
                            description="Reuse this frame's cached OpenEXR results when their inputs match")
    cache_dir: StringProperty(name="Cache Folder", subtype='DIR_PATH', default="", options=BLEND_RELATIVE_PATH,
                              description="Where the per-frame OpenEXR caches go (empty: //swiss_sss_cache)")

    _timer = None
    _job = None
    _steps = None

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def _make_job(self, context):
        return load_api().PrepassJob(context, selected_only=self.scope == 'SELECTED', samples=self.samples,
                                  use_cache=self.use_cache, cache_dir=self.cache_dir or None)

    def _finished(self, report):
        objects = report["objects"]
        for message in report["warnings"]:
            self.report({'WARNING'}, message)
        self.report({'INFO'}, "S(wi)SS prepass: {} object{} done".format(len(objects), "" if len(objects) == 1 else "s"))

    def execute(self, context):
        try:
            report = load_api().bake_prepass(context, selected_only=self.scope == 'SELECTED', samples=self.samples,
                                             use_cache=self.use_cache, cache_dir=self.cache_dir or None)
        except self.REFUSALS as error:
            return self.refuse(error)
        self._finished(report)
        return {'FINISHED'}

    def invoke(self, context, event):
        if context.window_manager is None or context.window is None:
            return self.execute(context)
        # Objects whose prepass sees another view layer than the context's: one job per view
        # layer, each inside its own context override, so not modal (bake_prepass runs them).
        if load_api().view_layer_jobs(context, selected_only=self.scope == 'SELECTED') is not None:
            return self.execute(context)
        try:
            self._job = self._make_job(context)
        except self.REFUSALS as error:
            return self.refuse(error)
        self._steps = self._job.steps()
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(0.05, window=context.window)
        wm.modal_handler_add(self)
        return {'RUNNING_MODAL'}

    def _end(self, context):
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()

    def modal(self, context, event):
        api = load_api()
        if event.type == 'ESC':
            self._steps.close()        # runs the job's cleanup: the scene is as it was
            self._end(context)
            self.report({'WARNING'}, "S(wi)SS prepass cancelled; nothing was changed")
            api.prepass_log("cancelled by the user")
            return {'CANCELLED'}
        if event.type != 'TIMER':
            return {'PASS_THROUGH'}
        try:
            fraction, message = next(self._steps)
        except StopIteration:
            self._end(context)
            self._finished(self._job.report)
            return {'FINISHED'}
        except self.REFUSALS as error:
            self._end(context)
            return self.refuse(error)
        except Exception as error:  # an unforeseen failure: the job cleaned up; say so instead of a traceback
            self._end(context)
            return self.refuse("S(wi)SS prepass failed: {}".format(error))
        context.window_manager.progress_update(int(100 * fraction))
        api.prepass_log("{:3.0f}% {}".format(100 * fraction, message))
        return {'RUNNING_MODAL'}

    def cancel(self, context):
        if self._steps is not None:
            self._steps.close()
        self._end(context)


class SWISS_SSS_OT_update_preview(ReportingOperator, bpy.types.Operator):
    """Bring stale S(wi)SS results up to date at preview quality (fewer samples, the same passes as the final)"""

    bl_idname = "swiss_sss.update_preview"
    bl_label = "Update Preview"
    bl_options = {'REGISTER'}

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def execute(self, context):
        try:
            report = load_api().update_preview(context)
        except self.REFUSALS as error:
            return self.refuse(error)
        for message in report["warnings"]:
            self.report({'WARNING'}, message)
        updated = report["updated"]
        self.report({'INFO'}, "S(wi)SS preview: {}".format(
            "{} updated".format(", ".join(updated)) if updated else "every result is current"))
        return {'FINISHED'}


class SWISS_SSS_OT_make_instances_real(ReportingOperator, bpy.types.Operator):
    """Replace the instances of S(wi)SS objects by linked duplicates, so the prepass gives each its own illumination"""

    bl_idname = "swiss_sss.make_instances_real"
    bl_label = "S(wi)SS Make Instances Real"
    bl_options = {'REGISTER', 'UNDO'}

    scope: EnumProperty(name="Instancers", items=(('ALL', "All", "Every instancer of an S(wi)SS object"),
                                                  ('SELECTED', "Selected", "The selected instancers")),
                        default='ALL')

    @classmethod
    def poll(cls, context):
        return getattr(context, "scene", None) is not None and getattr(context, "view_layer", None) is not None

    def execute(self, context):
        api = load_api()
        try:
            instancers = None if self.scope == 'ALL' else list(context.selected_objects)
            made = api.make_instances_real(context.scene, context.view_layer, instancers, context=context)
        except self.REFUSALS as error:
            return self.refuse(error)
        if not made:
            return self.done("no instances of S(wi)SS objects to make real", 'WARNING')
        return self.done("made {} object{} real ({}); run the prepass".format(
            sum(made.values()), "" if sum(made.values()) == 1 else "s", ", ".join(sorted(made))))


CLASSES = (SWISS_SSS_OT_bake_prepass, SWISS_SSS_OT_update_preview, SWISS_SSS_OT_make_instances_real)
