"""Run Python code in a fresh interpreter with Blender's modules blocked (the bpy-free packages' tests)."""
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

BLOCK = """
import sys, importlib.abc
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split('.')[0] in {'bpy', 'mathutils', 'bmesh'}:
            raise ImportError('blocked: ' + name)
sys.meta_path.insert(0, Block())
"""


def run_without_blender(code, **env):
    """stdout of ``code`` run with the repository root on sys.path and bpy/mathutils/bmesh blocked;
    the test fails with the child's stderr when it exits non-zero."""
    proc = subprocess.run([sys.executable, "-c", BLOCK + code], env=dict(os.environ, PYTHONPATH=ROOT, **env),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def run_json_without_blender(code, **env):
    """The JSON object ``code`` prints last (see run_without_blender)."""
    return json.loads(run_without_blender(code, **env).strip().splitlines()[-1])
