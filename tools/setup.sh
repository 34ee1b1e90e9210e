#!/usr/bin/env bash
# Set up canopy on Debian 12 and build it; then render or test.
#
#   bash tools/setup.sh render   # install what is missing, build (Release), render the built-in scene to canopy.png
#   bash tools/setup.sh test     # install what is missing, build (Release), run the whole test suite (ctest),
#                                # then the fuzz smoke run (tools/fuzz.sh 60: each libFuzzer target for 60 s)
#
# Installs only the Debian packages that are missing: as root directly, otherwise
# through sudo. Works on a bare Debian 12 (no compiler, no CMake, no git).
set -euo pipefail

mode=${1:-}
case "$mode" in
  render|test) ;;
  *) echo "usage: bash tools/setup.sh render|test" >&2; exit 2 ;;
esac
cd "$(dirname "$0")/.."

packages=(
  build-essential cmake pkg-config           # the build tools
  libvulkan-dev mesa-vulkan-drivers          # Vulkan loader and headers; lavapipe, the CPU Vulkan driver
  vulkan-validationlayers                    # VK_LAYER_KHRONOS_validation, on in every Vulkan test
  glslang-tools spirv-tools                  # glslangValidator and spirv-val, run on every shader at build time
  libglm-dev libembree-dev libtbb-dev libtinygltf-dev libstb-dev libcli11-dev libgtest-dev
  libglfw3-dev libimgui-dev libx11-dev       # canopy view: the window, its panel; the tests' key presses
)
if [ "$mode" = test ]; then
  packages+=(clang-14 libclang-rt-14-dev python3)  # tools/fuzz.sh: libFuzzer, ASan, UBSan; the seed corpus
  packages+=(python3-matplotlib)                   # canopy bench --plot (tested)
  packages+=(xvfb)                                 # canopy view's tests run on a virtual X display
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  if [ "$(id -u)" -eq 0 ]; then
    as_root=()
  elif command -v sudo >/dev/null 2>&1; then
    as_root=(sudo)
  else
    echo "setup: these packages are missing and this is neither root nor has sudo: ${missing[*]}" >&2
    exit 1
  fi
  "${as_root[@]}" apt-get update -q
  "${as_root[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# libwayland warns at every Vulkan start when this is unset.
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
  export XDG_RUNTIME_DIR="${TMPDIR:-/tmp}/canopy-xdg-$(id -u)"
  mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
fi

cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2

if [ "$mode" = render ]; then
  ./build/canopy render --out canopy.png
else
  ctest --test-dir build --output-on-failure -j2
  bash tools/fuzz.sh 60
fi
