#!/usr/bin/env bash
# One short lease (a single device command, <= 10 min) spent on what issues #14 and #15 need a GPU
# for, when there is no time left to train: the GPU tests never run on a GPU, the 100-episode driving
# eval on both backends, compute-sanitizer memcheck and racecheck on the newest kernels, the batch-1
# latency benchmarks, then the rest of the GPU tests. Run from the repository root after
# `tar -xJf devpack.tar.xz` (python_free_tools/paper_scale/make_devpack.sh):
#   tar -xJf devpack.tar.xz && COMMIT=<sha> DEADLINE=420 bash bench/scripts/device_check.sh   # all lands in $OUT
# DEADLINE (seconds, default 540): steps run in that order, each capped so the whole script ends by then;
# a step that would start with under 15 s left is skipped and says so (gpu_tests.txt).
set -u
export LD_LIBRARY_PATH=$PWD/devlibs:/usr/local/cuda/lib64:${LD_LIBRARY_PATH:-}
# $OUT takes back at most 8 files: the logs go to $W and are bundled into $OUT/bundle.txt after every step.
OUT=${OUT:-/tmp/out}
W=${W:-/tmp/device_check}
DEADLINE=${DEADLINE:-540}
mkdir -p "$OUT" "$W"
t_start=$(date +%s)
{ nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.sm --format=csv; nproc; date -u +%FT%TZ;
  echo "commit ${COMMIT:-unknown}"; } > "$W/card.txt"
cat "$W/card.txt"

# capped CAP NAME CMD...: runs CMD under timeout min(CAP, time left - 5 s), logs "NAME rc=.. wall_ms=.." to
# gpu_tests.txt; stdout/stderr go where the caller redirects them.
capped() {
  local cap=$1 name=$2; shift 2
  local left=$((DEADLINE - ($(date +%s) - t_start) - 5))
  if [ "$left" -lt 15 ]; then echo "$name skipped (deadline)" >> "$W/gpu_tests.txt"; return 0; fi
  [ "$cap" -gt "$left" ] && cap=$left
  local t0 t1 rc
  t0=$(date +%s%3N)
  timeout "$cap" "$@"
  rc=$?; t1=$(date +%s%3N)
  echo "$name rc=$rc wall_ms=$((t1 - t0))" >> "$W/gpu_tests.txt"
  sync_out
}
sync_out() {
  cp "$W/gpu_tests.txt" "$OUT/" 2>/dev/null
  cp "$W"/eval_*.json "$OUT/" 2>/dev/null
  (cd "$W" && for f in card.txt *.txt *.log *.err; do [ -f "$f" ] && { echo "==> $f <=="; tail -c 200000 "$f"; }; done) > "$OUT/bundle.txt"
}

run_tests() {  # run_tests CAP TEST...: one rc line each, brief output in TEST.log
  local cap=$1; shift
  for t in "$@"; do
    [ -x "devbin/$t" ] || { echo "$t missing" >> "$W/gpu_tests.txt"; continue; }
    capped "$cap" "$t" "devbin/$t" --gtest_brief=1 > "$W/$t.log" 2>&1
  done
}

# 1. The GPU tests never run on a GPU.
run_tests 90 cuda_mppi_block_test cuda_planner_test cuda_cem_test cuda_solvers_test cuda_fused_forward_test

# 2. The 100-episode driving eval on both backends (issue #14's "done means"): the same methods, seeds and
# bundled models; each run's wall time beside its table.
methods=warm-start,warm-start-perturb,regression,regression-perturb,multi-output,ensemble,miso-pd,miso-wta,miso-mix,miso-pd-star,miso-wta-star,miso-mix-star,oracle
for setting in sequential one-off; do
  for backend in cuda cpu; do
    tag="eval_driving_${setting}_${backend}"
    capped 120 "$tag" devbin/miso eval --task driving --setting "$setting" --mode multiple --methods "$methods" \
      --K 32 --episodes 100 --models python_free_tools/models --backend "$backend" --json "$W/$tag.json" \
      > "$W/$tag.txt" 2> "$W/$tag.err"
  done
done

# 3. compute-sanitizer on the new kernels (the MPPI block kernel, the planner's device step).
cs=$(command -v compute-sanitizer || ls /usr/local/cuda/bin/compute-sanitizer 2>/dev/null)
if [ -n "$cs" ]; then
  for tool in memcheck racecheck; do
    capped 100 "sanitizer_${tool}_mppi_block" "$cs" --tool "$tool" --error-exitcode 9 devbin/cuda_mppi_block_test \
      --gtest_brief=1 --gtest_filter='*Float*:CudaMppiBlockOutputs*' > "$W/sanitizer_${tool}_mppi_block.log" 2>&1
  done
  capped 100 sanitizer_memcheck_planner "$cs" --tool memcheck --error-exitcode 9 devbin/cuda_planner_test --gtest_brief=1 \
    > "$W/sanitizer_memcheck_planner.log" 2>&1
else
  echo "no compute-sanitizer on this machine" >> "$W/gpu_tests.txt"
fi

# 4. Batch-1 latency (issue #15's table) and MPPI at scale beside MPPI-Generic's settings.
capped 120 bench_batch1 devbin/miso_bench_cuda \
  --benchmark_filter='BM_cuda_forward_multi/B:(1|1024)/K:32/|BM_cuda_miso_step_(cartpole_boxddp|driving_ilqr)/B:1/' \
  --benchmark_format=console > "$W/bench_batch1.txt" 2>&1
capped 100 bench_mppi_generic devbin/mppi_generic_cartpole_bench --benchmark_filter='BM_(cpu|cuda)_mppi_generic_cartpole/' \
  > "$W/bench_mppi_generic.txt" 2>&1
capped 60 mppi_generic_closed_loop devbin/mppi-generic-cartpole --backend cuda --steps 5000 --print-every 1000 \
  > "$W/mppi_generic_closed_loop_cuda.txt" 2>&1

# 5. The rest of the GPU suite (run on an H100 before, at earlier commits).
run_tests 120 cuda_batch_ops_test cuda_loss_test cuda_train_layers_test cuda_boxddp_port_test mppi_generic_cartpole_test cuda_train_test

sync_out
cat "$W/gpu_tests.txt"
grep -h "FAILED\|suites ran\|SKIPPED" "$W"/*.log | head -n 40
ls -la "$OUT"
