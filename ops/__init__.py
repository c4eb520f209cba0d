"""Operators ``bpy.ops.swiss_sss.*``: thin wrappers over ``swiss_sss_addon.api``, one module per area.

* ``material``  set up, apply a preset, configure, bake profiles
* ``prepass``   the illumination-map prepass (modal with progress and Esc in the UI)
* ``passes``    set up the render passes, build the compositor
* ``render``    render frames with the per-frame prepass
* ``reporting`` the mixin every operator shares (report a refusal, cancel)
"""
from . import material, passes, prepass, render

CLASSES = material.CLASSES + passes.CLASSES + prepass.CLASSES + render.CLASSES
