"""Blender-side core of S(wi)SS: settings, node-group generator, LUT images, version compatibility.

Nothing here runs at import time; ``registration.register()`` is called by the extension's root
``__init__.py``. The plain functions in ``api`` are the Python API that the operators wrap.
"""
