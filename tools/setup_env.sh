#!/usr/bin/env bash
# Create the two test environments: Blender 4.5 LTS (Python 3.11) and Blender 5.3 (Python 3.13),
# each with bpy from PyPI plus the development dependencies. Idempotent: an environment whose
# stamp matches the requirements is left alone.
# Usage: tools/setup_env.sh [45|53 ...]     (default: both)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
targets=("$@"); [ ${#targets[@]} -gt 0 ] || targets=(45 53)

find_python() {   # $1 = major.minor
  local want="$1" p
  for p in "$HOME/.pyenv/versions/$want"*/bin/python "$(command -v python$want || true)"; do
    [ -x "$p" ] && { echo "$p"; return 0; }
  done
  echo "no Python $want found (pyenv or PATH)" >&2; return 1
}

for t in "${targets[@]}"; do
  case "$t" in
    # Pinned: the versions the suite passes on (docs quote what they were measured on). A new patch
    # release is taken by changing the pin here and running the suite.
    45) py=$(find_python 3.11); bpyspec='bpy==4.5.17' ;;
    53) py=$(find_python 3.13); bpyspec='bpy==5.3.1' ;;
    *) echo "unknown target $t (use 45 or 53)" >&2; exit 2 ;;
  esac
  venv="$root/.venv/bpy$t"
  stamp="$venv/.stamp"
  want="$bpyspec $(sha1sum requirements-dev.txt | cut -c1-12)"
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    echo "[setup_env] $venv up to date"; continue
  fi
  echo "[setup_env] creating $venv with $py ($bpyspec)"
  "$py" -m venv "$venv"
  "$venv/bin/python" -m pip install -q --upgrade pip
  "$venv/bin/python" -m pip install -q "$bpyspec" -r requirements-dev.txt
  echo "$want" > "$stamp"
done
