#!/bin/sh
# run_fuzz.sh RHEO FUZZER WORKDIR SECONDS SEED_DIR... : the fuzz.scene CTest entry.
# The plugin schemas come from `rheo plugins --json`; new inputs go to WORKDIR/corpus (the seed
# folders are read, never written). Fails on any crash, leak, UB or violated property.
set -eu
rheo=$1; fuzzer=$2; work=$3; seconds=$4; shift 4
rm -rf "$work"
mkdir -p "$work/corpus"
# Exit 1 (a refused library) still prints the plugins that did load.
"$rheo" plugins --json > "$work/schemas.json" || true
seeds=""
for d in "$@"; do [ -d "$d" ] && seeds="$seeds $d"; done
echo "fuzzing for $seconds s; seeds:$seeds"
# shellcheck disable=SC2086
RHEO_FUZZ_SCHEMAS="$work/schemas.json" exec "$fuzzer" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
  -max_len=8192 -print_final_stats=1 -artifact_prefix="$work/" "$work/corpus" $seeds
