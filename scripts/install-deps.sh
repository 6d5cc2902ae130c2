#!/usr/bin/env bash
# Installs every Debian 12 package vlight needs to build, test and benchmark. Idempotent: packages
# already present are skipped, and apt-get runs only when something is missing.
set -euo pipefail

packages=(
  build-essential cmake pkg-config git ca-certificates
  libopenimageio-dev openimageio-tools libopenexr-dev
  libopencolorio-dev
  libflann-dev liblz4-dev
  libopencv-core-dev libopencv-imgproc-dev libopencv-dev
  libglm-dev libglfw3-dev
  libembree-dev libtbb-dev
  nlohmann-json3-dev libcli11-dev libtinyobjloader-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libssl-dev libjpeg-dev libpng-dev libdeflate-dev
  libplplot-dev plplot-driver-cairo
  liblo-dev
  libimgui-dev libepoxy-dev
  xvfb xauth libgl1-mesa-dri libglx-mesa0
  clang libclang-rt-14-dev clang-format-14
  e2fsprogs mount
  libtorch-dev
  pybind11-dev python3-dev python3-numpy python3-pytest python3-matplotlib
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present" >&2
  exit 0
fi

echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}" >&2
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "install-deps: done" >&2
