#!/usr/bin/env bash
# The paper's evaluation at the paper's scale (issue #13), on the CPU, then the results page.
#
# Usage: python_free_tools/run_paper_scale_eval.sh [miso-binary] [episodes] [models-dir]
#        (defaults: build/bin/miso, 100, python_free_tools/models; paths relative to the current directory)
#
# Runs, each one `miso eval` with the fixed test seeds (eval's default --seed 1000000), K = 32:
#   main      <task>_<setting>_<mode>: all 13 methods, task in {cartpole, reacher, driving},
#             setting in {one-off, sequential}, mode in {single, multiple}                      (12 runs)
#   sweep     <task>_<setting>_single_cost_vs_K: miso-wta at K in {1,2,4,8,16,32}, single optimizer,
#             task in {cartpole, driving}, both settings                                          (4 runs)
#             K = 32 is miso-wta.safetensors, K = 2..16 miso-wta-K<K>.safetensors, and K = 1 is the
#             regression model (regression.safetensors: a winner-takes-all loss over one candidate is
#             the regression loss); K1_MODEL=miso-wta-K1 uses <models>/<task>/miso-wta-K1.safetensors instead.
#   ablation  driving_<setting>_single_nostate: warm-start and miso-wta with miso-wta-nostate.safetensors
#             (trained with state weight 0), plus regression if regression-nostate.safetensors exists (2 runs)
# into $OUT (default bench/results/paper_scale/): <run>.json (eval's report, with per-instance /
# per-episode values), <run>.txt (eval's table), <run>.log (eval's progress), <run>.run.json (command,
# commit, machine, threads, wall time, the model files' sha256), <run>_argmin.svg/.csv (sweep: <run>.svg
# cost vs K, <run>-argmin.svg). Then `miso paper-report` writes ${OUT}.md (bench/results/paper_scale.md).
#
# Resumable: a run whose <run>.json exists is skipped when it was made with the same episodes and the
# same model files (sha256, recorded in <run>.models.sha256), and run again otherwise; FORCE=1 reruns
# everything. Every file is written to a temporary folder in $OUT and renamed into place, the JSON last,
# so an interrupted run leaves no partial result (its temporary folder .tmp.<run>.* is removed when the
# run starts again). Run one script per output folder at a time.
#
# Environment:
#   FORCE=1            rerun runs whose JSON exists
#   JOBS=N             run N evaluations at the same time (default 1); with JOBS > 1 set OMP_NUM_THREADS
#                      (e.g. JOBS=2 OMP_NUM_THREADS=1 on 2 cores); the runs start longest first
#   OMP_NUM_THREADS=T  passed to every evaluation (default: unset, OpenMP uses every core)
#   MPI_NP=N           each evaluation under `mpirun -np N` (episodes split into blocks, same JSON)
#   ONLY=REGEX         only the runs whose name matches (bash regex), e.g. ONLY='^cartpole_'
#   OUT=DIR            output folder (default bench/results/paper_scale; relative to the current directory)
#   REPORT=0           do not write the results page at the end
#   EPISODE_BLOCK=N    one-off runs evaluate the episodes in blocks of about N and merge them (`miso eval
#                      --episode-block`, the same JSON as one block); default 20. One-off memory grows with
#                      episodes x steps: a paper-size forward holds ~0.8 MB per driving instance per thread, so
#                      100 driving episodes in one block (15000 instances) need ~24 GB with 2 threads. 0: one block.
#   K1_MODEL=NAME      the cost-vs-K sweep's K = 1 model: regression (default) or miso-wta-K1
#   STRICT=1           exit 1 when a sweep or ablation run was skipped for a missing model
set -euo pipefail

here=$(pwd)
abs() { case "$1" in /*) echo "$1" ;; *) echo "$here/$1" ;; esac; }
miso_arg=${1:-build/bin/miso}
episodes=${2:-100}
models_arg=${3:-python_free_tools/models}
cd "$(dirname "$0")/.."
root=$(pwd)
[[ $# -ge 1 ]] && miso=$(abs "$miso_arg") || miso=$root/$miso_arg
[[ $# -ge 3 ]] && models=$(abs "$models_arg") || models=$root/$models_arg
[[ -x $miso ]] || { echo "run_paper_scale_eval: no miso binary at $miso (build it: cmake --build build --target miso)" >&2; exit 2; }
[[ -d $models ]] || { echo "run_paper_scale_eval: no models directory $models" >&2; exit 2; }
[[ $episodes =~ ^[1-9][0-9]*$ ]] || { echo "run_paper_scale_eval: episodes must be a positive integer (got '$episodes')" >&2; exit 2; }
if [[ -n ${OUT:-} ]]; then out=$(abs "${OUT%/}"); else out=$root/bench/results/paper_scale; fi
mkdir -p "$out"
out=$(cd "$out" && pwd)
jobs=${JOBS:-1}
episode_block=${EPISODE_BLOCK:-20}
[[ $episode_block =~ ^[0-9]+$ ]] || { echo "run_paper_scale_eval: EPISODE_BLOCK must be a non-negative integer" >&2; exit 2; }
k1_model=${K1_MODEL:-regression}
[[ $k1_model == regression || $k1_model == miso-wta-K1 ]] || { echo "run_paper_scale_eval: K1_MODEL is regression or miso-wta-K1" >&2; exit 2; }
[[ $jobs =~ ^[1-9][0-9]*$ ]] || { echo "run_paper_scale_eval: JOBS must be a positive integer" >&2; exit 2; }

methods=warm-start,warm-start-perturb,regression,regression-perturb,multi-output,ensemble,miso-pd,miso-wta,miso-mix,miso-pd-star,miso-wta-star,miso-mix-star,oracle
launcher=()
if [[ -n ${MPI_NP:-} ]]; then
  launcher=(mpirun -np "$MPI_NP" --bind-to none)
  [[ $(id -u) == 0 ]] && launcher+=(--allow-run-as-root)
  [[ -n ${OMP_NUM_THREADS:-} ]] && launcher+=(-x OMP_NUM_THREADS)
fi
commit=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
git diff --quiet HEAD -- host kernels cuda python_free_tools 2>/dev/null || commit="$commit+local-changes"
cpu=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs || true)
script_cmd="python_free_tools/run_paper_scale_eval.sh $miso_arg $episodes $models_arg"
overlays=$(mktemp -d "${TMPDIR:-/tmp}/miso_paper_scale_models.XXXXXX")
trap 'rm -rf "$overlays"' EXIT

# The file eval reads for model NAME at K (host/eval/evaluate.cpp model_path): NAME-K<K> if present.
model_file() {  # dir task name K
  if [[ -f $1/$2/$3-K$4.safetensors ]]; then echo "$1/$2/$3-K$4.safetensors"; else echo "$1/$2/$3.safetensors"; fi
}
json_str() { local s=${1//\\/\\\\}; s=${s//\"/\\\"}; printf '"%s"' "$s"; }

# ---- the run list: name|kind|task|setting|mode|estimated cost (orders the runs for JOBS > 1)
runs=()
steps_of() { case $1 in cartpole) echo 50 ;; reacher) echo 250 ;; driving) echo 150 ;; esac; }
for task in reacher driving cartpole; do
  for setting in sequential one-off; do
    for mode in multiple single; do
      runs+=("${task}_${setting}_${mode}|main|$task|$setting|$mode|$(( $(steps_of $task) * 40 ))")
    done
  done
done
for task in driving cartpole; do
  for setting in sequential one-off; do
    runs+=("${task}_${setting}_single_cost_vs_K|sweep|$task|$setting|single|$(( $(steps_of $task) * 6 ))")
  done
done
for setting in sequential one-off; do
  runs+=("driving_${setting}_single_nostate|ablation|driving|$setting|single|$(( $(steps_of driving) * 2 ))")
done
if [[ $jobs -gt 1 ]]; then  # longest first, so the last run to start is a short one
  mapfile -t runs < <(printf '%s\n' "${runs[@]}" | sort -t'|' -k6,6nr)
fi
selected=()
for r in "${runs[@]}"; do
  name=${r%%|*}
  [[ -z ${ONLY:-} || $name =~ $ONLY ]] && selected+=("$r")
done
total=${#selected[@]}
echo "paper-scale eval: $total runs, $episodes episodes, models $models, out $out, JOBS=$jobs," \
  "OMP_NUM_THREADS=${OMP_NUM_THREADS:-unset}${MPI_NP:+, MPI_NP=$MPI_NP}" >&2

# ---- one run: prepares its models (an overlay folder of links where names differ), runs eval, renames.
# Exit status: 0 done or already there, 1 failed, 3 skipped (a sweep or ablation model is missing).
run_one() {
  local i=$1 spec=$2 name kind task setting mode
  IFS='|' read -r name kind task setting mode _ <<< "$spec"
  local tag="[$i/$total] $name"
  local json=$out/$name.json
  local dir=$models list=() m f k
  # Which model files the run reads (for the sidecar and the stale check) and where eval finds them.
  case $kind in
    main)
      for m in regression multi-output ensemble miso-pd miso-wta miso-mix; do list+=("$(model_file "$models" "$task" "$m" 32)"); done ;;
    sweep)
      dir=$overlays/$name
      mkdir -p "$dir/$task"
      if [[ $k1_model == regression ]]; then f=$models/$task/regression.safetensors; else f=$models/$task/miso-wta-K1.safetensors; fi
      ln -sf "$f" "$dir/$task/miso-wta-K1.safetensors"; list+=("$f")
      for k in 2 4 8 16; do
        f=$models/$task/miso-wta-K$k.safetensors
        ln -sf "$f" "$dir/$task/miso-wta-K$k.safetensors"; list+=("$f")
      done
      f=$(model_file "$models" "$task" miso-wta 32)
      ln -sf "$f" "$dir/$task/miso-wta.safetensors"; list+=("$f") ;;
    ablation)
      dir=$overlays/$name
      mkdir -p "$dir/$task"
      f=$models/$task/miso-wta-nostate.safetensors
      ln -sf "$f" "$dir/$task/miso-wta.safetensors"; list+=("$f")
      if [[ -f $models/$task/regression-nostate.safetensors ]]; then
        ln -sf "$models/$task/regression-nostate.safetensors" "$dir/$task/regression.safetensors"
        list+=("$models/$task/regression-nostate.safetensors")
      fi ;;
  esac
  local missing=()
  for f in "${list[@]}"; do [[ -f $f ]] || missing+=("${f#"$root"/}"); done
  local sums=""
  if [[ ${#missing[@]} -eq 0 ]]; then sums=$(for f in "${list[@]}"; do printf '%s  %s\n' "$(sha256sum < "$f" | cut -c1-64)" "${f#"$models"/}"; done); fi
  if [[ -f $json && ${FORCE:-0} != 1 ]]; then
    # The same run: the same episodes and (where the models are all there) the same model files.
    local had
    had=$(sed -n 's/^ *"episodes": *\([0-9]*\).*/\1/p' "$json" | head -n 1)
    if [[ $had != "$episodes" ]]; then
      echo "$tag: exists with ${had:-unknown} episodes, not $episodes: running it again" >&2
    elif [[ -n $sums && ( ! -f $out/$name.models.sha256 || $sums != "$(cat "$out/$name.models.sha256")" ) ]]; then
      echo "$tag: exists, made with other model files than $models holds now: running it again" >&2
    else
      echo "$tag: exists, skipped (FORCE=1 reruns)" >&2
      return 0
    fi
  fi
  if [[ ${#missing[@]} -gt 0 ]]; then
    if [[ $kind == main ]]; then echo "$tag: FAILED, missing model(s): ${missing[*]}" >&2; return 1; fi
    echo "$tag: skipped, missing model(s): ${missing[*]}" >&2
    return 3
  fi
  local args=(eval --task "$task" --setting "$setting" --mode "$mode" --episodes "$episodes" --seed 1000000 --models "$dir")
  [[ $setting == one-off && $episode_block -gt 0 ]] && args+=(--episode-block "$episode_block")
  local svg=${name}_argmin.svg
  case $kind in
    main) args+=(--methods "$methods" --K 32) ;;
    sweep) args+=(--methods miso-wta --K-sweep 1,2,4,8,16,32); svg=$name.svg ;;
    ablation)
      if [[ -f $models/$task/regression-nostate.safetensors ]]; then args+=(--methods warm-start,regression,miso-wta --K 32)
      else args+=(--methods warm-start,miso-wta --K 32); fi ;;
  esac
  local tmp
  rm -rf "$out/.tmp.$name".*  # what an interrupted attempt left (one script per $OUT at a time)
  tmp=$(mktemp -d "$out/.tmp.$name.XXXXXX")
  args+=(--json "$tmp/$name.json" --svg "$tmp/$svg")
  echo "$tag: running" >&2
  local t0 t1 rc=0
  t0=$(date +%s.%N)
  "${launcher[@]}" "$miso" "${args[@]}" > "$tmp/$name.txt" 2> "$tmp/$name.log" || rc=$?
  t1=$(date +%s.%N)
  local wall
  wall=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }')
  if [[ $rc -ne 0 || ! -f $tmp/$name.json ]]; then
    mv -f "$tmp/$name.log" "$out/$name.failed.log" 2>/dev/null || true
    rm -rf "$tmp"
    echo "$tag: FAILED (exit $rc after $wall s), log: ${out#"$root"/}/$name.failed.log" >&2
    tail -n 5 "$out/$name.failed.log" >&2 || true
    return 1
  fi
  # The command as a user would type it (links of the overlay spelled as what they point to).
  local shown=("${args[@]}") j
  for j in "${!shown[@]}"; do
    case ${shown[$j]} in
      "$overlays"/*) shown[$j]="<links: ${list[*]#"$root"/}>" ;;
      "$tmp"/*) shown[$j]=${out#"$root"/}/${shown[$j]#"$tmp"/} ;;
      "$root"/*) shown[$j]=${shown[$j]#"$root"/} ;;
    esac
  done
  printf '%s\n' "$sums" > "$tmp/$name.models.sha256"
  {
    printf '{\n "name": %s,\n "kind": %s,\n' "$(json_str "$name")" "$(json_str "$kind")"
    printf ' "command": %s,\n' "$(json_str "${launcher[*]}${launcher:+ }${miso_arg} ${shown[*]}")"
    printf ' "script_command": %s,\n' "$(json_str "$script_cmd")"
    printf ' "commit": %s,\n "date_utc": %s,\n "wall_s": %s,\n' "$(json_str "$commit")" "$(json_str "$(date -u +%Y-%m-%dT%H:%M:%SZ)")" "$wall"
    printf ' "cpu": %s,\n "cores": %s,\n' "$(json_str "$cpu")" "$(nproc)"
    printf ' "omp_num_threads": %s,\n "jobs": %s,\n "mpi_np": %s,\n' "$(json_str "${OMP_NUM_THREADS:-unset}")" "$jobs" "${MPI_NP:-1}"
    printf ' "load_after": %s,\n' "$(json_str "$(cut -d' ' -f1-3 /proc/loadavg)")"
    printf ' "models_dir": %s,\n' "$(json_str "${models#"$root"/}")"
    [[ $kind == sweep ]] && printf ' "k1_model": %s,\n' "$(json_str "$k1_model")"
    printf ' "models": {'
    local first=1 line
    while IFS= read -r line; do
      [[ -z $line ]] && continue
      [[ $first == 1 ]] || printf ','
      first=0
      printf '\n  %s: %s' "$(json_str "${line#*  }")" "$(json_str "${line%%  *}")"
    done <<< "$sums"
    printf '\n }\n}\n'
  } > "$tmp/$name.run.json"
  # Into place: everything but the report first, the report last (its presence marks the run done).
  rm -f "$out/$name.failed.log"
  for f in "$tmp"/*; do
    [[ $f == "$tmp/$name.json" ]] && continue
    mv -f "$f" "$out/"
  done
  mv -f "$tmp/$name.json" "$json"
  rmdir "$tmp"
  echo "$tag: done in $wall s" >&2
  return 0
}

t_start=$(date +%s)
failed=() skipped=()
declare -A pid_name=()
record() {  # name status
  case $2 in 0) ;; 3) skipped+=("$1") ;; *) failed+=("$1") ;; esac
}
i=0
for spec in "${selected[@]}"; do
  i=$((i + 1))
  name=${spec%%|*}
  if [[ $jobs -le 1 ]]; then
    rc=0; run_one "$i" "$spec" || rc=$?
    record "$name" "$rc"
    continue
  fi
  while [[ $(jobs -rp | wc -l) -ge $jobs ]]; do
    rc=0; wait -n -p done_pid || rc=$?
    record "${pid_name[$done_pid]}" "$rc"; unset "pid_name[$done_pid]"
  done
  run_one "$i" "$spec" &
  pid_name[$!]=$name
done
while [[ ${#pid_name[@]} -gt 0 ]]; do
  rc=0; wait -n -p done_pid || rc=$?
  record "${pid_name[$done_pid]}" "$rc"; unset "pid_name[$done_pid]"
done
echo "paper-scale eval: $(( $(date +%s) - t_start )) s; ${#failed[@]} failed${failed:+ (${failed[*]})}, ${#skipped[@]} skipped${skipped:+ (${skipped[*]})}" >&2

status=0
[[ ${#failed[@]} -gt 0 ]] && status=1
[[ ${#skipped[@]} -gt 0 && ${STRICT:-0} == 1 ]] && status=1
if [[ ${REPORT:-1} != 0 ]]; then
  report=(paper-report --dir "${out#"$root"/}" --out "${out#"$root"/}.md" --paper-tables bench/results/paper_scale/paper_tables.json)
  [[ ${#failed[@]} -gt 0 || ${#skipped[@]} -gt 0 || -n ${ONLY:-} ]] && report+=(--allow-missing)
  "$miso" "${report[@]}" || status=1
fi
exit $status
