"""The Blender side of S(wi)SS: bpy adapters over the bpy-free ``core`` and ``profiles``.

Nothing runs at import time. ``api`` is the Python API (what the operators wrap); the other
modules each adapt one concept to bpy (docs/architecture.md). Registration is the entry layer
above this package (the root ``registration.py``).
"""


def load_api():
    """The ``api`` module, imported on first use.

    Operators and panels are registered when Blender starts; the API pulls in numpy, numba and the
    physics (about 0.8 s), so they import it the first time they run or draw, through here.
    """
    from . import api  # lazy: see the docstring (Blender start-up time)
    return api
