#!/usr/bin/env bash
# Offline build of Rheo on a GPU host that has CUDA (nvcc), CMake and a pip PyTorch but no
# package registry (see plugins/lbm_cuda/README.md, "Building on an offline GPU host").
#
# Step 1, on a connected Debian 12 machine, inside the checkout:
#     tools/gpu-build.sh --download          # .deb files of the header-only deps into .offline/
# Step 2, carry the checkout (with .offline/) to the GPU host, then there:
#     tools/gpu-build.sh                     # unpack into a private prefix, configure, build
#     tools/gpu-build.sh --test              # ... and run ctest (unit|validation|conformance|gpu)
#
# Options (step 2):
#   --prefix DIR     where the .deb files are unpacked (default /opt/rheo-deps, or
#                    $HOME/.cache/rheo-deps when /opt is not writable)
#   --build DIR      build folder (default build-gpu)
#   --plugins LIST   plugin folders to build, ';'-separated (default: all)
#   --arch N         CUDA architectures (default 90: H100/H200 sm_90 + PTX)
#   --targets "A B"  build only these targets (default: all)
#   --test           run ctest after building
#   --               everything after is passed to cmake's configure step
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
offline="$here/.offline"

# Debian 12 packages the GPU host lacks. Header-only or static; libtomlplusplus3 and
# libtinyobjloader2rc10 are the shared libraries behind their -dev packages.
packages=(libtomlplusplus-dev libtomlplusplus3 libeigen3-dev libboost1.74-dev libcli11-dev
          libgtest-dev libgmock-dev nlohmann-json3-dev libnanoflann-dev libtinyobjloader-dev
          libtinyobjloader2rc10)

die() { echo "gpu-build: error: $*" >&2; exit 1; }

if [[ "${1:-}" == "--download" ]]; then
  command -v apt-get >/dev/null || die "--download needs apt-get (a connected Debian 12 machine)"
  mkdir -p "$offline"
  (cd "$offline" && apt-get download "${packages[@]}")
  echo "gpu-build: $(ls "$offline"/*.deb | wc -l) packages in $offline ($(du -sh "$offline" | cut -f1))"
  exit 0
fi

prefix=""
build="$here/build-gpu"
plugins=""
arch=90
run_tests=0
targets=()
extra=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --prefix) prefix="$2"; shift 2 ;;
    --build) build="$2"; shift 2 ;;
    --plugins) plugins="$2"; shift 2 ;;
    --arch) arch="$2"; shift 2 ;;
    --targets) read -r -a targets <<< "$2"; shift 2 ;;
    --test) run_tests=1; shift ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,20p' "${BASH_SOURCE[0]}"; exit 0 ;;
    *) die "unknown option '$1' (valid: --download, --prefix, --build, --plugins, --arch, --targets, --test, --)" ;;
  esac
done

command -v cmake >/dev/null || die "cmake not found"
command -v nvcc >/dev/null || [[ -x /usr/local/cuda/bin/nvcc ]] ||
  die "nvcc not found: this script is for a CUDA host (elsewhere use tools/quickstart.sh)"
command -v nvcc >/dev/null || export PATH="/usr/local/cuda/bin:$PATH"
command -v dpkg >/dev/null || command -v dpkg-deb >/dev/null ||
  die "dpkg not found: unpack each .offline/*.deb with 'ar x' + 'tar xf data.tar.*' into the prefix"

shopt -s nullglob
debs=("$offline"/*.deb)
[[ ${#debs[@]} -gt 0 ]] || die "no .deb files in $offline: run 'tools/gpu-build.sh --download' on a connected Debian 12 machine first"

if [[ -z "$prefix" ]]; then
  if mkdir -p /opt/rheo-deps 2>/dev/null && [[ -w /opt/rheo-deps ]]; then prefix=/opt/rheo-deps
  else prefix="$HOME/.cache/rheo-deps"; fi
fi
mkdir -p "$prefix"
stamp="$prefix/.rheo-unpacked"
if [[ ! -f "$stamp" ]] || [[ -n "$(find "$offline" -name '*.deb' -newer "$stamp")" ]]; then
  for f in "${debs[@]}"; do dpkg -x "$f" "$prefix"; done
  touch "$stamp"
  echo "gpu-build: unpacked ${#debs[@]} packages into $prefix"
fi

prefix_path="$prefix/usr"
# pip PyTorch ships libtorch with its CMake package; only the agents plugin needs it.
if torch_dir=$(python3 -c 'import torch, os; print(os.path.dirname(torch.__file__))' 2>/dev/null); then
  prefix_path="$torch_dir;$prefix_path"
  echo "gpu-build: libtorch from $torch_dir"
else
  echo "gpu-build: no python3 torch found: plugins that need libtorch will fail to configure"
fi

generator=()
command -v ninja >/dev/null && generator=(-G Ninja)
cmake_args=(-S "$here" -B "$build" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release
            -DRHEO_CUDA=ON -DCMAKE_CUDA_ARCHITECTURES="$arch"
            -DCMAKE_PREFIX_PATH="$prefix_path")
[[ -n "$plugins" ]] && cmake_args+=(-DRHEO_PLUGINS="$plugins")
# CMake 4 refuses config files that declare compatibility with CMake < 3.5.
cmake_major=$(cmake --version | sed -n '1s/[^0-9]*\([0-9]*\).*/\1/p')
[[ "${cmake_major:-3}" -ge 4 ]] && cmake_args+=(-DCMAKE_POLICY_VERSION_MINIMUM=3.5)

cmake "${cmake_args[@]}" "${extra[@]}"
target_args=()
for t in "${targets[@]}"; do target_args+=(--target "$t"); done
cmake --build "$build" -j "$(nproc)" "${target_args[@]}"

if [[ $run_tests -eq 1 ]]; then
  (cd "$build" && ctest -L 'unit|validation|conformance|gpu' --output-on-failure -j "$(nproc)")
fi
echo "gpu-build: built into $build"
