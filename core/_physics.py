"""The physics package ``profiles`` (the layer below core), imported once for every core module.

Inside the extension it is the sibling package (``bl_ext.<repo>.swiss_sss.profiles``); with the
repository root on ``sys.path`` (plain Python: tests, tools, ``python -m core.regrade``) ``core``
is a top-level package, so the relative import fails and the top-level ``profiles`` is the same code.
``profiles.gather``, ``profiles.oblique``, ``profiles.preview_fit``, ``profiles.raycast`` and ``profiles.slab`` are
submodules its ``__init__`` does not load.
"""
try:
    from .. import profiles
    from ..profiles import gather, oblique, preview_fit, raycast, slab
except ImportError:  # core imported as a top-level package: no parent package to import from
    import profiles
    from profiles import gather, oblique, preview_fit, raycast, slab

__all__ = ["profiles", "gather", "oblique", "preview_fit", "raycast", "slab"]
