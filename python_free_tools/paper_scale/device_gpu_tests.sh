#!/usr/bin/env bash
# device_session.sh's GPU tests, in their own session so that `start` returns while they run:
# WORK TEST... -> WORK/logs/TEST.log each and one "TEST rc=N" line per test in WORK/logs/gpu_tests.txt.
work=$1; shift
for t in "$@"; do
  timeout 300 "devbin/$t" --gtest_brief=1 > "$work/logs/$t.log" 2>&1
  echo "$t rc=$?" >> "$work/logs/gpu_tests.txt"
done
