#!/usr/bin/env bash
# `dvs run` in the simulated MuJoCo world (rendering + AprilTag detection): a short version of
# the bumped-camera scenario. After calibration the left camera is bumped by 15 mm / 1.5 deg;
# the model learned from samples taken after the bump must still servo below 1 px.
# Skips (77) when this dvs was built without the MuJoCo plugin.
# usage: run_mujoco.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
set -u
DVS=${1:?dvs executable}
S=${2:?scratch folder}
SRC=${3:?source folder}
command -v jq >/dev/null || { echo "jq missing: skipped"; exit 77; }
rm -rf "$S" && mkdir -p "$S" && cd "$S" || exit 1
cp -r "$SRC/scenarios/robots" robots
fails=0
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }

sed -e 's/trials: 20/trials: 4/' -e 's/samples: 50/samples: 40/' "$SRC/scenarios/bumped_camera.yaml" > bumped.yaml
timeout 600 "$DVS" run bumped.yaml --out out --world mujoco --quiet > run.log 2>&1
rc=$?
if [ $rc -ne 0 ] && grep -q "without the MuJoCo plugin\|MuJoCo world is not available" run.log; then
  echo "no MuJoCo world: skipped"; exit 77
fi
[ $rc -eq 0 ] || { cat run.log; bad "dvs run failed"; exit 1; }
J=out/summary.json
[ "$(jq -r '.world' "$J")" = "mujoco" ] || bad "not run in the MuJoCo world"
[ "$(jq -r '.variants[0].events | length' "$J")" = "1" ] || bad "the bump was not applied"
[ "$(jq -r '.controllers["learned-jacobian"].success_rate == 1 and .controllers["learned-jacobian"].median_final_px < 1' "$J")" = "true" ] \
  || bad "learned-jacobian after the bump: $(jq -c '.controllers["learned-jacobian"]' "$J")"
[ "$(jq -r '.variants[0].learning.test_mean_px < 1' "$J")" = "true" ] || bad "learned model: $(jq -c '.variants[0].learning' "$J")"
[ "$(jq -r '.controllers["calibrated-visp"].trials' "$J")" = "4" ] || bad "calibrated-visp did not run its trials"
grep -q "src='data:image/gif;base64," out/report.html || bad "no animation in the report"

[ $fails -eq 0 ] && echo "run_mujoco: all checks passed"
exit $((fails > 0))
