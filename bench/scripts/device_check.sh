#!/usr/bin/env bash
# One short lease (a single device command, <= 10 min) spent on what issues #14 and #15 need a GPU
# for, when there is no time left to train: every GPU test of devbin/, compute-sanitizer memcheck and
# racecheck on the kernels new since the last GPU run, and the batch-1 latency benchmarks. Run from
# the repository root after `tar -xJf devpack.tar.xz` (python_free_tools/paper_scale/make_devpack.sh):
#   tar -xJf devpack.tar.xz && bash bench/scripts/device_check.sh     # everything lands in $OUT
# QUICK=1 (a lease of a few minutes): only the GPU tests never run on a GPU yet, 90 s each, and the driving
# eval on both backends (60 s each), then stop.
set -u
export LD_LIBRARY_PATH=$PWD/devlibs:/usr/local/cuda/lib64:${LD_LIBRARY_PATH:-}
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
{ nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.sm --format=csv; nproc; date -u +%FT%TZ;
  echo "commit ${COMMIT:-unknown}"; } > "$OUT/card.txt"
cat "$OUT/card.txt"

# The 100-episode driving eval on both backends (issue #14's "done means"): the same methods, seeds and
# bundled models; each run's wall time beside its table.
eval_both_backends() {
  local methods=warm-start,warm-start-perturb,regression,regression-perturb,multi-output,ensemble,miso-pd,miso-wta,miso-mix,miso-pd-star,miso-wta-star,miso-mix-star,oracle
  local limit=${1:-150}
  for setting in sequential one-off; do
    for backend in cuda cpu; do
      local tag="eval_driving_${setting}_${backend}" t0 t1 rc
      t0=$(date +%s%3N)
      timeout "$limit" devbin/miso eval --task driving --setting "$setting" --mode multiple --methods "$methods" \
        --K 32 --episodes 100 --models python_free_tools/models --backend "$backend" --json "$OUT/$tag.json" \
        > "$OUT/$tag.txt" 2> "$OUT/$tag.err"
      rc=$?; t1=$(date +%s%3N)
      echo "$tag rc=$rc wall_ms=$((t1 - t0))" | tee -a "$OUT/gpu_tests.txt"
    done
  done
}

# 1. The GPU tests (brief output; one rc line each).
run_tests() {
  local per_test=$1; shift
  for t in "$@"; do
    [ -x "devbin/$t" ] || { echo "$t missing" >> "$OUT/gpu_tests.txt"; continue; }
    timeout "$per_test" "devbin/$t" --gtest_brief=1 > "$OUT/$t.log" 2>&1
    echo "$t rc=$?" | tee -a "$OUT/gpu_tests.txt"
  done
}
run_tests 90 cuda_mppi_block_test cuda_planner_test cuda_cem_test cuda_solvers_test cuda_fused_forward_test  # never run on a GPU yet
if [ -n "${QUICK:-}" ]; then eval_both_backends 60; else eval_both_backends 150; fi
[ -z "${QUICK:-}" ] && run_tests 240 cuda_batch_ops_test cuda_loss_test cuda_train_layers_test cuda_train_test mppi_generic_cartpole_test
if [ -n "${QUICK:-}" ]; then grep -h "FAILED\|suites ran\|SKIPPED" "$OUT"/*.log | head -n 40; ls -la "$OUT"; exit 0; fi

# 2. compute-sanitizer on the new kernels (the MPPI block kernel, the planner's device step).
cs=$(command -v compute-sanitizer || ls /usr/local/cuda/bin/compute-sanitizer 2>/dev/null)
if [ -n "$cs" ]; then
  for tool in memcheck racecheck; do
    timeout 150 "$cs" --tool "$tool" --error-exitcode 9 devbin/cuda_mppi_block_test --gtest_brief=1 \
      --gtest_filter='*Float*:CudaMppiBlockOutputs*' > "$OUT/sanitizer_${tool}_mppi_block.log" 2>&1
    echo "sanitizer $tool mppi_block rc=$?" | tee -a "$OUT/gpu_tests.txt"
  done
  timeout 120 "$cs" --tool memcheck --error-exitcode 9 devbin/cuda_planner_test --gtest_brief=1 \
    > "$OUT/sanitizer_memcheck_planner.log" 2>&1
  echo "sanitizer memcheck planner rc=$?" | tee -a "$OUT/gpu_tests.txt"
else
  echo "no compute-sanitizer on this machine" | tee -a "$OUT/gpu_tests.txt"
fi

# 3. Batch-1 latency (issue #15's table) and MPPI at scale beside MPPI-Generic's settings.
timeout 150 devbin/miso_bench_cuda --benchmark_filter='BM_cuda_forward_multi/B:(1|1024)/K:32/|BM_cuda_miso_step_(cartpole_boxddp|driving_ilqr)/B:1/' \
  --benchmark_format=console > "$OUT/bench_batch1.txt" 2>&1
timeout 120 devbin/mppi_generic_cartpole_bench --benchmark_filter='BM_(cpu|cuda)_mppi_generic_cartpole/' > "$OUT/bench_mppi_generic.txt" 2>&1
timeout 60 devbin/mppi-generic-cartpole --backend cuda --steps 5000 --print-every 1000 > "$OUT/mppi_generic_closed_loop_cuda.txt" 2>&1
tail -n 3 "$OUT/bench_batch1.txt" "$OUT/bench_mppi_generic.txt" "$OUT/mppi_generic_closed_loop_cuda.txt"
ls -la "$OUT"
