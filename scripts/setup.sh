#!/usr/bin/env bash
# Installs the Debian packages pbdeform needs, only those that are missing.
# Idempotent and quiet when everything is already there.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libeigen3-dev nlohmann-json3-dev
  libtinyobjloader-dev libtinygltf-dev libnanoflann-dev libstb-dev
  libtbb-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libbullet-dev
  # renderer, `pbdeform render` and the viewer; Mesa's software rasteriser renders headless
  libegl-dev libgl-dev libglfw3-dev libimgui-dev libgl1-mesa-dri libegl-mesa0 libglx-mesa0
  xvfb xauth
  # the sanitizer build and the fuzzers (libclang-rt-14-dev holds the libFuzzer runtime)
  clang-14 libclang-rt-14-dev
  # the API documentation (target pbdeform_docs, ctest test doxygen)
  doxygen
  # `pbdeform --help` (CLI11), the demo's video (ffmpeg)
  libcli11-dev ffmpeg
  # the bindings: Python (pybind11, NumPy; matplotlib draws the sweep's plot), C# under Mono
  pybind11-dev python3-dev python3-numpy python3-matplotlib mono-mcs mono-runtime
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "setup: installing ${missing[*]}" >&2
sudo=""
[ "$(id -u)" -ne 0 ] && sudo="sudo"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
