"""Tests of a real ``blender`` executable (tools/setup_env.sh blender: Debian 13's 4.3.2).

Collected only when ``SWISS_SSS_BLENDER`` names the executable: ``tools/run_tests.sh`` sets it for
its ``blender`` environment (``SWISS_SSS_ENVS=blender tools/run_tests.sh``); the bpy-module
environments leave this folder out (it needs the executable, not ``bpy``).
"""
import os

collect_ignore_glob = [] if os.environ.get("SWISS_SSS_BLENDER") else ["test_*.py"]
