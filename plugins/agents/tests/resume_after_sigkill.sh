#!/usr/bin/env bash
# A SAC run killed with SIGKILL mid-training and resumed with `rheo run --resume` continues
# exactly: with one thread its learning_curve.csv and agent_metrics.csv equal those of an
# uninterrupted run of the same scene and seed, byte for byte.
#   resume_after_sigkill.sh RHEO PLUGIN_DIR SCENE WORK_DIR
set -euo pipefail
rheo=$1 plugins=$2 scene=$3 work=$4
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
rm -rf "$work"
mkdir -p "$work"

"$rheo" run "$scene" --out "$work/full" --plugin-path "$plugins" --quiet

"$rheo" run "$scene" --out "$work/killed" --plugin-path "$plugins" --quiet &
pid=$!
train_episodes() { local n; n=$(grep -c ',train,' "$1/episodes.csv" 2>/dev/null || true); echo "${n:-0}"; }
# Kill once at least 3 checkpoints exist (runner.txt records the next episode), mid-episode.
for _ in $(seq 1 1200); do
  if [ -f "$work/killed/checkpoints/latest/runner.txt" ] &&
     [ "$(train_episodes "$work/killed")" -ge 3 ]; then
    break
  fi
  if ! kill -0 "$pid" 2>/dev/null; then echo "FAIL: the run ended before it could be killed"; exit 1; fi
  sleep 0.1
done
sleep 0.3
if ! kill -0 "$pid" 2>/dev/null; then echo "FAIL: the run ended before it could be killed"; exit 1; fi
kill -KILL "$pid"
wait "$pid" 2>/dev/null || true
echo "killed after $(train_episodes "$work/killed") training episodes"

# The first training episode was checkpointed before the kill: a real resume keeps its row (its
# wall_time differs from run to run), a restart from scratch would rewrite it.
head -n 2 "$work/killed/episodes.csv" > "$work/before_resume.csv"

"$rheo" run --resume "$work/killed" --plugin-path "$plugins" --quiet

status=0
if ! cmp -s "$work/before_resume.csv" <(head -n 2 "$work/killed/episodes.csv"); then
  echo "FAIL: episodes written before the kill were rewritten: the run restarted instead of resuming"
  status=1
fi

for f in learning_curve.csv agent_metrics.csv; do
  if cmp -s "$work/full/$f" "$work/killed/$f"; then
    echo "ok: $f identical ($(wc -l < "$work/full/$f") lines)"
  else
    echo "FAIL: $f differs between the uninterrupted and the resumed run"
    diff "$work/full/$f" "$work/killed/$f" | head -20 || true
    status=1
  fi
done
exit $status
