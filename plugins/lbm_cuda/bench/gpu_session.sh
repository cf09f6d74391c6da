#!/usr/bin/env bash
# One GPU-host session for lbm_cuda: offline build (tools/gpu-build.sh), the unit and gpu tests,
# the benchmark table and `rheo bench fluid`. Logs go to $OUT (or ./gpu-out). Used for the numbers
# in docs/PERFORMANCE.md; each phase has its own time limit.
set -uo pipefail
out="${OUT:-$PWD/gpu-out}"
mkdir -p "$out"
build=build-gpu
steps="${BENCH_STEPS:-300}"
{
  nvidia-smi --query-gpu=name,memory.total,driver_version,clocks.max.sm,clocks.max.mem --format=csv
  git log -1 --format='commit %H %s' 2>/dev/null || true
  nvcc --version | tail -2; cmake --version | head -1; g++ --version | head -1
} > "$out/machine.txt" 2>&1
cat "$out/machine.txt"

timeout 420 tools/gpu-build.sh --plugins "lbm_cpu;lbm_cuda" --build "$build" \
  --targets "lbm_cuda_unit_tests lbm_cuda_gpu_tests lbm_cuda_bench rheo_plugin_lbm_cuda" \
  -- -DRHEO_CUDA_VERBOSE=ON > "$out/build.log" 2>&1
rc=$?
grep -E "Compiling entry|registers|bytes stack" "$out/build.log" | sed -E 's/.*entry function .(_Z[^ ]*). for.*/\1/' | paste - - - > "$out/ptxas.txt" || true
tail -5 "$out/build.log"
[[ $rc -eq 0 ]] || { echo "build failed rc=$rc"; grep -E "error" "$out/build.log" | head -30; exit 1; }

t="$build/plugins/lbm_cuda/tests"
timeout 60 "$t/lbm_cuda_unit_tests" > "$out/unit.log" 2>&1; echo "unit rc=$?"; tail -3 "$out/unit.log"
timeout 300 "$t/lbm_cuda_gpu_tests" ${GPU_TEST_FILTER:+--gtest_filter=$GPU_TEST_FILTER} > "$out/gpu_tests.log" 2>&1
echo "gpu tests rc=$?"
grep -E "^\[  (FAILED|PASSED|SKIPPED) |Failure|Expected|Which is|lattice|L2|rate error|drift|deviation|diverged|fp16" "$out/gpu_tests.log" | head -60

timeout 240 "$build/plugins/lbm_cuda/bench/lbm_cuda_bench" --steps "$steps" --blocks "${BENCH_BLOCKS:-128,256}" \
  > "$out/bench.jsonl" 2> "$out/bench.txt"
echo "bench rc=$?"; cat "$out/bench.txt"

# The host executable and the CPU plugin, for `rheo bench fluid` (its failure does not stop the rest).
[[ -n "${SKIP_HOST:-}" ]] && exit 0
timeout 200 cmake --build "$build" -j "$(nproc)" --target rheo rheo_plugin_lbm_cpu rheo-conformance lbm_cuda_gpu_guard > "$out/build_host.log" 2>&1 || echo "host build failed (see build_host.log)"
(cd "$build" && timeout 60 ctest -R 'conformance\.lbm_c' --output-on-failure 2>&1 | tail -15)
rheo="$build/host/rheo"
[[ -x "$rheo" ]] || rheo=$(find "$build" -maxdepth 3 -name rheo -type f -perm -u+x | head -1)
if [[ -n "$rheo" ]]; then
  for c in 256,256,256 200,200,50; do
    timeout 60 "$rheo" bench fluid --plugin lbm_cuda --cells $c --steps "$steps" --json 2>&1 | tail -1
  done > "$out/rheo_bench.jsonl"
  cat "$out/rheo_bench.jsonl"
fi
