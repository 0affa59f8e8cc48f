#!/usr/bin/env bash
# One device call (the `run` tool, see cuda/README.md): runs the GPU test binaries, compute-sanitizer
# memcheck + racecheck on them, and the GPU-vs-CPU benchmarks, writing logs and JSON to $OUT.
# The binaries are built on the workstation (build-cuda/bin) and carried with their runtime
# libraries (devlibs/), because the device image has no Eigen/GTest/benchmark packages.
set -u
BIN=${BIN:-build-cuda/bin}
export LD_LIBRARY_PATH=$PWD/devlibs:${LD_LIBRARY_PATH:-}
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
{ nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.sm,clocks.max.sm --format=csv; nproc; git rev-parse HEAD 2>/dev/null; } > "$OUT/card.txt" 2>&1
cat "$OUT/card.txt"
STAGE=${STAGE:-all}
if [[ $STAGE == all || $STAGE == tests ]]; then
  "$BIN/cuda_fused_forward_test" 2>&1 | tail -n 400 > "$OUT/forward_test.log"; echo "forward rc=${PIPESTATUS[0]}"
  timeout 400 "$BIN/cuda_solvers_test" 2>&1 > "$OUT/solvers_test.log"; echo "solvers rc=$?"
  grep -E "^\[  (PASSED|FAILED) |FAILED|tests ran" "$OUT/forward_test.log" "$OUT/solvers_test.log" | head -40
fi
if [[ $STAGE == all || $STAGE == sanitize ]]; then
  F='*B7_K32*:CudaSolve.NoNan*:*B1_K1*'
  SAN=(compute-sanitizer --error-exitcode 17)
  { "${SAN[@]}" --tool memcheck "$BIN/cuda_solvers_test" --gtest_filter="$F" --gtest_brief=1; echo "memcheck solvers rc=$?";
    "${SAN[@]}" --tool racecheck "$BIN/cuda_solvers_test" --gtest_filter='*MppiWarp*B7_K32*:*warp_per_candidate_B7_K32_multiple*' --gtest_brief=1; echo "racecheck solvers rc=$?";
    "${SAN[@]}" --tool memcheck "$BIN/cuda_fused_forward_test" --gtest_filter='*MatchesCpuForward/31:*MatchesCpuForward/0:*MatchesCpuForward/2:FusedForwardEnsemble*:Outputs*' --gtest_brief=1; echo "memcheck forward rc=$?";
    "${SAN[@]}" --tool racecheck "$BIN/cuda_fused_forward_test" --gtest_filter='*MatchesCpuForward/31:*MatchesCpuForward/0' --gtest_brief=1; echo "racecheck forward rc=$?";
  } > "$OUT/sanitizer.log" 2>&1
  grep -E "rc=|ERROR SUMMARY|RACECHECK SUMMARY" "$OUT/sanitizer.log"
fi
if [[ $STAGE == all || $STAGE == bench ]]; then
  "$BIN/miso_bench_cuda" --benchmark_out="$OUT/bench.json" --benchmark_out_format=json \
    --benchmark_min_time=${MIN_TIME:-0.2} ${BENCH_FILTER:+--benchmark_filter=$BENCH_FILTER} 2>&1 | tee "$OUT/bench.txt" | tail -n 60
fi
