#!/usr/bin/env bash
# Configures and builds DurableVS in ./build (Release). Run scripts/install-deps.sh first.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${DVS_JOBS:-$(nproc)}
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j "$jobs"
echo "built: build/dvs"
