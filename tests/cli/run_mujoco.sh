#!/usr/bin/env bash
# `dvs run` in the simulated MuJoCo world (rendering + AprilTag detection): a short version of
# the bumped-camera scenario. After calibration the left camera is bumped by 15 mm / 1.5 deg;
# the model learned from samples taken after the bump must still servo below 1 px, with pixel
# targets and with joint targets, while calibrated ViSP with joint targets (its stale model
# predicts the target pixels) ends pixels away.
# Skips (77) when this dvs was built without the MuJoCo plugin.
# usage: run_mujoco.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"
needs jq
cp -r "$SRC/scenarios/robots" robots
fails=0
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }

sed -e 's/trials: 20/trials: 3/' -e 's/samples: 50/samples: 40/' -e 's/max_steps: 150/max_steps: 80/' "$SRC/scenarios/bumped_camera.yaml" > bumped.yaml
timeout 600 "$DVS" run bumped.yaml --out out --world mujoco --quiet > run.log 2>&1
rc=$?
if [ $rc -ne 0 ] && grep -q "without the MuJoCo plugin\|MuJoCo world is not available" run.log; then
  echo "no MuJoCo world: skipped"; exit 77
fi
[ $rc -eq 0 ] || { cat run.log; bad "dvs run failed"; exit 1; }
J=out/summary.json
[ "$(jq -r '.world' "$J")" = "mujoco" ] || bad "not run in the MuJoCo world"
[ "$(jq -r '.variants[0].events | length' "$J")" = "1" ] || bad "the bump was not applied"
for v in 0 1; do
  [ "$(jq -r ".variants[$v].controllers[\"learned-jacobian\"] | .success_rate == 1 and .median_final_px < 1" "$J")" = "true" ] \
    || bad "variant $v: learned-jacobian after the bump: $(jq -c ".variants[$v].controllers" "$J")"
  [ "$(jq -r ".variants[$v].learning.test_mean_px < 1" "$J")" = "true" ] || bad "variant $v: learned model: $(jq -c ".variants[$v].learning" "$J")"
done
[ "$(jq -r '.variants[0].controllers["calibrated-visp"].trials' "$J")" = "3" ] || bad "calibrated-visp did not run its trials"
[ "$(jq -r '.variants[1].name' "$J")" = "joint-targets" ] || bad "second variant is not joint-targets"
[ "$(jq -r '.variants[1].controllers["calibrated-visp"] | .converged == 0 and .median_final_px > 3' "$J")" = "true" ] \
  || bad "stale calibrated-visp with joint targets: $(jq -c '.variants[1].controllers["calibrated-visp"]' "$J")"
grep -q "src='data:image/gif;base64," out/report.html || bad "no animation in the report"

[ $fails -eq 0 ] && echo "run_mujoco: all checks passed"
exit $((fails > 0))
