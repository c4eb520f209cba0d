"""The exceptions of S(wi)SS, defined once. Callers catch the type, never match message text.

Every one is raised *before* anything changes: the user's material, scene and files are as they
were when it reaches the caller, and its message says what was refused and how to fix it.
"""


class SwissSSSError(ValueError):
    """A request S(wi)SS refuses; the message says why. Nothing was changed."""


class SharedMaterialError(SwissSSSError):
    """Converting a material that several objects use (``allow_shared`` was not given)."""

    def __init__(self, message, material_name="", users=()):
        super().__init__(message)
        self.material_name = material_name
        self.users = tuple(users)


class LinkedDataError(SwissSSSError):
    """A datablock linked from a library: read-only here."""


class ExrError(ValueError):
    """A file that is not a readable S(wi)SS (multilayer) EXR; the message says why."""


class GradeError(ValueError):
    """A bad grade for the regrade tool (unknown component, bad number); the message says why."""


class UsageError(ValueError):
    """Bad command-line input or output folder for a batch job; the message says why."""


class BatchError(RuntimeError):
    """A batch job that cannot start (bad output folder, no frames); the message says why."""


class OutputFolderError(BatchError):
    """An output folder that is empty, relative where it must not be, or not writable."""
