#!/usr/bin/env bash
# Builds the core, the dvs tool (no plugins) and the core unit tests with AddressSanitizer and
# UndefinedBehaviorSanitizer in ./build-asan, and runs the core unit tests and the bad-input
# regressions (tests/cli/bad_*.sh) there. Any sanitizer report fails the run. Called by .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${DVS_JOBS:-$(nproc)}
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g" -DDVS_SANITIZE=ON \
  -DDVS_WITH_MUJOCO=OFF -DDVS_WITH_VISP=OFF -DDVS_WITH_APRILTAG=OFF >/dev/null
cmake --build build-asan -j "$jobs" --target dvs dvs_core_tests
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:halt_on_error=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ctest --test-dir build-asan --output-on-failure -j "$jobs" -R "${DVS_SANITIZE_TESTS:-^(cli\.bad_|[A-Z])}" \
  -E "${DVS_SANITIZE_EXCLUDE:-^$}"
