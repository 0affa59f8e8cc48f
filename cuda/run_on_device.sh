#!/usr/bin/env bash
# One device call (the `run` tool, see cuda/README.md): runs the GPU test binaries, compute-sanitizer
# memcheck + racecheck on them, and the GPU-vs-CPU benchmarks, writing logs and JSON to $OUT.
# The binaries are built on the workstation (build-cuda/bin) and carried with their runtime
# libraries (devlibs/), because the device image has no Eigen/GTest/benchmark packages.
# STAGE: all | tests | train | sanitize | bench. BENCH_FILTER / MIN_TIME pass through to the benchmark.
# BIN: where the binaries are (build-cuda/bin, or a stripped subset such as devbin/ to stay under the
# carry limit). cuBLAS comes from the device image's toolkit (/usr/local/cuda/lib64).
set -u
BIN=${BIN:-build-cuda/bin}
export LD_LIBRARY_PATH=$PWD/devlibs:/usr/local/cuda/lib64:${LD_LIBRARY_PATH:-}
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
{ nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.sm,clocks.max.sm --format=csv; nproc; date -u +%FT%TZ;
  cat devlibs/BUILD_COMMIT 2>/dev/null || git rev-parse HEAD 2>/dev/null; } > "$OUT/card.txt" 2>&1
cat "$OUT/card.txt"
STAGE=${STAGE:-all}
if [[ $STAGE == all || $STAGE == tests ]]; then
  for t in cuda_fused_forward_test cuda_batch_ops_test cuda_solvers_test; do
    timeout 400 "$BIN/$t" > "$OUT/${t}.log" 2>&1; echo "$t rc=$?"
  done
  grep -hE "^\[  (PASSED|FAILED) |tests ran|FAILED TEST" "$OUT"/cuda_*_test.log | head -40
  grep -h "refined:" "$OUT/cuda_solvers_test.log" | grep "box-ddp" | grep -v " 0 to the device code on the host only, 0 to" | head -20
fi
if [[ $STAGE == all || $STAGE == train ]]; then
  for t in cuda_train_layers_test cuda_loss_test cuda_train_test; do
    timeout 300 "$BIN/$t" > "$OUT/${t}.log" 2>&1; echo "$t rc=$?"
  done
  grep -hE "^\[  (PASSED|FAILED) |tests ran|FAILED TEST|Failure|error" "$OUT"/cuda_train*_test.log "$OUT"/cuda_loss_test.log | head -60
  # The CLI end to end: a driving dataset, EPOCHS epochs on each backend (samples/s side by side).
  D=$(mktemp -d)
  { "$BIN/miso" datagen --task driving --episodes ${EPISODES:-160} --out "$D/driving.safetensors" | tail -1
    for be in cuda cpu; do
      "$BIN/miso" train --task driving --data "$D/driving.safetensors" --out "$D/m_$be.safetensors" --K 32 --loss mix \
        --epochs ${EPOCHS:-2} --val-every 1 --backend $be; echo "train $be rc=$?"
    done
  } > "$OUT/train_cli.log" 2>&1
  grep -E "epoch|done|rc=|wrote|MISO|warm" "$OUT/train_cli.log" | head -40
fi
if [[ $STAGE == all || $STAGE == sanitize ]]; then
  SAN=(compute-sanitizer --error-exitcode 17)
  S="$BIN/cuda_solvers_test"
  { "${SAN[@]}" --tool memcheck "$S" --gtest_filter='*B7_K32*:CudaSolve.NoNan*:*B1_K1*' --gtest_brief=1; echo "memcheck solvers rc=$?";
    "${SAN[@]}" --tool racecheck "$S" --gtest_filter='*warp_per_candidate_B7_K32_multiple' --gtest_brief=1; echo "racecheck solvers rc=$?";
    "${SAN[@]}" --tool memcheck "$BIN/cuda_batch_ops_test" --gtest_brief=1; echo "memcheck batch rc=$?";
    "${SAN[@]}" --tool racecheck "$BIN/cuda_batch_ops_test" --gtest_filter='*Histogram*' --gtest_brief=1; echo "racecheck batch rc=$?";
    "${SAN[@]}" --tool memcheck "$BIN/cuda_fused_forward_test" --gtest_filter='*MatchesCpuForward/31:*MatchesCpuForward/0:*MatchesCpuForward/2:FusedForwardEnsemble*:Outputs*' --gtest_brief=1; echo "memcheck forward rc=$?";
    "${SAN[@]}" --tool racecheck "$BIN/cuda_fused_forward_test" --gtest_filter='*MatchesCpuForward/31:*MatchesCpuForward/0' --gtest_brief=1; echo "racecheck forward rc=$?";
    "${SAN[@]}" --tool memcheck "$BIN/cuda_train_layers_test" --gtest_filter='-*Clip*' --gtest_brief=1; echo "memcheck train layers rc=$?";
    "${SAN[@]}" --tool racecheck "$BIN/cuda_train_layers_test" --gtest_filter='*Attention*:*LayerNorm*' --gtest_brief=1; echo "racecheck train layers rc=$?";
    "${SAN[@]}" --tool memcheck "$BIN/cuda_loss_test" --gtest_brief=1; echo "memcheck loss rc=$?";
    "${SAN[@]}" --tool racecheck "$BIN/cuda_loss_test" --gtest_brief=1; echo "racecheck loss rc=$?";
    "${SAN[@]}" --tool memcheck "$BIN/cuda_train_test" --gtest_filter='*Double*:*FollowsTheCpuTrainer' --gtest_brief=1; echo "memcheck train rc=$?";
  } > "$OUT/sanitizer.log" 2>&1
  grep -E "rc=|ERROR SUMMARY|RACECHECK SUMMARY" "$OUT/sanitizer.log"
fi
if [[ $STAGE == all || $STAGE == bench ]]; then
  "$BIN/miso_bench_cuda" --benchmark_out="$OUT/bench.json" --benchmark_out_format=json \
    --benchmark_min_time=${MIN_TIME:-0.2} ${BENCH_FILTER:+--benchmark_filter=$BENCH_FILTER} > "$OUT/bench.txt" 2>&1
  echo "bench rc=$?"; grep -cE "^BM_" "$OUT/bench.txt"; tail -n 5 "$OUT/bench.txt"
fi
