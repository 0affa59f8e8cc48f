#!/usr/bin/env bash
# python_free_tools/paper_scale/run.sh end to end on a small case with the CPU backend, as it runs
# across sessions of a machine that keeps nothing: session 1 generates the data, trains under a time
# limit and packs models + checkpoints; session 2, in a fresh tree, unpacks them, regenerates the data
# (hash-checked against what session 1 recorded) and finishes; every model must equal, byte for byte,
# the one an uninterrupted run in a third tree writes. A changed dataset hash must stop the run.
# Usage: paper_scale_pipeline_test.sh <miso> <source dir>
set -euo pipefail
miso=$1 src=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export MISO=$miso BACKEND=cpu DATASETS="cartpole 12 6;reacher 3 2;driving 2 1" PARALLEL=3
small="--layers 1 --width 8 --heads 2 --batch 32 --epochs 6 --val-every 2"
tree() {  # a fresh tree holding the script and the first 8 jobs of jobs.txt, on small networks
  mkdir -p "$1/python_free_tools/paper_scale"
  cp "$src/python_free_tools/paper_scale/run.sh" "$1/python_free_tools/paper_scale/"
  grep -- '^--' "$src/python_free_tools/paper_scale/jobs.txt" | sed -E 's/--width [0-9]+ //; s/--epochs [0-9]+ //' | head -n 8 |
    sed "s/--backend cuda/$small --backend cuda/" > "$1/python_free_tools/paper_scale/jobs.txt"
  grep -q -- '--ensemble' "$1/python_free_tools/paper_scale/jobs.txt" || \
    { grep -- '--ensemble' "$src/python_free_tools/paper_scale/jobs.txt" | head -n 1 | sed -E 's/--width [0-9]+ //; s/--epochs [0-9]+ //' |
      sed "s/--backend cuda/$small --backend cuda/" >> "$1/python_free_tools/paper_scale/jobs.txt"; }
}
tree "$tmp/s1"; tree "$tmp/s2"; tree "$tmp/whole"
run() { (cd "$1" && shift && bash python_free_tools/paper_scale/run.sh "$@"); }

# Session 1: data, then a time limit far below the work (exit 3), then pack.
run "$tmp/s1" datagen > "$tmp/s1.datagen"
grep -o "add '[0-9a-f]*  [a-z]*.safetensors'" "$tmp/s1.datagen" | sed "s/^add '//; s/'$//" > "$tmp/s1/python_free_tools/paper_scale/datasets.sha256"
[ "$(wc -l < "$tmp/s1/python_free_tools/paper_scale/datasets.sha256")" -eq 3 ] || { echo "FAIL: no hashes recorded"; exit 1; }
rc=0; (cd "$tmp/s1" && TRAIN_MIN=0.002 bash python_free_tools/paper_scale/run.sh train > "$tmp/s1.train") || rc=$?
[ "$rc" -eq 3 ] || { echo "FAIL: the time-limited session exited $rc, not 3"; cat "$tmp/s1.train"; exit 1; }
run "$tmp/s1" pack "$tmp/carry" > /dev/null
[ -s "$tmp/carry/packed.txt" ] || { echo "FAIL: nothing packed"; exit 1; }
grep -q ckpt "$tmp/carry/packed.txt" || { echo "FAIL: no checkpoint packed"; exit 1; }

# Session 2: a fresh tree; the recorded hashes travel with the repository.
cp "$tmp/s1/python_free_tools/paper_scale/datasets.sha256" "$tmp/s2/python_free_tools/paper_scale/"
run "$tmp/s2" unpack "$tmp/carry" > /dev/null
run "$tmp/s2" datagen | grep -c "sha256 matches the record" | grep -qx 3 || { echo "FAIL: regenerated data not verified"; exit 1; }
run "$tmp/s2" train > "$tmp/s2.train" || { echo "FAIL: session 2 did not finish"; cat "$tmp/s2.train"; exit 1; }
grep -q "resuming from" "$tmp"/s2/paper_work/logs/*.log || { echo "FAIL: nothing resumed"; exit 1; }

# The uninterrupted run, and the comparison.
run "$tmp/whole" datagen > /dev/null
run "$tmp/whole" train > /dev/null
n=0
for f in $(cd "$tmp/whole/paper_work/models" && find . -name '*.safetensors' ! -name '*.ckpt.safetensors'); do
  cmp -s "$tmp/whole/paper_work/models/$f" "$tmp/s2/paper_work/models/$f" || { echo "FAIL: $f differs from the uninterrupted run"; exit 1; }
  n=$((n + 1))
done
[ "$n" -ge 8 ] || { echo "FAIL: only $n models"; exit 1; }

# A dataset that is not the recorded one stops the run.
sed -i 's/^./x/' "$tmp/s2/python_free_tools/paper_scale/datasets.sha256"
if run "$tmp/s2" datagen > /dev/null 2>&1; then echo "FAIL: a hash mismatch was accepted"; exit 1; fi
echo "paper_scale pipeline: $n models across two sessions equal the uninterrupted run; hash mismatch refused"
