#!/usr/bin/env bash
# Quality vs K: `miso eval --K-sweep` on cart-pole (the task with bundled MISO models at every K:
# miso-wta-K{1,2,4,8,16} and miso-wta at 32), one-off, multiple optimizers, MISO and the baselines.
# Writes bench/results/<date>_cpu_cost_vs_K_cartpole.{json,txt,svg,csv}.
# Usage: bench/scripts/run_cost_vs_K.sh [build-dir] [episodes]
set -euo pipefail
cd "$(dirname "$0")/../.."
build=${1:-build}
episodes=${2:-10}
date=$(date -u +%Y-%m-%d)
base=bench/results/${date}_cpu_cost_vs_K_cartpole
cmd="$build/bin/miso eval --task cartpole --setting one-off --mode multiple --methods warm-start-perturb,regression-perturb,ensemble,miso-wta,miso-wta-star --K-sweep 1,2,4,8,16,32 --episodes $episodes --json $base.json --svg $base.svg"
{ echo "command: $cmd"; echo "commit: $(git rev-parse --short HEAD)"; echo "cpu: $(lscpu | sed -n 's/^Model name: *//p' | head -1) ($(nproc --all) cores)"
  echo "load before: $(uptime | sed 's/.*load average: //')"; } > "$base.txt"
$cmd >> "$base.txt"
echo "load after: $(uptime | sed 's/.*load average: //')" >> "$base.txt"
echo "wrote $base.json" >&2
