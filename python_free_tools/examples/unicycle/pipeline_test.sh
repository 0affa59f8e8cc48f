#!/usr/bin/env bash
# The example task end to end at toy size, as a user would run it: oracle data -> a small MISO model
# -> one-off and sequential evaluation against the warm start. Fails on any error or a non-finite cost.
#   pipeline_test.sh <miso-unicycle binary> <scratch dir>
set -euo pipefail
tool=$1
dir=$2
rm -rf "$dir"
mkdir -p "$dir/models/unicycle"
"$tool" datagen --task unicycle --episodes 6 --steps 8 --out "$dir/data.safetensors"
"$tool" train --task unicycle --data "$dir/data.safetensors" --out "$dir/models/unicycle/miso-wta.safetensors" \
  --K 4 --loss wta --epochs 3 --batch 16 --layers 1 --heads 2 --width 16 --quiet
for setting in one-off sequential; do
  "$tool" eval --task unicycle --setting "$setting" --mode multiple --methods warm-start,miso-wta,miso-wta-star \
    --K 4 --models "$dir/models" --episodes 4 --steps 5 --json "$dir/eval_$setting.json"
  # every method's mean cost is a finite number (JSON null would mean +inf/NaN)
  for m in warm-start miso-wta miso-wta-star; do
    grep -q "\"method\": *\"$m\"" "$dir/eval_$setting.json" || { echo "pipeline: $m missing from eval_$setting.json"; exit 1; }
  done
  if grep -q '"mean": *null' "$dir/eval_$setting.json"; then echo "pipeline: a non-finite mean cost"; exit 1; fi
done
echo "pipeline: datagen -> train -> eval passed in $dir"
