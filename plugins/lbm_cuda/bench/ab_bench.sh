#!/usr/bin/env bash
# A change against a baseline on one card: this checkout (B) and a baseline source tree (A) built
# side by side, the benchmark cases run interleaved (A B A B ...), per case the median MLUPS of each
# and B/A. Kernel timings of this family move by 1-6% between cards and from layout alone, so a
# change is only judged against its baseline measured in the same run.
#
# Step 1, on the connected machine, inside the checkout (both folders are git-ignored):
#     tools/gpu-build.sh --download                 # .offline/, once
#     plugins/lbm_cuda/bench/ab_bench.sh --prepare REV   # the baseline tree: git archive REV -> .ab-base/
# Step 2, on the GPU host (carry .offline and .ab-base), from the checkout:
#     plugins/lbm_cuda/bench/ab_bench.sh [--rounds N] [--steps N] [--case C]... [--tests] [--budget S]
#
#   --rounds N   interleaved rounds (default 2)
#   --steps N    steps per case (default 500)
#   --case C     a bench case (repeatable; default: the issue-4 table's cases, see below)
#   --tests      then run this checkout's lbm_cuda_gpu_tests (GPU_TEST_FILTER env: a gtest filter)
#   --budget S   start no further round after S seconds (default 420; a command may run 600 s)
# Results: $OUT/ab.tgz (build logs, every bench's JSON lines and table, summary.txt), rewritten
# after every phase so that a run cut short still returns what it did.
set -uo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)
base="$root/.ab-base"
die() { echo "ab_bench: error: $*" >&2; exit 2; }

if [[ "${1:-}" == "--prepare" ]]; then
  [[ $# -eq 2 ]] || die "--prepare takes one revision (e.g. --prepare HEAD~1)"
  git -C "$root" rev-parse --verify --quiet "$2^{commit}" >/dev/null || die "'$2' is not a commit of $root"
  rm -rf "$base" && mkdir -p "$base"
  git -C "$root" archive "$2" | tar -x -C "$base"
  git -C "$root" rev-parse "$2" > "$base/.ab-revision"
  echo "ab_bench: baseline $(cat "$base/.ab-revision") in $base ($(du -sh "$base" | cut -f1)); carry .ab-base and .offline"
  exit 0
fi

rounds=2 steps=500 tests=0 budget=420 cases=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --rounds) rounds="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --case) cases+=("$2"); shift 2 ;;
    --tests) tests=1; shift ;;
    --budget) budget="$2"; shift 2 ;;
    -h|--help) sed -n '2,20p' "${BASH_SOURCE[0]}"; exit 0 ;;
    *) die "unknown option '$1' (valid: --prepare REV, --rounds, --steps, --case, --tests, --budget)" ;;
  esac
done
[[ "$rounds" =~ ^[1-9][0-9]*$ ]] || die "--rounds must be a positive integer, got '$rounds'"
[[ "$steps" =~ ^[1-9][0-9]*$ ]] || die "--steps must be a positive integer, got '$steps'"
[[ "$budget" =~ ^[0-9]+$ ]] || die "--budget must be seconds, got '$budget'"
[[ -d "$base/plugins/lbm_cuda" ]] || die "no baseline tree in $base: run '--prepare REV' on the connected machine and carry .ab-base"
[[ -d "$root/.offline" ]] || die "no .offline/ in $root: run 'tools/gpu-build.sh --download' and carry .offline"
if [[ ${#cases[@]} -eq 0 ]]; then
  cases=(d3q19_fp32_les_256 d3q19_fp32_les_force_256 d3q19_fp16_les_256 d3q27_fp32_les_256
         d3q27_fp16_les_256 d3q19_fp32_les_paper d3q19_fp32_les_force_fields_paper d3q19_fp16_les_paper
         d3q19_fp16_les_force_fields_paper d3q19_fp16_les_periodic_256)
fi

out="${OUT:-$root/ab-out}"; work="$root/build-ab"; logs="$work/logs"
rm -rf "$logs"; mkdir -p "$out" "$logs"   # a rerun must not summarise an earlier run's rounds
save() { tar -czf "$out/ab.tgz" -C "$logs" . 2>/dev/null || true; }
trap save EXIT
[[ -d "$base/.offline" ]] || cp -r "$root/.offline" "$base/.offline"
{
  (nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.sm --format=csv) 2>&1 || echo "nvidia-smi failed"
  echo "A (baseline): $(cat "$base/.ab-revision" 2>/dev/null || echo unknown)"
  echo "B (this checkout): $(git -C "$root" rev-parse HEAD 2>/dev/null || echo unknown)"
} | tee "$logs/machine.txt"

# Both builds at once, each with its own dependency prefix (no race on the unpacking).
t0=$SECONDS
targets_b="lbm_cuda_bench"; [[ $tests -eq 1 ]] && targets_b="lbm_cuda_bench lbm_cuda_gpu_tests"
build() {  # tree, name, targets
  timeout 400 "$1/tools/gpu-build.sh" --prefix "$work/deps-$2" --build "$work/$2" --plugins "lbm_cpu;lbm_cuda" \
    --targets "$3" -- -DRHEO_CUDA_REGISTER_SWEEP=OFF > "$logs/build-$2.log" 2>&1
  echo "build $2 rc=$? after $((SECONDS - t0)) s"
}
build "$base" A lbm_cuda_bench & build "$root" B "$targets_b" & wait
save
for v in A B; do
  [[ -x "$work/$v/plugins/lbm_cuda/bench/lbm_cuda_bench" ]] || { tail -20 "$logs/build-$v.log"; die "build $v failed (log: build-$v.log in $out/ab.tgz)"; }
done

case_args=(); for c in "${cases[@]}"; do case_args+=(--case "$c"); done
for ((r = 1; r <= rounds; ++r)); do
  if (( r > 1 && SECONDS - t0 > budget )); then echo "round $r not started: $((SECONDS - t0)) s > --budget $budget"; break; fi
  for v in A B; do
    timeout 300 "$work/$v/plugins/lbm_cuda/bench/lbm_cuda_bench" --steps "$steps" "${case_args[@]}" \
      > "$logs/bench-$v-$r.jsonl" 2> "$logs/bench-$v-$r.txt"
    rc=$?
    echo "bench $v round $r rc=$rc after $((SECONDS - t0)) s"
    [[ $rc -eq 0 ]] || grep -iE "error|fail" "$logs/bench-$v-$r.txt" | head -3
    save
  done
done

python3 - "$logs" > "$logs/summary.txt" <<'EOF'
import glob, json, os, statistics, sys
logs = sys.argv[1]
mlups = {}  # (case, variant) -> [MLUPS per round]
copy = []
for path in sorted(glob.glob(os.path.join(logs, "bench-*.jsonl"))):
    variant = os.path.basename(path).split("-")[1]
    for line in open(path):
        try:
            d = json.loads(line)
        except ValueError:
            continue
        mlups.setdefault((d["case"], variant), []).append(d["mlups"])
        copy.append(d["copy_gbps"])
cases = sorted({c for c, _ in mlups}, key=lambda c: min(i for i, (cc, _) in enumerate(mlups) if cc == c))
print("case                                  A median    B median      B/A   (rounds: A | B)")
for c in cases:
    a, b = mlups.get((c, "A"), []), mlups.get((c, "B"), [])
    ma = statistics.median(a) if a else float("nan")
    mb = statistics.median(b) if b else float("nan")
    ratio = f"{mb / ma:8.4f}" if a and b else "     n/a"
    print(f"{c:36s} {ma:10.0f}  {mb:10.0f}  {ratio}   ({' '.join(f'{x:.0f}' for x in a)} | {' '.join(f'{x:.0f}' for x in b)})")
if not mlups:
    print("no bench results (see bench-*.txt)")
if copy:
    print(f"copy bandwidth in the same runs: {min(copy):.0f}-{max(copy):.0f} GB/s")
EOF
cat "$logs/summary.txt"
save

if [[ $tests -eq 1 ]]; then
  timeout 300 "$work/B/plugins/lbm_cuda/tests/lbm_cuda_gpu_tests" ${GPU_TEST_FILTER:+--gtest_filter="$GPU_TEST_FILTER"} \
    > "$logs/gpu_tests.log" 2>&1
  echo "gpu tests (B) rc=$? after $((SECONDS - t0)) s"
  grep -E "^\[  (FAILED|PASSED) |Failure|max \|u_gpu" "$logs/gpu_tests.log" | head -20
  save
fi
