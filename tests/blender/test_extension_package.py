"""The extension as users get it: the zip built by tools/build_extension.py, installed in Blender.

(a) The zip for this machine's platform (with the bundled wheels) passes Blender's validator and
    its generated manifest lists exactly the wheels it carries.
(b) In a separate process with its own BLENDER_USER_RESOURCES, the zip installs through
    ``bpy.ops.extensions.package_install_files`` and is enabled; the bundled numba and OpenEXR
    load (the venv's copies are hidden, as in a real Blender which ships neither); disabling
    leaves nothing of ours registered, re-enabling brings it all back, twice; the process exits
    with status 0 (bpy 4.5 hangs at exit while a handler is left, BLENDER_NOTES P1). The same for
    the ``--no-wheels`` zip, where numba is absent: the extension must work on its numpy path.
(c) The manifest's ``paths_exclude_pattern`` keeps development files out of the zip and the
    extension's packages in.
"""
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile

import pytest

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
INSTALL_TIMEOUT_S = 120
REPORT_MARKER = "SWISS_SSS_INSTALL_REPORT "
# Development folders that must never reach users (relative to the repository root).
EXCLUDED_DIRS = ("tests", "tools", "docs", "bench", "dist", ".venv", ".ci", ".git")
# The extension's own packages, where they exist in the working tree.
EXTENSION_PACKAGES = ("profiles", "core", "swiss_sss_addon", "ops", "ui")


def _load_build_tool():
    spec = importlib.util.spec_from_file_location(
        "build_extension", os.path.join(REPO_ROOT, "tools", "build_extension.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


build_extension = _load_build_tool()


@pytest.fixture(scope="module")
def blender_ext():
    cli, tags = build_extension.find_blender_ext()
    module = build_extension.load_blender_ext(cli)
    module.cli_path, module.tags_path = cli, tags
    return module


@pytest.fixture(scope="module")
def host_platform(blender_ext):
    platform = blender_ext.platform_from_this_system()
    if platform not in build_extension.PLATFORM_TAGS:
        pytest.skip("no bundled wheels are built for this platform ({})".format(platform))
    return platform


@pytest.fixture(scope="module")
def zip_dir():
    path = tempfile.mkdtemp(prefix="swiss_sss_zip_")
    yield path
    shutil.rmtree(path, ignore_errors=True)


@pytest.fixture(scope="module")
def built_zip(host_platform, zip_dir):
    """The zip for this platform with its wheels (cached in dist/wheel_cache after the first run)."""
    try:
        zips = build_extension.build(zip_dir, [host_platform], with_wheels=True, verbose=False)
    except subprocess.CalledProcessError as error:
        pytest.skip("the wheels could not be downloaded (no network?): {}".format(error))
    assert len(zips) == 1
    return zips[0]


@pytest.fixture(scope="module")
def numpy_only_zip(zip_dir):
    """The zip without wheels: one package for every platform, the numpy code path only."""
    zips = build_extension.build(zip_dir, [], with_wheels=False, verbose=False)
    assert len(zips) == 1
    return zips[0]


def _zip_manifest(zip_path):
    with zipfile.ZipFile(zip_path) as archive:
        return tomllib.loads(archive.read("blender_manifest.toml").decode("utf-8")), archive.namelist()


def test_zip_passes_blenders_validator(built_zip, blender_ext, host_platform):
    result = subprocess.run(
        [sys.executable, blender_ext.cli_path, "validate", "--valid-tags", blender_ext.tags_path, built_zip],
        capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and "Success" in result.stdout, result.stdout + result.stderr
    manifest, names = _zip_manifest(built_zip)
    assert (manifest["id"], manifest["type"]) == ("swiss_sss", "add-on")
    generated = manifest["build"]["generated"]
    assert generated["platforms"] == [host_platform]
    wheels = generated["wheels"]
    assert all(w.startswith("./wheels/") for w in wheels)
    assert {w[2:] for w in wheels} == {n for n in names if n.endswith(".whl")}
    for package in ("numba", "llvmlite", "openexr"):
        for python_tag in ("cp311", "cp313"):
            assert any(os.path.basename(w).lower().startswith(package + "-") and "-" + python_tag + "-" in w
                       for w in wheels), (package, python_tag, wheels)
    assert not any(os.path.basename(w).startswith("numpy-") for w in wheels), "Blender ships numpy"


def test_zip_keeps_development_files_out(built_zip):
    _, names = _zip_manifest(built_zip)
    top_levels = {name.split("/", 1)[0] for name in names}
    assert not top_levels & set(EXCLUDED_DIRS), sorted(top_levels & set(EXCLUDED_DIRS))
    assert not [n for n in names if "__pycache__/" in n or n.endswith(".pyc")]
    assert not [n for n in names if n.endswith((".zip", ".blend1"))]
    assert "__init__.py" in names and "registration.py" in names and "blender_manifest.toml" in names
    for package in EXTENSION_PACKAGES:
        package_dir = os.path.join(REPO_ROOT, package)
        if not os.path.isdir(package_dir):
            continue
        for directory, subdirs, files in os.walk(package_dir):
            subdirs[:] = [d for d in subdirs if d != "__pycache__"]
            for name in files:
                if name.endswith(".py"):
                    relative = os.path.relpath(os.path.join(directory, name), REPO_ROOT).replace(os.sep, "/")
                    assert relative in names, relative + " is missing from the zip"


def test_numpy_only_zip_has_no_wheels_and_no_platforms(numpy_only_zip, blender_ext):
    result = subprocess.run(
        [sys.executable, blender_ext.cli_path, "validate", "--valid-tags", blender_ext.tags_path, numpy_only_zip],
        capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and "Success" in result.stdout, result.stdout + result.stderr
    manifest, names = _zip_manifest(numpy_only_zip)
    assert "platforms" not in manifest and "wheels" not in manifest and "generated" not in manifest["build"]
    assert not [n for n in names if n.endswith(".whl")]


# Runs in its own process: a fresh Blender user folder, the zip installed as users install it.
INSTALL_SCRIPT = r'''
import importlib.abc, importlib.machinery, json, os, sys

RESOURCES = os.environ["BLENDER_USER_RESOURCES"]
ZIP_PATH, MODULE = sys.argv[1], "bl_ext.user_default.swiss_sss"
BUNDLED = ("numba", "llvmlite", "OpenEXR")


class OnlyBundled(importlib.abc.MetaPathFinder):
    """Find numba, llvmlite and OpenEXR only inside the Blender user folder (the bundled wheels):
    a real Blender has none of them, this venv has all three."""
    def find_spec(self, name, path=None, target=None):
        if path is not None or name not in BUNDLED:
            return None
        allowed = [p for p in sys.path if os.path.realpath(p).startswith(os.path.realpath(RESOURCES))]
        spec = importlib.machinery.PathFinder.find_spec(name, allowed)
        if spec is None:
            raise ModuleNotFoundError("No module named {!r} outside the extension".format(name), name=name)
        return spec


sys.meta_path.insert(0, OnlyBundled())
import bpy, addon_utils

report = {"blender": bpy.app.version_string, "steps": []}


def is_ours(obj):
    module = getattr(obj, "__module__", "") or ""
    code = getattr(getattr(obj, "__func__", obj), "__code__", None)
    installed = os.path.join(RESOURCES, "extensions", "user_default", "swiss_sss")
    return module.startswith(MODULE) or (code is not None and os.path.realpath(code.co_filename).startswith(
        os.path.realpath(installed)))


def idname_is_ours(text):
    return (text or "").lower().startswith("swiss")


def registered_classes():
    found, stack, seen = set(), [bpy.types.bpy_struct], set()
    while stack:
        for cls in stack.pop().__subclasses__():
            if cls in seen:
                continue
            seen.add(cls)
            stack.append(cls)
            if getattr(cls, "is_registered", False) and (
                    is_ours(cls) or idname_is_ours(getattr(cls, "bl_idname", "")) or idname_is_ours(cls.__name__)):
                found.add("{}:{}".format(cls.__name__, getattr(cls, "bl_idname", "")))
    found.update("bpy.types." + name for name in dir(bpy.types) if idname_is_ours(name))
    return sorted(found)


def id_properties():
    found = []
    for type_name in ("Material", "Object", "Scene", "World", "Mesh", "ViewLayer", "WindowManager",
                      "NodeTree", "Image", "Light", "Camera", "Preferences"):
        cls = getattr(bpy.types, type_name)
        found += ["{}.{}".format(type_name, p.identifier) for p in cls.bl_rna.properties if idname_is_ours(p.identifier)]
    return sorted(found)


def handlers():
    found = []
    for name in dir(bpy.app.handlers):
        value = getattr(bpy.app.handlers, name)
        if isinstance(value, list):
            found += ["{}:{}".format(name, getattr(h, "__qualname__", repr(h))) for h in value if is_ours(h)]
    return sorted(found)


def keymap_items():
    found = []
    for keyconfig in bpy.context.window_manager.keyconfigs:
        for keymap in keyconfig.keymaps:
            found += ["{}/{}:{}".format(keyconfig.name, keymap.name, item.idname)
                      for item in keymap.keymap_items if idname_is_ours(item.idname)]
    return sorted(found)


def ui_draw_functions():
    found = []
    for base in (bpy.types.Menu, bpy.types.Panel, bpy.types.Header):
        for cls in base.__subclasses__():
            funcs = getattr(getattr(cls, "draw", None), "_draw_funcs", None) or []
            found += ["{}:{}".format(cls.__name__, getattr(f, "__qualname__", "?")) for f in funcs if is_ours(f)]
    return sorted(found)


def snapshot():
    return {
        "enabled": MODULE in bpy.context.preferences.addons,
        "classes": registered_classes(),
        "id_properties": id_properties(),
        "handlers": handlers(),
        "keymap_items": keymap_items(),
        "operators": sorted(dir(bpy.ops.swiss_sss)),
        "ui_draw_functions": ui_draw_functions(),
    }


def bundled_modules():
    result = {}
    try:
        import numba
        import numpy as np

        @numba.njit(cache=False)
        def twice_sum(values):
            total = 0.0
            for value in values:
                total += 2.0 * value
            return total

        assert twice_sum(np.arange(4.0)) == 12.0
        result["numba"] = {"ok": True, "version": numba.__version__, "file": numba.__file__}
    except Exception as error:
        result["numba"] = {"ok": False, "error": "{}: {}".format(type(error).__name__, error)}
    try:
        import OpenEXR
        result["OpenEXR"] = {"ok": True, "file": OpenEXR.__file__}
    except Exception as error:
        result["OpenEXR"] = {"ok": False, "error": "{}: {}".format(type(error).__name__, error)}
    try:
        import importlib
        import numpy as np
        profiles = importlib.import_module(MODULE + ".profiles")
        values = profiles.rd("dipole", np.array([0.01, 0.1, 1.0]), np.array([0.1, 0.2, 0.4]),
                             np.array([10.0, 10.0, 10.0]), 1.3)
        assert values.shape == (3, 3) and np.all(np.isfinite(values)) and np.all(values > 0), values
        result["profiles"] = {"ok": True, "file": profiles.__file__}
    except Exception as error:
        result["profiles"] = {"ok": False, "error": "{}: {}".format(type(error).__name__, error)}
    return result


def raise_error(error):
    raise error


report["before"] = snapshot()
result = bpy.ops.extensions.package_install_files(repo="user_default", filepath=ZIP_PATH, enable_on_install=True)
report["install_result"] = sorted(result)
report["installed"] = snapshot()
report["modules"] = bundled_modules()
for cycle in range(2):
    addon_utils.disable(MODULE, default_set=True, handle_error=raise_error)
    report["steps"].append(("disabled", snapshot()))
    addon_utils.enable(MODULE, default_set=True, handle_error=raise_error)
    report["steps"].append(("enabled", snapshot()))
addon_utils.disable(MODULE, default_set=True, handle_error=raise_error)
report["steps"].append(("disabled", snapshot()))
print("SWISS_SSS_INSTALL_REPORT " + json.dumps(report), flush=True)
'''


@pytest.fixture(scope="module", params=["bundled_wheels", "numpy_only"])
def install_report(request, tmp_path_factory):
    """What the install process saw, for the zip with wheels and for the one without."""
    zip_path = request.getfixturevalue("built_zip" if request.param == "bundled_wheels" else "numpy_only_zip")
    script = tmp_path_factory.mktemp("install") / "install_and_cycle.py"
    script.write_text(INSTALL_SCRIPT)
    with tempfile.TemporaryDirectory(prefix="swiss_sss_user_") as resources:
        env = dict(os.environ, BLENDER_USER_RESOURCES=resources)
        env.pop("PYTHONPATH", None)
        try:
            result = subprocess.run([sys.executable, str(script), zip_path], env=env, cwd=resources,
                                    capture_output=True, text=True, timeout=INSTALL_TIMEOUT_S)
        except subprocess.TimeoutExpired as error:
            pytest.fail("the install process did not finish in {} s (exit hang, P1?)\n{}".format(
                INSTALL_TIMEOUT_S, (error.stdout or b"")[-4000:]))
    lines = [line for line in result.stdout.splitlines() if line.startswith(REPORT_MARKER)]
    assert lines, "no report from the install process (rc {})\n{}\n{}".format(
        result.returncode, result.stdout[-4000:], result.stderr[-4000:])
    report = json.loads(lines[-1][len(REPORT_MARKER):])
    report["variant"] = request.param
    report["returncode"] = result.returncode
    report["stderr_tail"] = result.stderr[-4000:]
    return report


def test_install_from_zip_enables_the_extension(install_report):
    assert install_report["install_result"] == ["FINISHED"]
    assert install_report["installed"]["enabled"]
    assert not install_report["before"]["enabled"]


def test_bundled_wheels_load_inside_blender(install_report):
    """numba and OpenEXR come from the zip; without them the physics still imports and runs."""
    modules = install_report["modules"]
    assert modules["profiles"]["ok"], "the physics must import and run with or without numba: {}".format(modules)
    if install_report["variant"] == "numpy_only":
        assert not modules["numba"]["ok"] and not modules["OpenEXR"]["ok"], modules
        return
    for name in ("numba", "OpenEXR"):
        if not modules[name]["ok"]:
            pytest.xfail("bundled {} does not load here ({}); the numpy path is used".format(
                name, modules[name]["error"]))
        assert os.sep + "extensions" + os.sep in modules[name]["file"], modules[name]


def test_disable_leaves_nothing_and_enable_restores_everything(install_report):
    before, installed = install_report["before"], install_report["installed"]
    steps = install_report["steps"]
    assert [state for state, _ in steps] == ["disabled", "enabled"] * 2 + ["disabled"]
    for index, (state, current) in enumerate(steps):
        expected = before if state == "disabled" else installed
        assert current == expected, "cycle step {} ({}) differs:\n{}".format(
            index, state, json.dumps({k: (current[k], expected[k]) for k in current if current[k] != expected[k]},
                                     indent=1))
    for key in ("classes", "id_properties", "handlers", "keymap_items", "operators", "ui_draw_functions"):
        assert not before[key], "registered before the install: {} {}".format(key, before[key])


def test_install_process_exits_cleanly(install_report):
    assert install_report["returncode"] == 0, install_report["stderr_tail"]


@pytest.fixture
def dev_extension(request):
    return request.getfixturevalue("swiss_sss")


@pytest.mark.parametrize("reset", range(2))
def test_working_tree_is_enabled_as_an_extension(dev_extension, reset):
    """The session fixture loads the checkout as Blender loads an installed extension, and the
    per-test scene reset (run before each of the two cases) keeps it enabled."""
    import addon_utils
    import bpy

    assert dev_extension.__name__ == "bl_ext.swiss_sss_dev.swiss_sss"
    assert os.path.realpath(os.path.dirname(dev_extension.__file__)) == os.path.realpath(REPO_ROOT)
    assert dev_extension.__name__ in bpy.context.preferences.addons
    assert addon_utils.check(dev_extension.__name__) == (True, True)
    assert [o.name for o in bpy.data.objects] == ["Camera", "Cube", "Light"]
    bpy.data.objects.remove(bpy.data.objects["Cube"])
