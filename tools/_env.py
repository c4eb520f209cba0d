#!/usr/bin/env python3
"""Run a tools/ script under the project's Python when it is started as written (`tools/demo.py …`).

The scripts' shebang is `#!/usr/bin/env python3`, the system's Python, which usually has neither
bpy nor numpy. ``ensure(*modules)`` re-executes the script with `.venv/bpy53/bin/python` (made by
`tools/setup_env.sh 53`, which has every development dependency) when one of ``modules`` cannot be
imported; it does nothing inside Blender (`blender -b -P tools/swiss_render.py`), in that
environment already, or when the modules are there. Without the environment it exits with what to run.
"""
import importlib.util
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VENV = os.path.join(ROOT, ".venv", "bpy53")
PYTHON = os.path.join(VENV, "bin", "python")


def ensure(*modules):
    if "bpy" in sys.modules:                     # inside Blender: its own Python is the one to use
        return
    missing = [name for name in modules if importlib.util.find_spec(name) is None]
    if not missing:
        return
    if os.path.isfile(PYTHON) and os.path.realpath(sys.prefix) != os.path.realpath(VENV):
        os.execv(PYTHON, [PYTHON, os.path.abspath(sys.argv[0])] + sys.argv[1:])
    sys.exit("{}: needs {} (not in {}): run tools/setup_env.sh 53, then {} {}".format(
        os.path.basename(sys.argv[0]), ", ".join(missing), sys.executable,
        os.path.relpath(PYTHON), " ".join([os.path.relpath(sys.argv[0])] + sys.argv[1:])))


if __name__ == "__main__":  # `tools/_env.py`: which Python the scripts re-run with
    print(PYTHON if os.path.isfile(PYTHON) else "no project environment: run tools/setup_env.sh 53")
