#!/usr/bin/env bash
# Create the two test environments: Blender 4.5 LTS (Python 3.11) and Blender 5.3 (Python 3.13),
# each with bpy from PyPI plus the development dependencies. Idempotent: an environment whose
# stamp matches the requirements is left alone.
# Usage: tools/setup_env.sh [42|45|53|blender ...]     (default: all; blender = the real executable)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
targets=("$@"); [ ${#targets[@]} -gt 0 ] || targets=(42 45 53 blender)

find_python() {   # $1 = major.minor
  local want="$1" p
  for p in "$HOME/.pyenv/versions/$want"*/bin/python "$(command -v python$want || true)"; do
    [ -x "$p" ] && { echo "$p"; return 0; }
  done
  echo "no Python $want found (pyenv or PATH)" >&2; return 1
}

# The real executable: Debian 13's `blender` package (4.3.2) in a root filesystem made with mmdebstrap
# (about 3 minutes and 1.3 GB; needs root and the Debian mirror), run through .venv/blender/blender;
# with Xvfb, so that the UI (F12 in a window) can be tested too (SWISS_SSS_XVFB=1).
setup_blender() {
  local dir="$root/.venv/blender" want="trixie blender python3-numpy xvfb xauth"
  if [ -x "$dir/rootfs/usr/bin/blender" ] && [ "$(cat "$dir/.stamp" 2>/dev/null)" = "$want" ]; then
    echo "[setup_env] $dir up to date ($("$root/tools/blender_chroot.sh" --version 2>/dev/null | head -1))"; return 0
  fi
  if ! command -v mmdebstrap >/dev/null; then
    echo "[setup_env] the real-executable environment needs mmdebstrap: apt-get install mmdebstrap" >&2; return 1
  fi
  if [ "$(id -u)" != 0 ]; then
    echo "[setup_env] the real-executable environment needs root (mmdebstrap, chroot, bind mounts)" >&2; return 1
  fi
  echo "[setup_env] building $dir/rootfs: Debian 13 with its blender package (a few minutes)"
  mkdir -p "$dir"; rm -rf "$dir/rootfs.partial"
  local try
  for try in 1 2; do          # one retry: a mirror hiccup should not fail a CI run
    rm -rf "$dir/rootfs.partial"
    mmdebstrap --quiet --variant=apt --include=blender,python3-numpy,xvfb,xauth trixie "$dir/rootfs.partial" \
      http://deb.debian.org/debian && break
    [ "$try" = 2 ] && { echo "[setup_env] mmdebstrap failed (is deb.debian.org reachable?)" >&2; return 1; }
  done
  ln -sf /proc/self/mounts "$dir/rootfs.partial/etc/mtab"      # Blender lists the mounted file systems
  rm -rf "$dir/rootfs"; mv "$dir/rootfs.partial" "$dir/rootfs"
  ln -sf "$root/tools/blender_chroot.sh" "$dir/blender"
  echo "$want" > "$dir/.stamp"
}

for t in "${targets[@]}"; do
  if [ "$t" = blender ]; then setup_blender || exit 1; continue; fi
  case "$t" in
    # Pinned: the versions the suite passes on (docs quote what they were measured on). A new patch
    # release is taken by changing the pin here and running the suite.
    42) py=$(find_python 3.11); bpyspec='bpy==4.2.23' ;;     # the 4.2 LTS: the manifest's minimum
    45) py=$(find_python 3.11); bpyspec='bpy==4.5.17' ;;
    53) py=$(find_python 3.13); bpyspec='bpy==5.3.1' ;;
    *) echo "unknown target $t (use 42, 45, 53 or blender)" >&2; exit 2 ;;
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
