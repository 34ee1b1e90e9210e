#!/usr/bin/env bash
# The README's pictures of `canopy view`: the shaded view and a heat map for
# each structure, plus the boxes view, written to docs/ by the viewer itself
# on a virtual X display (Xvfb), from the built program (tools/setup.sh first).
#
#     bash tools/screenshots.sh [SCENE]     # default: the built-in Cornell box
set -euo pipefail
cd "$(dirname "$0")/.."
scene=${1:-builtin}
canopy=build/canopy
[ -x "$canopy" ] || { echo "screenshots: build first (bash tools/setup.sh render)" >&2; exit 1; }
command -v Xvfb >/dev/null || { echo "screenshots: Xvfb is missing (Debian: xvfb)" >&2; exit 1; }
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp/canopy-xdg-$(id -u)}
mkdir -p "$XDG_RUNTIME_DIR" docs

n=$((90 + $$ % 400))
while [ -e "/tmp/.X11-unix/X$n" ] || [ -e "/tmp/.X$n-lock" ]; do n=$((n + 1)); done
Xvfb ":$n" -screen 0 1280x1024x24 -noreset -nolisten tcp >/dev/null 2>&1 &
xvfb=$!
trap 'kill $xvfb 2>/dev/null || true' EXIT
for _ in $(seq 50); do [ -e "/tmp/.X11-unix/X$n" ] && break; sleep 0.1; done
export DISPLAY=":$n"

shot() {  # shot FILE ARGS...
  local file=$1; shift
  "$canopy" view "$scene" --width 480 --height 360 --frames 3 --screenshot "$file" "$@" >/dev/null
  echo "wrote $file"
}
shot docs/view_shaded.png --accel sah --panel
for a in lbvh sah grid; do shot "docs/view_heat_$a.png" --accel "$a" --mode heat; done
shot docs/view_boxes_sah.png --accel sah --mode boxes --box-depth 4
shot docs/view_boxes_grid.png --accel grid --mode boxes
