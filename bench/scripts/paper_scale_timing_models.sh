#!/usr/bin/env bash
# Models of the paper's size (4 blocks, 2 heads, width 64; ensemble: 32 such members) trained for one
# epoch on a few episodes: useless as initializers, but a forward costs what a paper-scale model's
# does, so `run_paper_scale_eval.sh` on them times the real run. Writes DIR/<task>/<method>[-K<K>].safetensors
# with every file the script reads (also driving/miso-wta-nostate, trained with state weight 0).
# Usage: bench/scripts/paper_scale_timing_models.sh [miso] [DIR]   (default build/bin/miso, /tmp/miso_paper_size_models)
set -euo pipefail
miso=${1:-build/bin/miso}
dir=${2:-/tmp/miso_paper_size_models}
arch=(--layers 4 --heads 2 --width 64 --batch 64 --epochs 1 --quiet)
for task in cartpole reacher driving; do
  mkdir -p "$dir/$task"
  data=$dir/$task.data.safetensors
  [[ -f $data ]] || "$miso" datagen --task "$task" --episodes 2 --out "$data" > /dev/null
  t() { "$miso" train --task "$task" --data "$data" "${arch[@]}" "$@"; }
  t --K 1 --loss none --out "$dir/$task/regression.safetensors"
  t --K 32 --loss wta --out "$dir/$task/miso-wta.safetensors"
  for m in multi-output miso-pd miso-mix; do cp "$dir/$task/miso-wta.safetensors" "$dir/$task/$m.safetensors"; done
  t --ensemble 32 --out "$dir/$task/ensemble.safetensors"
  if [[ $task != reacher ]]; then
    for k in 2 4 8 16; do t --K "$k" --loss wta --out "$dir/$task/miso-wta-K$k.safetensors"; done
  fi
  [[ $task == driving ]] && t --K 32 --loss wta --state-weight 0 --out "$dir/$task/miso-wta-nostate.safetensors"
  rm -f "$dir/$task"/*.ckpt.safetensors
done
echo "paper-size timing models in $dir" >&2
