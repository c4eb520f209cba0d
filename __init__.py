"""S(wi)SS for Blender: multi-layer subsurface scattering for Cycles.

This file is the extension's entry point and nothing else: Blender imports it as
``bl_ext.<repository>.swiss_sss`` and calls ``register()`` / ``unregister()``. Importing it does
no Blender work, so the bpy-free packages beside it (``profiles``) stay importable and testable
without Blender. All registration lives in ``swiss_sss_addon.registration``.
"""


def register():
    from .swiss_sss_addon import registration
    registration.register()


def unregister():
    from .swiss_sss_addon import registration
    registration.unregister()
