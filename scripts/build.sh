#!/usr/bin/env bash
# Configures and builds DurableVS in ./build (Release). Run scripts/install-deps.sh first.
# Environment: DVS_JOBS (parallel jobs, default nproc); DVS_UNITY (default ON): a unity build,
# CMake's batches of 8 sources in one translation unit, which builds everything in about half
# the time (210 s instead of 390 s on this 2-core machine) with the same numbers; set it to OFF
# when you edit and rebuild one source at a time. DVS_CCACHE (default ON): compile through
# ccache when it is installed (scripts/ccache.bash).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/ccache.bash
jobs=${DVS_JOBS:-$(nproc)}
unity=${DVS_UNITY:-ON}
case "$unity" in
  ON | OFF) ;;
  *) echo "build.sh: DVS_UNITY must be ON or OFF, not '$unity'" >&2; exit 2 ;;
esac
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_UNITY_BUILD="$unity" "${dvs_launcher[@]}" >/dev/null
cmake --build build -j "$jobs"
echo "built: build/dvs"
dvs_ccache_report
