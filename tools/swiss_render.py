#!/usr/bin/env python3
"""S(wi)SS batch render entry point, for a real Blender and for the bpy module.

    blender -b shot.blend --python-exit-code 1 -P tools/swiss_render.py -- --out DIR --frames 1-3 [--overwrite] [--no-prepass]
    python -m tools.swiss_render shot.blend --out DIR --frames 1-3          (bpy module, repository root)
    python tools/swiss_render.py shot.blend --out DIR --frames 1-3

Uses the extension when Blender already has it enabled (``bl_ext.<repo>.swiss_sss``); otherwise it
loads this working tree as the package ``swiss_sss_worktree``, registers it for the job and
unregisters it after (no preferences are changed). Options: swiss_sss_addon/cli.py, docs/batch.md.
Exit status 0 / 1 (a frame failed, or the job could not run) / 2 (bad arguments), also under a real
Blender.
"""
import importlib
import importlib.util
import os
import sys

if __name__ == "__main__":  # started as written (tools/swiss_render.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WORKTREE_PACKAGE = "swiss_sss_worktree"


def _enabled_extension():
    for name, module in list(sys.modules.items()):
        if name.startswith("bl_ext.") and name.endswith(".swiss_sss") and hasattr(module, "register"):
            return module
    return None


def _worktree_package():
    if WORKTREE_PACKAGE in sys.modules:
        return sys.modules[WORKTREE_PACKAGE]
    spec = importlib.util.spec_from_file_location(WORKTREE_PACKAGE, os.path.join(ROOT, "__init__.py"),
                                                  submodule_search_locations=[ROOT])
    module = importlib.util.module_from_spec(spec)
    sys.modules[WORKTREE_PACKAGE] = module
    spec.loader.exec_module(module)
    return module


def main(argv=None):
    package = _enabled_extension()
    register = package is None
    package = package or _worktree_package()
    cli = importlib.import_module(package.__name__ + ".swiss_sss_addon.cli")

    def prepare():
        if not register:
            return None
        package.register()
        return package.unregister

    return cli.main(argv, prepare=prepare)


if __name__ == "__main__":
    sys.exit(main())
