#!/usr/bin/env bash
# Installs dependencies, configures (CUDA backend wherever nvcc exists) and builds into build/.
#   python_free_tools/build.sh            # everything: the tool, every test and benchmark
#   python_free_tools/build.sh miso       # only what `build/bin/miso` needs (the README's first command)
set -euo pipefail
cd "$(dirname "$0")/.."
python_free_tools/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DMISO_CUDA="${MISO_CUDA:-AUTO}" >/dev/null
targets=()
for t in "$@"; do targets+=(--target "$t"); done
cmake --build build -j "$(nproc)" "${targets[@]}"
