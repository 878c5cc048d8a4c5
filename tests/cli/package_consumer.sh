#!/usr/bin/env bash
# The installed package: `cmake --install` into a fresh prefix, then
#  - the installed dvs finds its shipped robots and scenarios in PREFIX/share (not the source
#    tree): synth a UR5 dataset with it, and run a small scenario from the installed copy;
#  - examples/ is configured and built on its own against find_package(DurableVS), as a user's
#    project would be, and its programs run: learn_and_evaluate must reach the noise floor,
#    durable_live end its task under 1 px after a bumped camera.
# usage: package_consumer.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"
needs cmake
BUILD=$(dirname "$DVS")
P=$S/prefix
passed=0
failed=0
check() {  # check NAME COMMAND...: runs it, counts it
  local name=$1
  shift
  if "$@" >"$S/$name.log" 2>&1; then
    passed=$((passed + 1))
  else
    failed=$((failed + 1))
    echo "FAIL: $name: $(tail -c 1500 "$S/$name.log")"
  fi
}
check install cmake --install "$BUILD" --prefix "$P"
check installed_layout test -x "$P/bin/dvs" -a -f "$P/include/dvs/model.hpp" -a -f "$P/share/durablevs/scenarios/robots/ur5.yaml" \
  -a -f "$P/lib/cmake/DurableVS/DurableVSConfig.cmake"
check internal_headers_not_installed test ! -e "$P/include/dvs/lsq.hpp" -a ! -e "$P/include/dvs/init.hpp"
# the installed tool, run from elsewhere, with the source tree out of its search path
cd /
check installed_synth env -u DVS_DATA_DIR "$P/bin/dvs" synth --robot ur5 --samples 50 --noise 0.2 --seed 4 \
  --out "$S/train.jsonl" --test-out "$S/test.jsonl" --truth-out "$S/truth.json"
# the installed dvs trains a network through the torch module installed beside its libraries
if [ -f "$BUILD/plugins/torch/libdurablevs_torch.so" ]; then
  check installed_torch_module test -f "$P/lib/durablevs/libdurablevs_torch.so"
  check installed_nn1 env -u DVS_DATA_DIR "$P/bin/dvs" learn --data "$S/train.jsonl" --method nn1 --out "$S/nn1.json" -q
fi
cd "$S"
check consumer_configure cmake -S "$SRC/examples" -B "$S/consumer" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$P"
check consumer_build cmake --build "$S/consumer" -j 2
check learn_and_evaluate "$S/consumer/learn_and_evaluate" "$S/train.jsonl" "$S/test.jsonl" "$S/model.json"
# the learned model within 1.15x of the true model's error on the same held-out samples
check reaches_floor bash -c "
  learned=\$('$P/bin/dvs' eval --model '$S/model.json' --data '$S/test.jsonl' --json | jq .overall.mean)
  floor=\$('$P/bin/dvs' eval --model '$S/truth.json' --data '$S/test.jsonl' --json | jq .overall.mean)
  echo learned \$learned floor \$floor
  awk -v a=\"\$learned\" -v b=\"\$floor\" 'BEGIN { exit !(a > 0 && b > 0 && a <= 1.15 * b) }'"
check watch_and_refit "$S/consumer/watch_and_refit"
check durable_live "$S/consumer/durable_live"
[ -x "$S/consumer/servo_with_visp" ] && check servo_with_visp "$S/consumer/servo_with_visp"
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
