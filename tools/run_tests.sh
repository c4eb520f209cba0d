#!/usr/bin/env bash
# Run the whole test suite on Blender 4.2 LTS, 4.5 LTS (Python 3.11) and 5.3 (Python 3.13) as the bpy
# module, then tests/executable on the real blender executable (Debian 13's 4.3.2, tools/setup_env.sh blender).
# Creates the environments on first use (tools/setup_env.sh). Extra arguments go to pytest.
# Usage: tools/run_tests.sh [pytest args...] [test paths...]   SWISS_SSS_ENVS="45" limits the environments
# (42, 45, 53, blender).
# Without a test path (a file or folder, optionally with ::name) it runs tests/.
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
envs=(${SWISS_SSS_ENVS:-42 45 53 blender})
tools/setup_env.sh "${envs[@]}" || exit 1
targets=(tests)
for arg in "$@"; do
  # a test path: tests/…, a .py file or a node id (file::name); option values such as "-k tools" are not
  if [[ "$arg" != -* && ( "$arg" == tests* || "$arg" == *.py || "$arg" == *::* ) && -e "${arg%%::*}" ]]; then
    targets=(); break
  fi
done
status=0
for t in "${envs[@]}"; do
  if [ "$t" = blender ]; then
    # The real executable (tools/setup_env.sh blender); pytest itself runs in the 5.3 environment
    # (OpenEXR to read the frames back, the bpy module to compare with).
    echo "=================== the blender executable (.venv/blender/blender) ==================="
    tools/setup_env.sh 53 >/dev/null || exit 1
    # Only tests/executable runs here (a bpy test in this process would leak bpy's environment, e.g.
    # its OCIO config, into the executable): given test paths elsewhere are left to the bpy environments.
    exe_args=() exe_paths=()
    for arg in "$@"; do
      if [[ "$arg" == tests/executable* ]]; then exe_paths+=("$arg")
      elif [[ "$arg" == -* || ! -e "${arg%%::*}" ]]; then exe_args+=("$arg"); fi
    done
    if [ ${#targets[@]} -gt 0 ]; then exe_paths=(tests/executable)
    elif [ ${#exe_paths[@]} -eq 0 ]; then echo "(no tests/executable path given)"; continue; fi
    SWISS_SSS_BLENDER="$root/.venv/blender/blender" timeout 2400 .venv/bpy53/bin/python -m pytest -q \
      -p no:cacheprovider "${exe_args[@]}" "${exe_paths[@]}" || status=1
    continue
  fi
  echo "=================== Blender ${t:0:1}.${t:1} environment (.venv/bpy$t) ==================="
  # timeout: bpy 4.5 can hang at interpreter exit when a handler is left registered (BLENDER_NOTES P1)
  timeout 2400 ".venv/bpy$t/bin/python" -m pytest -q -p no:cacheprovider "$@" "${targets[@]}"
  rc=$?
  if [ $rc -ne 0 ]; then
    # 5 = nothing collected: only tests/executable paths were given (the bpy environments leave them out)
    { [ $rc -eq 5 ] && [ ${#targets[@]} -eq 0 ]; } || status=1
  fi
done
exit $status
