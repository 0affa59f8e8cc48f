#!/usr/bin/env bash
# Records the CPU scaling-in-K study: runs miso_bench (BM_cpu_*) into
# bench/results/<date>_cpu_kscaling.json with the machine, commit, load and command in the JSON's
# context, the cart-pole cost-vs-K eval sweep into bench/results/<date>_cpu_cost_vs_K_cartpole.json,
# and the report (bench/results/<date>_kscaling.md + charts) over these and any GPU file of the day
# (bench/results/cuda_<date>_*_kscaling.json).
# Usage: bench/scripts/run_kscaling.sh [build-dir] [repetitions] [benchmark filter] [suffix]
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
# --benchmark_context takes key=value pairs separated by commas, so commas inside values become ';'.
load_before=$(uptime | sed 's/.*load average: //; s/,/;/g')
cmd="$build/bin/miso_bench --benchmark_filter=$filter --benchmark_repetitions=$reps --benchmark_out=$json"
echo "running: $cmd (load before: $load_before)" >&2
"$build/bin/miso_bench" --benchmark_filter="$filter" --benchmark_repetitions="$reps" \
  --benchmark_out="$json.partial" --benchmark_out_format=json \
  --benchmark_context="cpu=$cpu ($(nproc) cores),commit=$commit,uptime=before: $load_before,command=$cmd,date=$(date -u +%FT%TZ)" \
  > "$out/${date}_cpu_kscaling${suffix}.txt"
load_after=$(uptime | sed 's/.*load average: //; s/,/;/g')
# The load after the run goes into the context too (the JSON is ours to amend before it is published).
sed -i "0,/\"uptime\": \"before: /s//\"uptime\": \"after: $load_after; before: /" "$json.partial"
mv "$json.partial" "$json"
echo "wrote $json (load after: $load_after)" >&2
