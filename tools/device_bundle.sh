#!/bin/bash
# Bundles the built program, the libraries it loads and the shared models
# for a run of the benchmark on a machine with a GPU (docs/benchmarks.md,
# "On a GPU"): into .device/ go the built `canopy`, the shared libraries it
# loads beyond glibc's own (Embree, TBB, TinyGLTF, GLFW and X11, the Vulkan
# loader and glvnd, the C++ runtime) and the models to bench, so that the
# run needs none of them installed there, only the GPU's driver.
# .git/info/exclude keeps the folder out of git.
#
#   bash tools/device_bundle.sh [MODEL.glb...]   # default: the two shared models of over 100k triangles
#   then, on the machine with the GPU, in a copy of the working tree with .device/: bash tools/device_bench.sh
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=$root/build/canopy
scenes=$root/../shared/scenes
[ -x "$bin" ] || { echo "device_bundle: $bin is not built (bash tools/setup.sh render)" >&2; exit 1; }
models=("$@")
[ ${#models[@]} -gt 0 ] || models=(stanford_dragon_res2.glb toy_car.glb)
dest=$root/.device
rm -rf "$dest"
mkdir -p "$dest/lib" "$dest/scenes"
exclude=$root/.git/info/exclude
grep -qx '/.device/' "$exclude" 2>/dev/null || echo '/.device/' >>"$exclude"
cp "$bin" "$dest/canopy"
ldd "$bin" | awk '$2 == "=>" && $3 ~ /^\// {print $3}' | while read -r lib; do
    case $(basename "$lib") in
        libc.so.*|libm.so.*|libpthread.so.*|libdl.so.*|librt.so.*|ld-linux*) ;;  # glibc's own: the machine's
        *) cp -L "$lib" "$dest/lib/" ;;
    esac
done
# The GL vendor-neutral dispatch libraries (glvnd), which NVIDIA's Vulkan
# driver loads and a bare system may lack.
for lib in libGLdispatch.so.0 libGLX.so.0 libEGL.so.1 libOpenGL.so.0 libGL.so.1; do
    f=$(ldconfig -p | awk -v l="$lib" '!found && $1 == l && /x86-64/ {print $NF; found = 1}')
    [ -n "$f" ] && cp -L "$f" "$dest/lib/"
done
for m in "${models[@]}"; do
    f=$m
    [ -f "$f" ] || f=$scenes/$m
    [ -f "$f" ] || { echo "device_bundle: no model $m (looked in $scenes)" >&2; exit 1; }
    cp "$f" "$dest/scenes/"
done
# Every library the program loads resolves into the bundle or to glibc.
missing=$(LD_LIBRARY_PATH=$dest/lib ldd "$dest/canopy" | awk '$2 == "=>" && $3 !~ /^\/.*\.device\/lib\// {print $1}' |
          grep -v -E '^(libc|libm|libpthread|libdl|librt)\.so' || true)
[ -z "$missing" ] || { echo "device_bundle: not in the bundle: $missing" >&2; exit 1; }
size=$(du -sb "$dest" | cut -f1)
# What a copy of the working tree adds to it: tracked files and untracked ones git does not ignore.
tree=$(cd "$root" && git ls-files -z -co --exclude-standard | xargs -0 -r stat -c %s 2>/dev/null | awk '{s += $1} END {print s + 0}')
echo "device_bundle: $dest, $((size / 1048576)) MiB (with the tracked files $(((size + tree) / 1048576)) MiB)"
[ $((size + tree)) -le $((64 * 1048576)) ] || { echo "device_bundle: over 64 MiB: bundle fewer models" >&2; exit 1; }
