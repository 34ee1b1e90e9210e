#!/bin/bash
# Runs the benchmark on a machine with a GPU.
#
#   bash tools/device_bench.sh   # in a copy of the tree holding .device/ (tools/device_bundle.sh); results in $OUT
set -uo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
d=$root/.device
out=${OUT:-/tmp/canopy-device}
mkdir -p "$out" /tmp/xdg
chmod 700 /tmp/xdg
[ -x "$d/canopy" ] || { echo "device_bench: no $d/canopy (make it with tools/device_bundle.sh and copy it along)"; exit 2; }
# The NVIDIA driver's Vulkan manifest where the image keeps it, unless the loader finds one already.
if [ -z "${VK_DRIVER_FILES:-}" ] && ! ls /usr/share/vulkan/icd.d/*.json /etc/vulkan/icd.d/*.json >/dev/null 2>&1; then
    f=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
    [ -f "$f" ] && export VK_DRIVER_FILES=$f
fi
{ uname -a; nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv 2>&1; nproc; } >"$out/machine.txt"
cat "$out/machine.txt"
run() { LD_LIBRARY_PATH=$d/lib XDG_RUNTIME_DIR=/tmp/xdg "$d/canopy" "$@"; }
if ! run render --out "$out/render.png" >"$out/render.log" 2>&1; then
    echo "device_bench: render failed"; cat "$out/render.log"; exit 3
fi
head -1 "$out/render.log"
run bench "$d"/scenes/*.glb --json "$out/bench.json" --markdown "$out/bench.md" >"$out/bench.log" 2>&1
rc=$?
tail -5 "$out/bench.log"
# The plot with the machine's own Python, outside the bundle's libraries.
python3 "$root/tools/plot_bench.py" "$out/bench.json" "$out/bench.png" >/dev/null 2>&1 || echo "device_bench: no plot (matplotlib?)"
exit $rc
