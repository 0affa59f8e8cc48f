#!/usr/bin/env bash
# Installs miso's build dependencies from Debian's packages (only those missing). Needs root or sudo.
# `setup.sh fuzz` adds clang with libFuzzer and the sanitizer runtimes, and LLVM's OpenMP (the
# MISO_FUZZ=ON build of tests/fuzz/).
set -euo pipefail
packages=(cmake ninja-build g++ libeigen3-dev nlohmann-json3-dev libcli11-dev libgtest-dev libbenchmark-dev
          libopenmpi-dev openmpi-bin   # MPI: mpirun -np N miso datagen|eval|train (host/dist)
          libmujoco-dev)               # MuJoCo: the reacher checked against it, `--plant mujoco` (host/tasks/reacher_mujoco.hpp)
if [ "${1:-}" = fuzz ]; then
  packages+=(clang libclang-rt-dev libomp-dev)
fi
missing=()
for p in "${packages[@]}"; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  sudo_cmd=""
  [ "$(id -u)" -eq 0 ] || sudo_cmd="sudo"
  echo "setup: installing ${missing[*]}"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq "${missing[@]}"
fi
echo "setup: dependencies present"
