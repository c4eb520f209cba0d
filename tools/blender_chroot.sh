#!/usr/bin/env bash
# Debian 13's `blender` (in the root filesystem tools/setup_env.sh blender builds) run like the
# executable: arguments passed through, exit status kept. It runs in a private mount namespace with
# the repository, /tmp, /proc, /dev and /sys bind-mounted at the same paths, from the current folder
# (which must be under one of them); files elsewhere are not visible to it.
#   .venv/blender/blender -b shot.blend --python-exit-code 1 -P tools/swiss_render.py -- --out /tmp/frames
set -euo pipefail
script="$(readlink -f "${BASH_SOURCE[0]}")"
repo="$(cd "$(dirname "$script")/.." && pwd)"
rootfs="$repo/.venv/blender/rootfs"
[ -x "$rootfs/usr/bin/blender" ] || { echo "no real Blender: run tools/setup_env.sh blender" >&2; exit 127; }
exec unshare --mount --propagation private bash -c '
  set -e
  rootfs="$1" repo="$2" here="$3"; shift 3
  for path in /proc /dev /sys /tmp "$repo"; do
    mkdir -p "$rootfs$path"
    mount --rbind "$path" "$rootfs$path"
  done
  exec chroot "$rootfs" /usr/bin/env HOME=/root PATH=/usr/bin:/bin bash -c "cd \"\$0\" && exec /usr/bin/blender \"\$@\"" "$here" "$@"
' bash "$rootfs" "$repo" "$PWD" "$@"
