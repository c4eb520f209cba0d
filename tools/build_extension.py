#!/usr/bin/env python3
"""Build the S(wi)SS extension zips with Blender's own packaging tool.

    python tools/build_extension.py --out DIR [--platform linux-x64 ... | --all] [--no-wheels]

Run it with a Python that has the ``bpy`` module (either test environment, ``.venv/bpy45`` or
``.venv/bpy53``): the zips are written by ``blender_ext.py build`` from that bpy's
``addons_core/bl_pkg/cli``, the code behind ``blender --command extension build``.

Steps:
1. Fetch the bundled wheels (numba, llvmlite, OpenEXR; numpy comes with Blender) for Python 3.11
   and 3.13 and each platform into a cache folder (``dist/wheel_cache``); wheels already there
   are reused, so a second build needs no network.
2. Stage the files the manifest's ``paths_exclude_pattern`` keeps, plus ``wheels/``, in a
   temporary folder, with a copy of the manifest that lists the platforms and wheels (the
   committed manifest lists neither: the wheels are not in git).
3. ``blender_ext.py build --split-platforms``: one zip per platform carrying only that platform's
   wheels (``swiss_sss-<version>-linux_x64.zip``); with ``--no-wheels`` one zip for every
   platform (``swiss_sss-<version>.zip``), which runs on the numpy path only.
4. ``blender_ext.py validate`` on every zip, then print the sizes.
"""
import argparse
import glob
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile

if __name__ == "__main__":  # started as written (tools/build_extension.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

import tomllib  # noqa: E402

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MANIFEST_NAME = "blender_manifest.toml"
DEFAULT_CACHE = os.path.join(REPO_ROOT, "dist", "wheel_cache")

# numba 0.68.1 is the newest numba with cp311 and cp313 wheels for all three platforms; it accepts
# numpy 1.22 to 2.5, which spans Blender 4.5's numpy 1.26 and 5.x's numpy 2. llvmlite is the one
# version that numba release needs. OpenEXR 3.5 reads the multi-part EXRs Blender 5 writes.
# The extension imports numba lazily and falls back to numpy, so a platform where these wheels
# cannot load still works, only slower.
REQUIREMENTS = ("numba==0.68.1", "llvmlite==0.50.0", "OpenEXR==3.5.3")

# Python 3.11 is Blender 4.2 LTS to 4.5 LTS; Python 3.13 is Blender 5.x as tested here (5.3).
PYTHON_VERSIONS = ("3.11", "3.13")

# Blender platform -> newest wheel platform tag to accept; pip also accepts older tags of the same
# kind. Blender 4.2+ needs glibc 2.28 on Linux; numba/llvmlite for arm64 macOS need macOS 12.
PLATFORM_TAGS = {
    "linux-x64": "manylinux_2_28_x86_64",
    "windows-x64": "win_amd64",
    "macos-arm64": "macosx_12_0_arm64",
}


def find_blender_ext():
    """Return (blender_ext.py, tags.py) of the installed bpy module, without importing bpy."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("the bpy module is not installed in this Python ({})".format(sys.executable))
    bpy_dir = list(spec.submodule_search_locations)[0]
    found = sorted(glob.glob(os.path.join(bpy_dir, "*", "scripts", "addons_core", "bl_pkg", "cli",
                                          "blender_ext.py")))
    if not found:
        raise SystemExit("blender_ext.py not found under {}".format(bpy_dir))
    cli = found[-1]
    scripts = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(cli))))
    tags = os.path.join(scripts, "modules", "_bpy_internal", "extensions", "tags.py")
    return cli, tags


def load_blender_ext(cli_path):
    """Import blender_ext.py (standard library only) for its validator and path matcher."""
    spec = importlib.util.spec_from_file_location("blender_ext", cli_path)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("blender_ext", module)
    spec.loader.exec_module(module)
    return module


def _normalized(name):
    return re.sub(r"[-_.]+", "_", name).lower()


def cached_wheel(blender_ext, cache_dir, requirement, python_version, platform):
    """Path of the cached wheel for requirement/Python/platform, or None."""
    name, _, version = requirement.partition("==")
    python_tag = "cp" + python_version.replace(".", "")
    for path in sorted(glob.glob(os.path.join(cache_dir, "*.whl"))):
        parts = os.path.basename(path)[:-4].split("-")
        if len(parts) < 5:
            continue
        if _normalized(parts[0]) != _normalized(name) or parts[1] != version:
            continue
        if python_tag not in parts[-3].split("."):
            continue
        if any(blender_ext.blender_platform_compatible_with_wheel_platform(platform, tag)
               for tag in parts[-1].split(".")):
            return path
    return None


def fetch_wheels(blender_ext, cache_dir, platforms):
    """Make sure every bundled wheel is in cache_dir; return their paths."""
    os.makedirs(cache_dir, exist_ok=True)
    wheels = []
    for platform in platforms:
        for python_version in PYTHON_VERSIONS:
            missing = [r for r in REQUIREMENTS
                       if cached_wheel(blender_ext, cache_dir, r, python_version, platform) is None]
            if missing:
                print("downloading for {} / Python {}: {}".format(platform, python_version, " ".join(missing)))
                subprocess.run(
                    [sys.executable, "-m", "pip", "download", "--quiet", "--disable-pip-version-check",
                     "--only-binary=:all:", "--no-deps", "--implementation", "cp",
                     "--python-version", python_version, "--platform", PLATFORM_TAGS[platform],
                     "--dest", cache_dir, *missing],
                    check=True,
                )
            for requirement in REQUIREMENTS:
                path = cached_wheel(blender_ext, cache_dir, requirement, python_version, platform)
                if path is None:
                    raise SystemExit("no wheel of {} for {} / Python {}".format(
                        requirement, platform, python_version))
                wheels.append(path)
    return wheels


def _link_or_copy(source, target):
    try:
        os.link(source, target)
    except OSError:
        shutil.copy2(source, target)


def stage_sources(blender_ext, stage_dir, exclude_patterns):
    """Copy what the manifest's paths_exclude_pattern keeps (the same matcher Blender uses)."""
    matcher = blender_ext.PathPatternMatch(exclude_patterns)
    for directory, subdirs, files in os.walk(REPO_ROOT):
        relative_dir = os.path.relpath(directory, REPO_ROOT).replace(os.sep, "/")
        prefix = "" if relative_dir == "." else relative_dir + "/"
        subdirs[:] = [d for d in sorted(subdirs)
                      if not os.path.islink(os.path.join(directory, d))
                      and not matcher.test_path(prefix + d + "/")]
        for name in files:
            source = os.path.join(directory, name)
            if os.path.islink(source) or matcher.test_path(prefix + name):
                continue
            target = os.path.join(stage_dir, prefix, name)
            os.makedirs(os.path.dirname(target), exist_ok=True)
            shutil.copy2(source, target)


def staged_manifest_text(manifest_text, platforms, wheel_names):
    """The manifest with `platforms` and `wheels` added before its first table."""
    lines = manifest_text.splitlines(keepends=True)
    first_table = next((i for i, line in enumerate(lines) if line.lstrip().startswith("[")), len(lines))
    generated = [
        "# Added by tools/build_extension.py.\n",
        "platforms = [{}]\n".format(", ".join('"{}"'.format(p) for p in platforms)),
        "wheels = [\n",
        *['  "./wheels/{}",\n'.format(name) for name in wheel_names],
        "]\n\n",
    ]
    return "".join(lines[:first_table] + generated + lines[first_table:])


def build(out_dir, platforms, with_wheels=True, cache_dir=DEFAULT_CACHE, verbose=True):
    """Build and validate the zips; return their paths (one per platform, or one without wheels)."""
    say = print if verbose else (lambda *args: None)
    cli, tags = find_blender_ext()
    blender_ext = load_blender_ext(cli)
    manifest_path = os.path.join(REPO_ROOT, MANIFEST_NAME)
    with open(manifest_path, "rb") as handle:
        manifest = tomllib.load(handle)
    exclude_patterns = manifest.get("build", {}).get("paths_exclude_pattern", [])

    wheels = fetch_wheels(blender_ext, cache_dir, platforms) if with_wheels else []

    out_dir = os.path.abspath(out_dir)
    os.makedirs(out_dir, exist_ok=True)  # blender_ext.py fails when it is missing (P9)
    stage_parent = cache_dir if with_wheels else None  # same file system: wheels are hard-linked
    stage_dir = tempfile.mkdtemp(prefix="stage_swiss_sss_", dir=stage_parent)
    try:
        stage_sources(blender_ext, stage_dir, exclude_patterns)
        manifest_text = open(manifest_path, encoding="utf-8").read()
        if wheels:
            os.makedirs(os.path.join(stage_dir, "wheels"))
            for path in wheels:
                _link_or_copy(path, os.path.join(stage_dir, "wheels", os.path.basename(path)))
            manifest_text = staged_manifest_text(
                manifest_text, platforms, sorted({os.path.basename(p) for p in wheels}))
        with open(os.path.join(stage_dir, MANIFEST_NAME), "w", encoding="utf-8") as handle:
            handle.write(manifest_text)

        checked = blender_ext.pkg_manifest_from_toml_and_validate_all_errors(
            os.path.join(stage_dir, MANIFEST_NAME), strict=True)
        if isinstance(checked, list):
            raise SystemExit("invalid manifest:\n  " + "\n  ".join(checked))

        command = [sys.executable, cli, "build", "--source-dir", stage_dir, "--output-dir", out_dir,
                   "--valid-tags", tags]
        if wheels:
            command.append("--split-platforms")
        result = subprocess.run(command, capture_output=True, text=True)
        say(result.stdout.strip())
        if result.returncode != 0:
            raise SystemExit("blender_ext.py build failed:\n" + result.stdout + result.stderr)
    finally:
        shutil.rmtree(stage_dir, ignore_errors=True)

    stem = "{}-{}".format(manifest["id"], manifest["version"])
    if wheels:
        zips = [os.path.join(out_dir, "{}-{}.zip".format(stem, p.replace("-", "_"))) for p in platforms]
    else:
        zips = [os.path.join(out_dir, stem + ".zip")]
    for path in zips:
        result = subprocess.run([sys.executable, cli, "validate", "--valid-tags", tags, path],
                                capture_output=True, text=True)
        if result.returncode != 0 or "Success" not in result.stdout:
            raise SystemExit("validation failed for {}:\n{}{}".format(path, result.stdout, result.stderr))
        say("{:>8.1f} MiB  {}".format(os.path.getsize(path) / 2**20, path))
    return zips


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="folder for the zips (created if missing)")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--platform", nargs="+", choices=sorted(PLATFORM_TAGS), metavar="PLATFORM",
                       help="Blender platforms: " + ", ".join(PLATFORM_TAGS))
    which.add_argument("--all", action="store_true", help="every platform (the default)")
    parser.add_argument("--no-wheels", action="store_true",
                        help="one zip without numba/OpenEXR for all platforms (numpy path only)")
    parser.add_argument("--cache", default=DEFAULT_CACHE, help="wheel cache (default: dist/wheel_cache)")
    args = parser.parse_args(argv)
    platforms = list(PLATFORM_TAGS) if (args.all or not args.platform) else list(dict.fromkeys(args.platform))
    build(args.out, platforms, with_wheels=not args.no_wheels, cache_dir=os.path.abspath(args.cache))
    return 0


if __name__ == "__main__":
    sys.exit(main())
