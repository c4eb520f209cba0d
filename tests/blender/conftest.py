"""Fixtures for the tests that run the real ``bpy`` module (Blender 4.5 and 5.3 from PyPI).

* ``BLENDER_USER_RESOURCES`` points at a fresh temporary folder *before* ``import bpy``
  (BLENDER_NOTES P5), so a test run never reads or writes the developer's Blender settings.
* Without ``bpy`` every test module here is reported as skipped, without being imported.
* ``swiss_sss`` (session): the extension enabled from the working tree exactly as Blender loads an
  installed one (``tools/_extension.py``: a development repository whose folder holds
  ``swiss_sss -> <repository root>``), as ``bl_ext.swiss_sss_dev.swiss_sss``. Yields the add-on module.
* ``clean_scene`` (every test): loads the factory startup scene before the test, which keeps the
  enabled extension (``read_factory_settings`` would drop it); saves the ``.blend`` of a failed
  test to ``FAILED_BLEND_DIR`` (``$SWISS_SSS_FAILED_BLENDS`` or the temp folder, per version).
* At the end of the session, and again at interpreter exit, any handler whose code lives in this
  repository is removed: bpy 4.5 hangs at exit while a Python handler is registered (P1). Only our
  own handlers are removed; Cycles' must stay.
"""
import atexit
import os
import shutil
import sys
import tempfile
import warnings

import pytest

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(REPO_ROOT, "tools"))
import _extension  # noqa: E402  (tools/_extension.py: the working tree as an extension, for tests and tools)

EXTENSION_ID = _extension.EXTENSION_ID
DEV_REPO_MODULE = "swiss_sss_dev"
ADDON_MODULE = "bl_ext.{}.{}".format(DEV_REPO_MODULE, EXTENSION_ID)

_TEMP_ROOT = tempfile.mkdtemp(prefix="swiss_sss_bpy_tests_")
USER_RESOURCES = os.path.join(_TEMP_ROOT, "user_resources")
os.makedirs(USER_RESOURCES)
_BPY_WAS_IMPORTED = "bpy" in sys.modules
os.environ["BLENDER_USER_RESOURCES"] = USER_RESOURCES

try:
    import bpy
except ImportError as error:
    bpy = None
    BPY_MISSING = "bpy is not importable ({}): tests/blender skipped".format(error)
else:
    BPY_MISSING = None


class _ModuleWithoutBpy(pytest.Module):
    """A test module in this folder, reported as skipped instead of imported (it imports bpy)."""

    def collect(self):
        pytest.skip(BPY_MISSING, allow_module_level=True)


def pytest_pycollect_makemodule(module_path, parent):
    if BPY_MISSING and module_path.name != "__init__.py":
        return _ModuleWithoutBpy.from_parent(parent, path=module_path)
    return None


# SWISS_SSS_FAILED_BLENDS chooses the folder (e.g. for CI artefacts); one sub-folder per Blender.
FAILED_BLEND_DIR = os.path.join(
    os.environ.get("SWISS_SSS_FAILED_BLENDS") or os.path.join(tempfile.gettempdir(), "swiss_sss_failed_blends"),
    "bpy-" + ("none" if bpy is None else bpy.app.version_string.split()[0]))


def pytest_report_header(config):
    if BPY_MISSING:
        return BPY_MISSING
    lines = ["bpy {} (Python {}), BLENDER_USER_RESOURCES={}".format(
        bpy.app.version_string, sys.version.split()[0], USER_RESOURCES)]
    if _BPY_WAS_IMPORTED:
        lines.append("warning: bpy was imported before tests/blender/conftest.py; "
                     "BLENDER_USER_RESOURCES may not apply")
    return lines


def _code_files(callback):
    """Source files of a handler (a function, bound method, functools.partial or callable)."""
    target = callback
    for attribute in ("func", "__func__"):
        target = getattr(target, attribute, target)
    code = getattr(target, "__code__", None) or getattr(getattr(target, "__call__", None), "__code__", None)
    return [os.path.realpath(code.co_filename)] if code is not None else []


def _in_our_sources(path):
    """True for a file of the checkout itself: not in .venv (Blender's own add-ons live there), not
    in any other dot-folder, dist/ or an installed package."""
    relative = os.path.relpath(path, os.path.realpath(REPO_ROOT))
    parts = relative.split(os.sep)
    return not (relative.startswith("..") or parts[0].startswith(".") or parts[0] == "dist"
                or "site-packages" in parts)


def is_ours(callback):
    """True for a handler defined in this repository (the extension or a test)."""
    module = getattr(callback, "__module__", "") or ""
    return (module.startswith("bl_ext.") and module.split(".")[2:3] == [EXTENSION_ID]) or any(
        _in_our_sources(path) for path in _code_files(callback))


def our_handlers():
    """{handler list name: [our callbacks]} over every list in bpy.app.handlers."""
    found = {}
    for name in dir(bpy.app.handlers):
        handlers = getattr(bpy.app.handlers, name)
        if isinstance(handlers, list):
            ours = [h for h in handlers if is_ours(h)]
            if ours:
                found[name] = ours
    return found


def remove_our_handlers():
    """Remove our handlers from bpy.app.handlers (never anyone else's); return what was removed."""
    if bpy is None:
        return {}
    found = our_handlers()
    for name, callbacks in found.items():
        handlers = getattr(bpy.app.handlers, name)
        for callback in callbacks:
            while callback in handlers:
                handlers.remove(callback)
    return found


atexit.register(remove_our_handlers)


def _raise(error):
    raise error


@pytest.fixture(scope="session")
def swiss_sss():
    """The extension, enabled from the working tree as ``bl_ext.swiss_sss_dev.swiss_sss``."""
    enabled = _extension.enable(bpy, DEV_REPO_MODULE, os.path.join(_TEMP_ROOT, "dev_repo"), handle_error=_raise)
    assert enabled.package == ADDON_MODULE
    try:
        yield sys.modules[ADDON_MODULE]
    finally:
        _extension.disable(bpy, enabled, handle_error=_raise)
        left = remove_our_handlers()
        if left:
            warnings.warn("handlers left after disabling the extension (removed): {}".format(
                {name: [getattr(h, "__qualname__", repr(h)) for h in hs] for name, hs in left.items()}))


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    setattr(item, "swiss_sss_report_" + report.when, report)


def _failed(item):
    return any(getattr(getattr(item, "swiss_sss_report_" + when, None), "failed", False)
               for when in ("setup", "call"))


@pytest.fixture(autouse=True)
def clean_scene(request):
    """Start each test from the factory startup scene, with nothing kept from an earlier test's
    prepasses (swiss_sss_addon.prepass.clear_caches: a test of a failing gather must reach it); keep
    the .blend of a failed test."""
    bpy.ops.wm.read_homefile(use_factory_startup=True)
    prepass = sys.modules.get(ADDON_MODULE + ".swiss_sss_addon.prepass")
    if prepass is not None:
        prepass.clear_caches()
    yield
    if _failed(request.node):
        os.makedirs(FAILED_BLEND_DIR, exist_ok=True)
        name = "".join(c if c.isalnum() or c in "-_." else "_" for c in request.node.nodeid)
        path = os.path.join(FAILED_BLEND_DIR, name + ".blend")
        try:
            bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
            print("\nsaved the failed test's scene: " + path)
        except RuntimeError as error:
            print("\ncould not save the failed test's scene: {}".format(error))


def pytest_sessionfinish(session, exitstatus):
    remove_our_handlers()
    shutil.rmtree(_TEMP_ROOT, ignore_errors=True)
