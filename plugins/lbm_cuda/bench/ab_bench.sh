#!/usr/bin/env bash
# A change against a baseline on one card: this checkout (B) and a baseline source tree (A) built
# side by side, the benchmark cases run interleaved (A B A B ...), per case the median MLUPS of each
# and B/A. Kernel timings of this family move by 1-6% between cards and from layout alone, so a
# change is only judged against its baseline measured in the same run. Further variants (trees in
# .ab-NAME/) are built and run alongside, each against A: one device run for several candidates.
#
# Step 1, on the connected machine, inside the checkout (the folders are git-ignored):
#     tools/gpu-build.sh --download                 # .offline/, once
#     plugins/lbm_cuda/bench/ab_bench.sh --prepare REV   # the baseline tree: git archive REV -> .ab-base/
#     plugins/lbm_cuda/bench/ab_bench.sh --prepare REV NAME   # optional: a further variant -> .ab-NAME/
# Step 2, on the GPU host (carry .offline, .ab-base and any .ab-NAME), from the checkout:
#     plugins/lbm_cuda/bench/ab_bench.sh [--rounds N] [--steps N] [--case C]... [--tests] [--budget S]
#
#   --rounds N   interleaved rounds (default 2)
#   --steps N    steps per case (default 500)
#   --case C     a bench case (repeatable; default: the issue-4 table's cases, see below)
#   --tests      then run this checkout's lbm_cuda_gpu_tests (GPU_TEST_FILTER env: a gtest filter)
#   --tests-all  every tree's lbm_cuda_gpu_tests (A, the .ab-NAME variants, B): when any may land
#   --budget S   start no further round after S seconds (default 420; a command may run 600 s)
# Results: $OUT/ab.tgz (build logs, every bench's JSON lines and table, summary.txt), rewritten
# after every phase so that a run cut short still returns what it did.
set -uo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)
base="$root/.ab-base"
die() { echo "ab_bench: error: $*" >&2; exit 2; }

if [[ "${1:-}" == "--prepare" ]]; then
  [[ $# -eq 2 || $# -eq 3 ]] || die "--prepare takes a revision and an optional variant name (e.g. --prepare HEAD~1)"
  name="${3:-base}"
  [[ "$name" =~ ^[a-z0-9_]+$ && "$name" != "a" && "$name" != "b" ]] ||
    die "variant name '$name': lower-case letters, digits and _ only, not a or b (those are the baseline and this checkout)"
  git -C "$root" rev-parse --verify --quiet "$2^{commit}" >/dev/null || die "'$2' is not a commit of $root"
  tree="$root/.ab-$name"
  rm -rf "$tree" && mkdir -p "$tree"
  git -C "$root" archive "$2" | tar -x -C "$tree"
  git -C "$root" rev-parse "$2" > "$tree/.ab-revision"
  echo "ab_bench: $name = $(cat "$tree/.ab-revision") in $tree ($(du -sh "$tree" | cut -f1)); carry .ab-$name and .offline"
  exit 0
fi

rounds=2 steps=500 tests=0 tests_all=0 budget=420 cases=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --rounds) rounds="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --case) cases+=("$2"); shift 2 ;;
    --tests) tests=1; shift ;;
    --tests-all) tests=1; tests_all=1; shift ;;
    --budget) budget="$2"; shift 2 ;;
    -h|--help) sed -n '2,20p' "${BASH_SOURCE[0]}"; exit 0 ;;
    *) die "unknown option '$1' (valid: --prepare REV, --rounds, --steps, --case, --tests, --tests-all, --budget)" ;;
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

# The trees: A the baseline, then each .ab-NAME variant, B this checkout (bench order within a round).
names=(A); trees=("$base")
for d in "$root"/.ab-*/; do
  n=$(basename "$d"); n="${n#.ab-}"
  [[ "$n" == "base" ]] && continue
  [[ "$n" =~ ^[a-z0-9_]+$ ]] || die "variant folder .ab-$n: name not of [a-z0-9_]"
  names+=("$n"); trees+=("${d%/}")
done
names+=(B); trees+=("$root")

out="${OUT:-$root/ab-out}"; work="$root/build-ab"; logs="$work/logs"
rm -rf "$logs"; mkdir -p "$out" "$logs"   # a rerun must not summarise an earlier run's rounds
save() { tar -czf "$out/ab.tgz" -C "$logs" . 2>/dev/null || true; }
trap save EXIT
for t in "${trees[@]}"; do [[ -d "$t/.offline" ]] || cp -r "$root/.offline" "$t/.offline"; done
{
  (nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.sm --format=csv) 2>&1 || echo "nvidia-smi failed"
  # The digest of the sources the step kernels are built from identifies what ran, also where the
  # GPU host's copy of the checkout carries stale git metadata (run D reported an older HEAD).
  for ((k = 0; k < ${#names[@]}; ++k)); do
    digest=$(cd "${trees[k]}" && find plugins/lbm_cuda/src plugins/lbm_cpu/include -type f | LC_ALL=C sort |
             xargs sha1sum | sha1sum | cut -c1-12)
    rev=$(cat "${trees[k]}/.ab-revision" 2>/dev/null || echo "the working tree")
    echo "${names[k]}: ${rev}, kernel sources sha1 ${digest}"
  done
} | tee "$logs/machine.txt"

# All builds at once, each with its own dependency prefix (no race on the unpacking).
t0=$SECONDS
targets_b="lbm_cuda_bench"; [[ $tests -eq 1 ]] && targets_b="lbm_cuda_bench lbm_cuda_gpu_tests"
targets_other="lbm_cuda_bench"; [[ $tests_all -eq 1 ]] && targets_other="$targets_b"
build() {  # tree, name, targets
  timeout 400 "$1/tools/gpu-build.sh" --prefix "$work/deps-$2" --build "$work/$2" --plugins "lbm_cpu;lbm_cuda" \
    --targets "$3" -- -DRHEO_CUDA_REGISTER_SWEEP=OFF > "$logs/build-$2.log" 2>&1
  echo "build $2 rc=$? after $((SECONDS - t0)) s"
}
for ((k = 0; k < ${#names[@]}; ++k)); do
  targets="$targets_other"; [[ "${names[k]}" == B ]] && targets="$targets_b"
  build "${trees[k]}" "${names[k]}" "$targets" &
done
wait
save
for v in "${names[@]}"; do
  [[ -x "$work/$v/plugins/lbm_cuda/bench/lbm_cuda_bench" ]] || { tail -20 "$logs/build-$v.log"; die "build $v failed (log: build-$v.log in $out/ab.tgz)"; }
done

case_args=(); for c in "${cases[@]}"; do case_args+=(--case "$c"); done
for ((r = 1; r <= rounds; ++r)); do
  if (( r > 1 && SECONDS - t0 > budget )); then echo "round $r not started: $((SECONDS - t0)) s > --budget $budget"; break; fi
  for v in "${names[@]}"; do
    timeout 300 "$work/$v/plugins/lbm_cuda/bench/lbm_cuda_bench" --steps "$steps" "${case_args[@]}" \
      > "$logs/bench-$v-$r.jsonl" 2> "$logs/bench-$v-$r.txt"
    rc=$?
    echo "bench $v round $r rc=$rc after $((SECONDS - t0)) s"
    [[ $rc -eq 0 ]] || grep -iE "error|fail" "$logs/bench-$v-$r.txt" | head -3
    save
  done
done

python3 - "$logs" "${names[@]}" > "$logs/summary.txt" <<'EOF'
import glob, json, os, statistics, sys
logs, names = sys.argv[1], sys.argv[2:]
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
others = names[1:]
print(f"{'case':36s} {'A median':>10s}" + "".join(f"  {v + ' median':>10s} {v + '/A':>8s}" for v in others)
      + "   (rounds: " + " | ".join(names) + ")")
for c in cases:
    a = mlups.get((c, "A"), [])
    ma = statistics.median(a) if a else float("nan")
    line = f"{c:36s} {ma:10.0f}"
    for v in others:
        b = mlups.get((c, v), [])
        mb = statistics.median(b) if b else float("nan")
        line += f"  {mb:10.0f} " + (f"{mb / ma:8.4f}" if a and b else "     n/a")
    rounds = " | ".join(" ".join(f"{x:.0f}" for x in mlups.get((c, v), [])) for v in names)
    print(f"{line}   ({rounds})")
if not mlups:
    print("no bench results (see bench-*.txt)")
if copy:
    print(f"copy bandwidth in the same runs: {min(copy):.0f}-{max(copy):.0f} GB/s")
EOF
cat "$logs/summary.txt"
save

test_variants=(); [[ $tests_all -eq 1 ]] && test_variants=("${names[@]}"); [[ $tests_all -eq 0 && $tests -eq 1 ]] && test_variants=(B)
for v in "${test_variants[@]}"; do
  timeout 300 "$work/$v/plugins/lbm_cuda/tests/lbm_cuda_gpu_tests" ${GPU_TEST_FILTER:+--gtest_filter="$GPU_TEST_FILTER"} \
    > "$logs/gpu_tests-$v.log" 2>&1
  echo "gpu tests ($v) rc=$? after $((SECONDS - t0)) s"
  grep -E "^\[  (FAILED|PASSED) |Failure|max \|u_gpu" "$logs/gpu_tests-$v.log" | head -20
  save
done
