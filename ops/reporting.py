"""What every S(wi)SS operator shares: report a refusal and cancel (the user's data is unchanged)."""
from ..core.errors import SwissSSSError


class ReportingOperator:
    """Mixin for ``bpy.types.Operator`` subclasses that wrap a plain function.

    ``refuse(error)`` reports the message as an ERROR (Blender shows it; headless calls raise it as
    RuntimeError) and returns {'CANCELLED'}. ``REFUSALS`` are the exception types the plain
    functions raise when they refuse a request before changing anything; ``HINTS`` maps a refusal
    type to what this operator's user can do about it (appended to the message).
    """

    REFUSALS = (SwissSSSError,)
    HINTS = {}

    def refuse(self, error):
        hint = next((text for kind, text in self.HINTS.items() if isinstance(error, kind)), "")
        self.report({'ERROR'}, str(error) + hint)
        return {'CANCELLED'}

    def done(self, message, level='INFO'):
        self.report({level}, message)
        return {'FINISHED'}
