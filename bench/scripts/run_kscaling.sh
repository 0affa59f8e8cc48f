#!/usr/bin/env bash
# Records one CPU benchmark run: miso_bench (BM_cpu_* by default) into
# bench/results/<date>_cpu_kscaling<suffix>.json (+ .txt console table), with the CPU model, commit
# (+local-changes when the tree differs from it), date, the exact command and the load averages
# before/after in the JSON's "context". Needs jq. Quality vs K: run_cost_vs_K.sh; the report:
# `miso bench-report` (bench/README.md).
# Usage: [OMP_NUM_THREADS=n] bench/scripts/run_kscaling.sh [build-dir] [repetitions] [benchmark filter] [suffix]
#   suffix names a partial run (e.g. "_heavy") so several filtered runs can be recorded side by side.
set -euo pipefail
cd "$(dirname "$0")/../.."
build=${1:-build}
reps=${2:-3}
filter=${3:-BM_cpu_}
suffix=${4:-}
date=$(date -u +%Y-%m-%d)
out=bench/results
json=$out/${date}_cpu_kscaling${suffix}.json
cpu=$(lscpu | sed -n 's/^Model name: *//p' | head -1)
commit=$(git rev-parse --short HEAD)$(git diff --quiet HEAD -- bench host kernels || echo "+local-changes")
load_before=$(uptime | sed 's/.*load average: //')
cmd="${OMP_NUM_THREADS:+OMP_NUM_THREADS=$OMP_NUM_THREADS }$build/bin/miso_bench --benchmark_filter='$filter' --benchmark_repetitions=$reps --benchmark_out=$json --benchmark_out_format=json"
echo "running: $cmd (load before: $load_before)" >&2
# --benchmark_context takes key=value pairs separated by commas, so only values free of '=' and ','
# go there; the command and the load averages are added to the context afterwards.
"$build/bin/miso_bench" --benchmark_filter="$filter" --benchmark_repetitions="$reps" \
  --benchmark_out="$json.partial" --benchmark_out_format=json \
  --benchmark_context="cpu=$cpu ($(nproc --all) cores),commit=$commit,date=$(date -u +%FT%TZ),omp_num_threads=${OMP_NUM_THREADS:-unset}" \
  > "$out/${date}_cpu_kscaling${suffix}.txt"
load_after=$(uptime | sed 's/.*load average: //')
jq --arg cmd "$cmd" --arg load "before: $load_before; after: $load_after" \
  '.context.command = $cmd | .context.uptime = $load' "$json.partial" > "$json.tmp"
rm "$json.partial"
mv "$json.tmp" "$json"
echo "wrote $json (load after: $load_after)" >&2
