#!/usr/bin/env bash
# Writes the seed corpora: tests/fuzz/make_corpus.sh MISO SEEDS [DIR]
#   MISO   the `miso` tool (build/bin/miso), for `miso sample-problems` and `miso datagen`
#   SEEDS  miso_fuzz_seeds (tests/fuzz/make_seeds.cpp), for the generated seeds
#   DIR    where to write DIR/<target>/ (default: tests/fuzz/corpus, the committed corpora)
# Each target gets a few small files: the fuzzer mutates them, the replay test (ctest
# fuzz_replay_<target>) runs them. One bundled model is the only large seed (55 KB).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
miso=$(realpath "$1") seeds=$(realpath "$2") dir=${3:-$here/corpus}
models=$here/../../python_free_tools/models
mkdir -p "$dir"/{safetensors,model,dataset,checkpoint,problems}
"$seeds" "$dir" >/dev/null
cp "$models/cartpole/miso-wta-K2.safetensors" "$dir/model/bundled-cartpole-miso-wta-K2.safetensors"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for task in toy cartpole reacher driving; do
  "$miso" sample-problems --task "$task" --count 2 --seed 3 --out "$dir/problems/sample-$task.json" >/dev/null
done
for task in toy cartpole reacher; do
  (cd "$work" && "$miso" datagen --task "$task" --episodes 1 --steps 3 --out "$task.safetensors" >/dev/null 2>&1)
  cp "$work/$task.safetensors" "$dir/dataset/datagen-$task.safetensors"
done
cp "$work/cartpole.safetensors" "$dir/safetensors/datagen-cartpole.safetensors"
du -a "$dir" | sort -k2
