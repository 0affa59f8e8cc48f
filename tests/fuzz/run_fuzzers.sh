#!/usr/bin/env bash
# Runs the libFuzzer targets for a bounded time each (CI: .ci/run; longer runs: bench/results/).
#   tests/fuzz/run_fuzzers.sh BUILD SECONDS [TARGET...]
# BUILD is a MISO_FUZZ=ON build (fuzz_<target>, miso_fuzz_seeds in BUILD/bin). Each target starts
# from its committed seed corpus and recorded finds (tests/fuzz/corpus/<t>, regressions/<t>), plus
# fresh checkpoint seeds from miso_fuzz_seeds (so they match the trainer of this tree), in a scratch
# corpus; a find (crash, sanitizer report, leak, timeout, out-of-memory, foreign exception, broken
# property) stops that target and fails the script, its input left as FUZZ_OUT/<target>/crash-* etc.
# Env: FUZZ_OUT (default: a temporary directory), FUZZ_ARGS (extra libFuzzer flags, e.g. -runs=N).
set -uo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=$(realpath "$1") seconds=$2
shift 2
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(safetensors model dataset checkpoint problems)
out=${FUZZ_OUT:-$(mktemp -d /tmp/miso-fuzz.XXXXXX)}
mkdir -p "$out"
export OMP_NUM_THREADS=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ASAN_OPTIONS=${ASAN_OPTIONS:-abort_on_error=0}
"$build/bin/miso_fuzz_seeds" "$out/generated" >/dev/null || { echo "fuzz: miso_fuzz_seeds failed"; exit 1; }
failed=()
for t in "${targets[@]}"; do
  work=$out/$t
  mkdir -p "$work/corpus"
  cp "$here/corpus/$t"/* "$work/corpus/" 2>/dev/null || true
  [ -d "$out/generated/$t" ] && cp "$out/generated/$t"/* "$work/corpus/"
  # -timeout: one input may take 10 s (the slowest seed takes ~10 ms); -rss_limit_mb / -malloc_limit_mb:
  # a loader that allocates 2 GB for a small file is a find (sizes must be checked against the file).
  "$build/bin/fuzz_$t" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=2048 \
      -dict="$here/miso.dict" -print_final_stats=1 -artifact_prefix="$work/" ${FUZZ_ARGS:-} \
      "$work/corpus" "$here/regressions/$t" >"$work/log.txt" 2>&1
  rc=$?
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$work/log.txt" | grep -o '[0-9]*$')
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$work/log.txt" | grep -o '[0-9]*$')
  took=$(grep -o 'Done [0-9]* runs in [0-9]* second' "$work/log.txt" | grep -o '[0-9]* second' | grep -o '[0-9]*')
  cov=$(grep -o '#[0-9]*.*DONE *cov: [0-9]* ft: [0-9]* corp: [0-9]*/[0-9]*[a-zA-Z]*' "$work/log.txt" | grep -o 'cov.*')
  if [ $rc -eq 0 ]; then
    echo "fuzz $t: ${runs:-?} executions in ${took:-$seconds} s (${rate:-?}/s), ${cov:-}, no find"
  else
    failed+=("$t")
    echo "fuzz $t: FIND (exit $rc) after ${runs:-?} executions; input(s):"
    ls "$work"/crash-* "$work"/leak-* "$work"/timeout-* "$work"/oom-* 2>/dev/null | sed 's/^/  /'
    grep -E 'ERROR|SUMMARY|miso fuzz|runtime error' "$work/log.txt" | head -n 8 | sed 's/^/  /'
    echo "  (full log: $work/log.txt; keep the input as tests/fuzz/regressions/$t/<name> once understood)"
  fi
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzz: finds in ${failed[*]}"
  exit 1
fi
echo "fuzz: no finds"
