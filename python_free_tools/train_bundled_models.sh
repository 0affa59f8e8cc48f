#!/usr/bin/env bash
# Regenerates the bundled models in python_free_tools/models/<task>/ with miso's own tools, at a size a
# 2-core CPU finishes in minutes: datagen on training seeds (test seeds start at 1000000), then the
# regression model, an ensemble, multi-output regression and MISO pd/wta/mix, all for K = 32.
# Usage: python_free_tools/train_bundled_models.sh [build/bin/miso] ; writes models/TRAINING.md.
set -euo pipefail
cd "$(dirname "$0")/.."
miso=${1:-build/bin/miso}
out=python_free_tools/models
work=$(mktemp -d)
arch="--layers 1 --heads 2 --width 32 --batch 64"
log=$out/TRAINING.md.tmp
{
  echo "# Bundled models"
  echo
  echo "Trained by \`python_free_tools/train_bundled_models.sh\` on $(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)),"
  echo "commit $(git rev-parse --short HEAD), $(date -u +%Y-%m-%d). Architecture for all: 1 block, 2 heads, width 32"
  echo "(the paper's is 4 blocks of width 64: these are small on purpose); ensembles: 32 members of width 16."
  echo
  echo "| task | file | command | wall time (s) |"
  echo "| --- | --- | --- | --- |"
} > "$log"
run() {  # run <task> <file> <command...>
  local task=$1 file=$2; shift 2
  local t0=$(date +%s.%N)
  "$@" >"$work/last.log" 2>&1 || { cat "$work/last.log"; exit 1; }
  local t1=$(date +%s.%N)
  echo "| $task | $file | \`${*/#$miso/miso}\` | $(echo "$t1 - $t0" | bc | xargs printf '%.1f') |" >> "$log"
  echo "$task $file done"
}
for spec in "cartpole 200 12" "reacher 40 12" "driving 40 10"; do
  set -- $spec
  task=$1 episodes=$2 epochs=$3
  mkdir -p "$out/$task"
  data=$work/$task.safetensors
  run "$task" "(dataset, $episodes episodes)" "$miso" datagen --task "$task" --episodes "$episodes" --out "$data"
  run "$task" regression.safetensors "$miso" train --task "$task" --data "$data" --K 1 --loss none $arch --epochs "$epochs" --quiet --out "$out/$task/regression.safetensors"
  for loss in pd wta mix; do
    run "$task" "miso-$loss.safetensors" "$miso" train --task "$task" --data "$data" --K 32 --loss "$loss" $arch --epochs "$epochs" --quiet --out "$out/$task/miso-$loss.safetensors"
  done
  run "$task" multi-output.safetensors "$miso" train --task "$task" --data "$data" --K 32 --loss none $arch --epochs "$epochs" --quiet --out "$out/$task/multi-output.safetensors"
  run "$task" ensemble.safetensors "$miso" train --task "$task" --data "$data" --ensemble 32 --layers 1 --heads 2 --width 16 --batch 64 --epochs 4 --quiet --out "$out/$task/ensemble.safetensors"
  if [ "$task" = cartpole ]; then  # the cost-vs-K picture needs MISO at every K
    for k in 1 2 4 8 16; do
      run "$task" "miso-wta-K$k.safetensors" "$miso" train --task "$task" --data "$data" --K "$k" --loss wta $arch --epochs "$epochs" --quiet --out "$out/$task/miso-wta-K$k.safetensors"
    done
  fi
  rm -f "$out/$task"/*.ckpt.safetensors
done
mv "$log" "$out/TRAINING.md"
rm -rf "$work"
