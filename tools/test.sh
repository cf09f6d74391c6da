#!/usr/bin/env bash
# Builds Rheo (Release, build/) and runs every test labelled unit, validation or conformance.
#   tools/test.sh              the README's test command; .ci/run calls it
#   tools/test.sh --sanitize   AddressSanitizer + UndefinedBehaviorSanitizer build (build-sanitize/),
#                              unit and conformance tests
# Environment: RHEO_BUILD_DIR (build folder), RHEO_JOBS (parallel jobs, default 2),
#              RHEO_CMAKE_ARGS (extra configure arguments, e.g. -DRHEO_CUDA=OFF).
set -euo pipefail
cd "$(dirname "$0")/.."

sanitize=0
[ "${1:-}" = "--sanitize" ] && sanitize=1

tools/install-deps.sh

jobs="${RHEO_JOBS:-2}"
# OpenBLAS threads fighting OpenMP threads slow libtorch down several times (REFERENCES.md §7).
export OPENBLAS_NUM_THREADS=1
if [ $sanitize -eq 1 ]; then
  build="${RHEO_BUILD_DIR:-build-sanitize}"
  labels='unit|conformance'
  extra=(-DRHEO_SANITIZE=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo)
  export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}"
  export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$PWD/tools/lsan.supp:print_suppressions=0}"
  export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
else
  build="${RHEO_BUILD_DIR:-build}"
  labels='unit|validation|conformance'
  extra=(-DCMAKE_BUILD_TYPE=Release)
fi

# shellcheck disable=SC2086
cmake -S . -B "$build" -G Ninja "${extra[@]}" ${RHEO_CMAKE_ARGS:-}
cmake --build "$build" -j "$jobs"
ctest --test-dir "$build" -L "$labels" --output-on-failure -j "$jobs" | tee "$build/ctest-summary.log"

# CTest hides a skipped test's output: print why each one skipped (e.g. no GPU on this machine).
sed -n 's/^[[:space:]]*[0-9][0-9]* - \(.*\) (Skipped)$/\1/p' "$build/ctest-summary.log" | while read -r name; do
  reason=$(ctest --test-dir "$build" -R "^${name//./\\.}\$" -V 2>&1 | sed -n 's/^[0-9][0-9]*: //p' | grep -i 'skip' | tail -1 || true)
  echo "skipped: $name: ${reason:-no reason printed}"
done
