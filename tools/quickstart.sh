#!/usr/bin/env bash
# From a fresh clone: install the dependencies, build Rheo (Release, build/), run the quickstart
# scene and say where its outputs went.
set -euo pipefail
cd "$(dirname "$0")/.."

tools/install-deps.sh

build="${RHEO_BUILD_DIR:-build}"
export OPENBLAS_NUM_THREADS=1
# shellcheck disable=SC2086
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release ${RHEO_CMAKE_ARGS:-}
cmake --build "$build" -j "${RHEO_JOBS:-2}"

out="runs/quickstart-$(date -u +%Y%m%dT%H%M%SZ)"
"$build/bin/rheo" run scenes/quickstart.toml --out "$out"
echo
echo "quickstart: outputs in $out/ (resolved.toml, episodes.csv, trajectories/, plots/)"
