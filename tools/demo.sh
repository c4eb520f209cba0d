#!/usr/bin/env bash
# The main job on the built-in demo scene: sets up the Blender 5.3 environment on first use, then
# runs tools/demo.py (extra arguments go to it, e.g. --size 256 --samples 64 --out DIR --docs): the
# skin head, the paper's figures and Table 1, into out/demo/.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
tools/setup_env.sh 53
exec timeout 3600 .venv/bpy53/bin/python tools/demo.py "$@"
