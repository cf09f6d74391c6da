#!/bin/sh
# Session-2 SAC update (commit 6b641c8) against this checkout's, interleaved in one run so that
# the ratio is fair on a shared machine: for each round and each case (ATS obs 15 / act 4 and
# pendulum 3 / 1; float32 and bf16_hidden; THREADS threads), the old and the new bench binary run
# back to back (order alternating by round), each line with the 1-minute load average.
#   tools/bench_before_after.sh NEW_BENCH [ROUNDS] [UPDATES] [THREADS]
# NEW_BENCH: build-sac/plugins/agents/rheo_agents_bench. The old binary is built once (from
# `git archive 6b641c8`, agents only) into $RHEO_BASELINE_DIR (default /tmp/rheo_sac_baseline),
# unless $RHEO_OLD_BENCH names an old binary already built.
set -eu
new=$1
rounds=${2:-3}
updates=${3:-300}
threads=${4:-2}
here=$(cd "$(dirname "$0")" && pwd)
repo=$(git -C "$here" rev-parse --show-toplevel)
base=${RHEO_BASELINE_DIR:-/tmp/rheo_sac_baseline}
old=${RHEO_OLD_BENCH:-$base/build/plugins/agents/rheo_agents_bench}
if [ ! -x "$old" ]; then
  mkdir -p "$base/src"
  git -C "$repo" archive 6b641c8 | tar -x -C "$base/src"
  cmake -S "$base/src" -B "$base/build" -DCMAKE_BUILD_TYPE=Release -DRHEO_CUDA=OFF -DRHEO_PLUGINS=agents > "$base/configure.log"
  nice cmake --build "$base/build" --target rheo_agents_bench -j2 > "$base/build.log"
fi
export OPENBLAS_NUM_THREADS=1
echo "commit $(git -C "$repo" rev-parse --short HEAD) vs 6b641c8; $(nproc) cores; $threads threads; $updates updates per run"
echo "round case version load1 wall_ms cpu_ms"
r=1
while [ "$r" -le "$rounds" ]; do
  for case in "15 4 f32" "15 4 bf16" "3 1 f32" "3 1 bf16"; do
    set -- $case
    mode=""
    [ "$3" = bf16 ] && mode=bf16
    if [ $((r % 2)) -eq 1 ]; then order="old new"; else order="new old"; fi
    for v in $order; do
      bin=$old
      [ "$v" = new ] && bin=$new
      load=$(cut -d' ' -f1 /proc/loadavg)
      line=$("$bin" "$1" "$2" "$threads" "$updates" 256 $mode 2>&1 | grep '^sac update')
      wall=$(echo "$line" | sed -n 's/.*: \([0-9.]*\) ms wall, \([0-9.]*\) ms cpu per update.*/\1/p')
      cpu=$(echo "$line" | sed -n 's/.*: \([0-9.]*\) ms wall, \([0-9.]*\) ms cpu per update.*/\2/p')
      echo "$r obs$1/act$2/$3 $v $load $wall $cpu"
    done
  done
  r=$((r + 1))
done
