#!/usr/bin/env bash
# Installs the Debian 12 packages Rheo needs to build and test. Idempotent and quick when
# everything is installed: dpkg-query first, apt-get only for what is missing.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config git
  libtomlplusplus-dev libboost-dev libeigen3-dev libcli11-dev libgtest-dev nlohmann-json3-dev
  libtorch-dev libopenblas0-pthread
  libnanoflann-dev libtinyobjloader-dev zlib1g-dev   # zlib: crc32 of the agents' .npz checkpoints
  gnuplot-nox
  clang libclang-rt-dev   # the fuzz target (libFuzzer) and the sanitizer build
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages are installed"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "install-deps: not root and no sudo; install as root: apt-get install ${missing[*]}" >&2; exit 1; }
  sudo_cmd=(sudo)
fi
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -q
"${sudo_cmd[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}"
