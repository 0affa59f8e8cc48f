#!/usr/bin/env bash
# Regenerates bench/results/experiments.md: every method on cart-pole, reacher and driving, single and
# multiple optimizers, one-off and sequential, with the bundled models, plus the pictures. Test seeds
# start at 1000000 (training data uses seeds below). Usage: python_free_tools/run_experiments.sh [miso] [episodes]
set -euo pipefail
cd "$(dirname "$0")/.."
miso=${1:-build/bin/miso}
episodes=${2:-10}
out=bench/results/experiments
mkdir -p "$out"
methods=warm-start,warm-start-perturb,regression,regression-perturb,multi-output,ensemble,miso-pd,miso-wta,miso-mix,miso-pd-star,miso-wta-star,miso-mix-star,oracle
md=bench/results/experiments.md.tmp
{
  echo "# Experiments"
  echo
  echo "Made by \`python_free_tools/run_experiments.sh $miso $episodes\` at commit $(git rev-parse --short HEAD) on"
  echo "$(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)), $(date -u +%Y-%m-%d), with the bundled"
  echo "models (python_free_tools/models/TRAINING.md: small models trained on small data). K = 32 (MISO*: 33, the warm"
  echo "start is candidate 0; the ensemble is 32 members). Cost = the optimizer's objective J of the returned solution;"
  echo "one-off: mean +- SE over the instances of $episodes warm-start test episodes; sequential: mean over steps, then"
  echo "mean +- SE over $episodes episodes. '<= warm start': share of instances (steps) where the method's final cost is not"
  echo "above the warm start's on the same instance. Budgets: the paper's online presets (oracle: the oracle preset)."
  echo
} > "$md"
for task in cartpole reacher driving; do
  for setting in one-off sequential; do
    for mode in single multiple; do
      name=${task}_${setting}_${mode}
      echo "running $name" >&2
      "$miso" eval --task "$task" --setting "$setting" --mode "$mode" --methods "$methods" --K 32 \
        --episodes "$episodes" --json "$out/$name.json" --svg "$out/${name}_argmin.svg" > "$out/$name.txt" 2>/dev/null
      { echo "## $task, $setting, $mode"; echo; echo '```'; cat "$out/$name.txt"; echo '```'; echo; } >> "$md"
    done
  done
done
mv "$md" bench/results/experiments.md
