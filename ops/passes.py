"""Operators ``swiss_sss.setup_passes`` and ``swiss_sss.build_compositor``: thin wrappers."""
import bpy
from bpy.props import StringProperty

from ..core.errors import OutputFolderError
from ..swiss_sss_addon import load_api
from ..swiss_sss_addon.compat import BLEND_RELATIVE_PATH
from .reporting import ReportingOperator


class SWISS_SSS_OT_setup_passes(bpy.types.Operator):
    """Add the S(wi)SS AOVs and the Cycles passes the scene's S(wi)SS materials need (never disables any)"""

    bl_idname = "swiss_sss.setup_passes"
    bl_label = "Set Up S(wi)SS Passes"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return getattr(context, "scene", None) is not None

    def execute(self, context):
        report = load_api().setup_passes(context.scene)
        if not report["components"]:
            self.report({'WARNING'}, "no S(wi)SS material is used in this scene: nothing to set up")
            return {'FINISHED'}
        self.report({'INFO'}, "S(wi)SS passes: {} enabled, {} AOVs added".format(
            len(report["passes_enabled"]), len(report["aovs_added"])))
        return {'FINISHED'}


class SWISS_SSS_OT_build_compositor(ReportingOperator, bpy.types.Operator):
    """Build the "S(wi)SS Recombine" compositor group and wire it to the output and a multilayer File Output"""

    bl_idname = "swiss_sss.build_compositor"
    bl_label = "Build S(wi)SS Compositor"
    bl_options = {'REGISTER', 'UNDO'}

    file_output_dir: StringProperty(name="Components Folder", subtype='DIR_PATH', default="",
                                    options=BLEND_RELATIVE_PATH,
                                    description="Where the File Output writes the components EXR "
                                                "(empty: keep the current folder, or //swiss_sss_components)")

    @classmethod
    def poll(cls, context):
        return getattr(context, "scene", None) is not None

    REFUSALS = (OutputFolderError,)

    def execute(self, context):
        try:
            report = load_api().build_compositor(context.scene, view_layer=context.view_layer,
                                                file_output_dir=self.file_output_dir or None)
        except self.REFUSALS as error:
            return self.refuse(error)
        message = "compositor group {!r} wired".format(report["group"])
        if "Combined" in report["missing"]:
            self.report({'WARNING'}, message + "; the view layer renders no Combined pass")
        elif report["missing"]:
            self.report({'INFO'}, message + "; not rendered, black: {} (Set Up S(wi)SS Passes adds what the "
                        "materials use)".format(", ".join(report["missing"])))
        else:
            self.report({'INFO'}, message)
        return {'FINISHED'}


CLASSES = (SWISS_SSS_OT_setup_passes, SWISS_SSS_OT_build_compositor)
