#!/usr/bin/env bash
# Installs dependencies, configures (CUDA backend wherever nvcc exists) and builds into build/.
set -euo pipefail
cd "$(dirname "$0")/.."
python_free_tools/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DMISO_CUDA="${MISO_CUDA:-AUTO}" >/dev/null
cmake --build build -j "$(nproc)"
