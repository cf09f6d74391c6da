#!/usr/bin/env bash
# The paper's three stages with the real runner, fluid, coupler and fish on a coarse CPU grid:
# sac with the oracle flow (train) -> flow_estimator on its replay buffer (train_estimator) ->
# estimated_flow_controller (simulate). Checks each stage's outputs, not learning quality.
#   ats_pipeline.sh RHEO PLUGIN_DIRS SCENE_DIR WORK_DIR     (PLUGIN_DIRS: colon-separated)
set -euo pipefail
rheo=$1 scenes=$3 work=$4
path_args=()
IFS=: read -ra dirs <<< "$2"
for d in "${dirs[@]}"; do path_args+=(--plugin-path "$d"); done
export OPENBLAS_NUM_THREADS=1
rm -rf "$work"
mkdir -p "$work"
for s in fce mu_hat; do sed "s|PIPELINE_DIR|$work|g" "$scenes/ats_pipeline_$s.toml" > "$work/$s.toml"; done

"$rheo" run "$scenes/ats_pipeline_fic.toml" --out "$work/fic" "${path_args[@]}" --quiet
test -f "$work/fic/checkpoints/latest/agent/checkpoint.npz" || { echo "FAIL: no sac checkpoint"; exit 1; }

"$rheo" run "$work/fce.toml" --out "$work/fce" "${path_args[@]}" --quiet
test -f "$work/fce/checkpoints/latest/agent/estimator.npz" || { echo "FAIL: no estimator.npz"; exit 1; }
echo "estimator metrics:"; cat "$work/fce/estimator_metrics.csv"

"$rheo" run "$work/mu_hat.toml" --out "$work/mu_hat" "${path_args[@]}" --quiet
rows=$(grep -c ',simulate,' "$work/mu_hat/episodes.csv" || true)
[ "${rows:-0}" -eq 1 ] || { echo "FAIL: expected one simulated episode, found ${rows:-0}"; exit 1; }
if grep -qi 'nan' "$work/mu_hat/episodes.csv"; then echo "FAIL: non-finite values in episodes.csv"; exit 1; fi
echo "ok: pi_o(mu_hat) ran an episode:"; cat "$work/mu_hat/episodes.csv"
