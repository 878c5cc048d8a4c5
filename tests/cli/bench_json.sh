#!/usr/bin/env bash
# `dvs bench --json --quick` prints one JSON object with every key of issue 2 (seconds per
# query) and the live loop's frame, each a positive finite number. Speed itself is not asserted here (no timed tests).
# usage: bench_json.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"
timeout 600 "$DVS" bench --json --quick >bench.json 2>bench.err
rc=$?
if [ "$rc" -ne 0 ]; then
  echo "FAIL: dvs bench exited $rc: $(tail -c 600 bench.err)"
  echo "0 passed, 1 failed"
  exit 1
fi
passed=0
failed=0
[ "$(wc -l <bench.json)" -eq 1 ] && [ "$(head -c 1 bench.json)" = "{" ] && passed=$((passed + 1)) || {
  failed=$((failed + 1))
  echo "FAIL: not one JSON object on one line: $(head -c 300 bench.json)"
}
for key in forward_kinematics forward_camera_feature forward_full gradient_full gradient_kinematics \
  gradient_camera_feature infer_pose_from_image infer_joints_from_pose infer_joints_from_image learn_50 learn_200 learn_200_from_50 \
  live_servo_step live_durable_step live_durable_longest_frame_inline live_durable_longest_frame_background; do
  v=$(grep -oE "\"$key\":[^,}]*" bench.json | head -1 | cut -d: -f2)
  if awk -v v="$v" 'BEGIN { exit !(v ~ /^[0-9.]+([eE][-+]?[0-9]+)?$/ && v + 0 > 0 && v + 0 < 1000) }'; then
    passed=$((passed + 1))
  else
    failed=$((failed + 1))
    echo "FAIL: \"$key\" is \"$v\", expected a positive number of seconds"
  fi
done
cat bench.json
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
