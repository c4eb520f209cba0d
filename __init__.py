"""S(wi)SS for Blender: multi-layer subsurface scattering for Cycles.

This file is the extension's entry point and nothing else: Blender imports it as
``bl_ext.<repository>.swiss_sss`` and calls ``register()`` / ``unregister()``. Importing it does
no Blender work, so the bpy-free packages beside it (``profiles``, ``core``) stay importable and
testable without Blender. All registration lives in ``registration.py`` (docs/architecture.md).
"""


def register():
    from . import registration  # lazy: importing the package must not need bpy
    registration.register()


def unregister():
    from . import registration  # lazy: importing the package must not need bpy
    registration.unregister()
