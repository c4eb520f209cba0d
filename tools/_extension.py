#!/usr/bin/env python3
"""Enable this working tree as a Blender extension, exactly as Blender loads an installed one.

A development repository is a folder that holds ``swiss_sss -> <repository root>``; registered
with ``preferences.extensions.repos`` under a module name (e.g. ``swiss_demo``), the extension
loads as ``bl_ext.swiss_demo.swiss_sss`` (BLENDER_NOTES §1c, method C), so the checkout may have
any folder name. Used by the bpy tests (tests/blender/conftest.py), the demo, the benchmarks and
the parameter-docs generator.

    handle = enable(bpy, "swiss_demo")          # -> handle.package == "bl_ext.swiss_demo.swiss_sss"
    ...
    disable(bpy, handle)                         # add-on disabled (our handlers go), repository removed (4.5+)

Run as `tools/_extension.py`, it checks that this checkout loads: it enables it, prints the
package name and disables it again (exit 1 when it does not enable).
"""
import hashlib
import os
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXTENSION_ID = "swiss_sss"


class Enabled:
    """What ``enable`` set up: the add-on's package name, its repository and the repository folder."""

    def __init__(self, package, repo, repo_dir):
        self.package, self.repo, self.repo_dir = package, repo, repo_dir


def stable_repo_dir(name):
    """A fixed folder per checkout and user: numba's on-disk JIT cache is keyed by the source files'
    paths, so a new temporary path every run recompiles every kernel (measured: ~15 s)."""
    uid = os.getuid() if hasattr(os, "getuid") else 0
    return os.path.join(tempfile.gettempdir(), "{}_repo_{}_{}".format(
        name, uid, hashlib.sha1(ROOT.encode()).hexdigest()[:10]))


def enable(bpy, repo_module, repo_dir=None, handle_error=None):
    """Link the working tree into ``repo_dir`` (a new temporary folder when None), register the
    repository as ``repo_module`` and enable the extension; RuntimeError when it does not enable."""
    import addon_utils  # Blender's module: only importable once bpy is
    repo_dir = repo_dir or tempfile.mkdtemp(prefix=repo_module + "_repo_")
    os.makedirs(repo_dir, exist_ok=True)
    link = os.path.join(repo_dir, EXTENSION_ID)
    if not (os.path.islink(link) and os.path.realpath(link) == os.path.realpath(ROOT)):
        if os.path.lexists(link):
            os.remove(link)
        os.symlink(ROOT, link, target_is_directory=True)
    repo = bpy.context.preferences.extensions.repos.new(name=repo_module, module=repo_module,
                                                        custom_directory=repo_dir, source='USER')
    package = "bl_ext.{}.{}".format(repo_module, EXTENSION_ID)
    options = {"handle_error": handle_error} if handle_error is not None else {}
    if addon_utils.enable(package, default_set=True, **options) is None:
        bpy.context.preferences.extensions.repos.remove(repo)
        raise RuntimeError("could not enable the S(wi)SS extension from " + ROOT)
    return Enabled(package, repo, repo_dir)


def disable(bpy, enabled, handle_error=None):
    """Disable the add-on (its unregister removes our handlers: bpy 4.5 hangs at exit otherwise,
    BLENDER_NOTES P1) and remove its repository."""
    import addon_utils  # Blender's module: only importable once bpy is
    options = {"handle_error": handle_error} if handle_error is not None else {}
    try:
        addon_utils.disable(enabled.package, default_set=True, **options)
    finally:
        # Removing the repository disables its add-ons again: Blender prints "not enabled", harmless.
        # Below 4.5 a repository removed (or disabled) makes the process crash at exit (SIGSEGV,
        # measured on bpy 4.2.23, BLENDER_NOTES P14): it stays registered there, in this process's
        # preferences only (the bpy module does not save them).
        if tuple(bpy.app.version) >= (4, 5, 0):
            bpy.context.preferences.extensions.repos.remove(enabled.repo)


if __name__ == "__main__":  # started as written (tools/_extension.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")
    import bpy
    try:
        handle = enable(bpy, "swiss_check")
    except RuntimeError as error:
        sys.exit("_extension: {}".format(error))
    print("enabled {} from {} (Blender {})".format(handle.package, ROOT, bpy.app.version_string))
    disable(bpy, handle)
