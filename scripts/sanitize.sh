#!/usr/bin/env bash
# Builds the core, the dvs tool and the core unit tests with AddressSanitizer (leaks included)
# and UndefinedBehaviorSanitizer in ./build-asan, without the optional plugins (MuJoCo,
# AprilTag, ViSP, libtorch) and without the examples, and runs there the core unit tests and
# the command-line regressions that need no plugin. Any sanitizer report ends the program
# (abort / halt_on_error) and fails its test. Called by .ci/run after the normal build.
# Environment: DVS_JOBS (parallel jobs, default nproc); DVS_CCACHE (default ON), as build.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/ccache.bash
jobs=${DVS_JOBS:-$(nproc)}
san="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined"
# build type "Asan": -O2 with line tables only (-g1: file:line in the reports, a third less
# compile time than -g), and without NDEBUG, so that Eigen's own bounds checks are on too;
# CMake passes these flags to the link too.
# A unity build, as scripts/build.sh's (CMake's batches of 8 sources in one translation unit):
# Eigen's, the JSON library's and gtest's templates are instantiated, instrumented and
# optimised once per batch instead of once per source: 480-608 s instead of 830-925 s on this
# 2-core machine. Every source's file-local names (anonymous namespaces) must differ from those
# of the other sources.
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Asan -DCMAKE_UNITY_BUILD=ON \
  -DCMAKE_CXX_FLAGS_ASAN="-O2 -g1 $san" \
  -DDVS_WITH_MUJOCO=OFF -DDVS_WITH_APRILTAG=OFF -DDVS_WITH_VISP=OFF -DDVS_WITH_TORCH=OFF \
  -DDVS_BUILD_EXAMPLES=OFF "${dvs_launcher[@]}" >/dev/null
t0=$(date +%s)
cmake --build build-asan -j "$jobs" --target dvs dvs_core_tests
t1=$(date +%s)
dvs_ccache_report

export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1

# The subset: build-asan registers only the core unit tests (tests/core, gtest) and every
# tests/cli/*.sh. The command-line tests below are left out, by name:
#   needing a plugin that is not built here (they would only report SKIP):
#     collect_basic, collect_learn_ur5, detect_collected, urdf_robot, run_mujoco, durable_mujoco, lens_mujoco
#     (MuJoCo and AprilTag), learn_nn (libtorch), paper_quick (MuJoCo and libtorch);
#   run_small: its four controllers include learned-jacobian and calibrated-visp (ViSP);
#   package_consumer: installs and builds examples/ against the installed package, a second
#     build of its own (covered by the normal build's ctest).
#   too slow under the sanitizers (wall time measured with -j2 on the shared 2-core machine,
#   other builds running; each repeats learning runs that the included Learn/Issue2/Issue7
#   tests already take through the same code): Learn.RefusesAModelFarAboveTheNoiseLevel
#   (181 s), Learn.UrArmsReachTheFloorInEverySeed (173 s),
#   Paper.RecordedEnvironmentGivesEveryCellWithItsFloor (116 s),
#   Learn.AblationsRunAndTheFullMethodIsAtLeastAsGood (83 s), Adaptation.Fig3TargetsOnUr5 (65 s),
#   Adaptation.PlannedSamplesReachTheTargetsOnUr5 (its twin with planned samples; Plan.* covers
#   the planner itself), Learn.ForecastsTheErrorOnNewSamples (16 learning runs; every learning
#   run computes the forecast, and Learn.SaysHowManySamplesWouldReachTheFloor checks it),
#   Learn.AxesDrawnToTheArmsDesignPredictNewSamplesBetter (64 single-tag learning runs, 22 s in
#   the normal build; every default learning run draws the axes, and Chain.* checks their
#   geometry), Learn.ForecastsEachCamerasErrorOnNewSamples (16 two-camera single-tag learning
#   runs, 176 s; every learning run computes each camera's forecast, and
#   Learn.APoorlyDeterminedCameraIsNeverSilent checks it),
#   Learn.CamerasDrawnToHowCamerasAreMadePredictNewSamplesBetter (17 single-tag learning runs;
#   every default learning run draws the cameras, and the CLI regressions check it).
#   bench_json (177 s): a speed measurement, whose timings mean nothing under the sanitizers.
#   report_width: the reports' layout, looked at in chromium; its dvs adapt is adapt_small's
#     (included), and its durable run needs ViSP.
# The normal build's ctest runs every one of them.
exclude='^(cli\.(collect_basic|collect_learn_ur5|detect_collected|urdf_robot|run_mujoco|durable_mujoco|lens_mujoco|learn_nn|paper_quick|run_small|package_consumer|bench_json|report_width)'
exclude+='|Learn\.(RefusesAModelFarAboveTheNoiseLevel|UrArmsReachTheFloorInEverySeed|AblationsRunAndTheFullMethodIsAtLeastAsGood|SingleTagOneCameraReachesTheFloor|SingleTagTwoCamerasReachTheFloor|ForecastsTheErrorOnNewSamples|ForecastsEachCamerasErrorOnNewSamples|AxesDrawnToTheArmsDesignPredictNewSamplesBetter|CamerasDrawnToHowCamerasAreMadePredictNewSamplesBetter)'
exclude+='|Paper\.RecordedEnvironmentGivesEveryCellWithItsFloor|Adaptation\.(Fig3TargetsOnUr5|PlannedSamplesReachTheTargetsOnUr5))$'
ctest --test-dir build-asan --output-on-failure -j "$jobs" -E "$exclude"
t2=$(date +%s)
echo "sanitize: build $((t1 - t0)) s, tests $((t2 - t1)) s"
