#!/usr/bin/env bash
# Debian 13's `blender` (in the root filesystem tools/setup_env.sh blender builds) run like the
# executable: arguments passed through, exit status kept. It runs in a private mount namespace with
# the repository, /tmp, /proc, /dev and /sys bind-mounted at the same paths, from the current folder
# (which must be under one of them); files elsewhere are not visible to it.
#   .venv/blender/blender -b shot.blend --python-exit-code 1 -P tools/swiss_render.py -- --out /tmp/frames
# SWISS_SSS_XVFB=1 runs it with a window on a virtual X display (xvfb-run; Mesa's software OpenGL).
set -euo pipefail
script="$(readlink -f "${BASH_SOURCE[0]}")"
repo="$(cd "$(dirname "$script")/.." && pwd)"
rootfs="$repo/.venv/blender/rootfs"
[ -x "$rootfs/usr/bin/blender" ] || { echo "no real Blender: run tools/setup_env.sh blender" >&2; exit 127; }
launcher=""
if [ "${SWISS_SSS_XVFB:-0}" = 1 ]; then
  [ -x "$rootfs/usr/bin/xvfb-run" ] || { echo "no xvfb-run in $rootfs: run tools/setup_env.sh blender" >&2; exit 127; }
  launcher="xvfb-run -a -s '-screen 0 1280x800x24'"
fi
exec unshare --mount --propagation private bash -c '
  set -e
  rootfs="$1" repo="$2" here="$3" launcher="$4"; shift 4
  for path in /proc /dev /sys /tmp "$repo"; do
    mkdir -p "$rootfs$path"
    mount --rbind "$path" "$rootfs$path"
  done
  exec chroot "$rootfs" /usr/bin/env HOME=/root PATH=/usr/bin:/bin bash -c "cd \"\$0\" && exec $launcher /usr/bin/blender \"\$@\"" "$here" "$@"
' bash "$rootfs" "$repo" "$PWD" "$launcher" "$@"
