#!/usr/bin/env bash
# Durable servoing in the simulated MuJoCo world (rendering + AprilTag detection): a short
# version of scenarios/durable.yaml, 12 trials during which a camera is bumped, a camera is
# added, a camera is refocused, the marker is swapped and the links change, two trials apart.
# The durable controller must name each change within 3 frames, re-learn the module that
# changed first, and converge in every trial; the same learned model without adaptation must
# miss. Two trials after each change, its model is judged on 30 held-out samples of the changed
# world (babbled as widely as the training samples): within 2x the true model's error there
# (the floor), where the unadapted model is 50x or more off. Measured: 1.2-1.8x from the 6-13
# frames near one pose that the first refit uses; in the full scenarios/durable.yaml, whose
# 7 trials per change give the refinements more frames, 0.94-1.09x.
# Skips (77) when this dvs was built without the MuJoCo plugin.
# usage: durable_mujoco.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"
needs jq
cp -r "$SRC/scenarios/robots" robots
fails=0
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }

sed -e 's/trials: 40/trials: 12/' -e 's/samples: 50, babble/samples: 40, babble/' -e 's/test_samples: 30/test_samples: 20/' \
    -e 's/controllers: \[durable, learned-jacobian, calibrated-visp, broyden\]/controllers: [durable, learned-jacobian]/' \
    -e 's/{trial: 5\([,}]\)/{trial: 2\1/' -e 's/{trial: 12\([,}]\)/{trial: 4\1/' -e 's/{trial: 19\([,}]\)/{trial: 6\1/' \
    -e 's/{trial: 26\([,}]\)/{trial: 8\1/' -e 's/{trial: 33\([,}]\)/{trial: 10\1/' "$SRC/scenarios/durable.yaml" > durable.yaml
grep -q "trials: 12" durable.yaml && [ "$(grep -c "{trial: \(2\|4\|6\|8\|10\)[,}]" durable.yaml)" = 5 ] ||
  { bad "could not shorten durable.yaml"; exit 1; }
timeout 800 "$DVS" run durable.yaml --out out --world mujoco --quiet > run.log 2>&1
rc=$?
if [ $rc -ne 0 ] && grep -q "without the MuJoCo plugin\|MuJoCo world is not available" run.log; then
  echo "no MuJoCo world: skipped"; exit 77
fi
[ $rc -eq 0 ] || { cat run.log; bad "dvs run failed"; exit 1; }
J=out/summary.json
# the report's camera views are rendered after the run, so they show a trial of the world as it
# ended: one from the last change (before trial 10) on
cap=$(grep -o "controller durable, trial [0-9]* ([^)]*), after the last change of the world" out/report.html | head -1)
echo "views: $cap"
[ -n "$cap" ] && [ "$(echo "$cap" | sed 's/.*trial \([0-9]*\).*/\1/')" -ge 10 ] ||
  bad "the report's views are not of a trial in the world as it ended: '$cap'"
[ "$(jq -r '.world' "$J")" = "mujoco" ] || bad "not run in the MuJoCo world"
[ "$(jq -r '.changes | length' "$J")" = "5" ] || bad "expected 5 changes: $(jq -c '.changes' "$J")"
jq -r '.changes[] | "\(.kind): named after \(.detected_after_frames) frames, first \(.module_first) (expected \(.expected_module)), held \(.module), \(.samples_used) frames, ratio \(.ratio_after), \(.converged_after)/\(.trials_after) converged"' "$J"
for i in 0 1 2 3 4; do
  c=".changes[$i]"
  kind=$(jq -r "$c.kind" "$J")
  [ "$(jq -r "$c.detected_after_frames != null and $c.detected_after_frames <= 3" "$J")" = "true" ] || bad "$kind: not named within 3 frames"
  [ "$(jq -r "$c.right_module_first" "$J")" = "true" ] || bad "$kind: first module $(jq -r "$c.module_first" "$J")"
  lim=2.0
  [ "$(jq -r "$c.ratio_after != null and $c.ratio_after <= $lim" "$J")" = "true" ] || bad "$kind: ratio to the floor $(jq -r "$c.ratio_after" "$J") > $lim"
  [ "$(jq -r "$c.converged_after == $c.trials_after and $c.trials_after > 0" "$J")" = "true" ] || bad "$kind: durable did not converge in every trial after it"
done
# the unadapted learned model misses after the bump (its predicted targets are pixels off)
[ "$(jq -r '[.changes[] | select(.stale_px != null) | .stale_px > 10 * .floor_px] | all' "$J")" = "true" ] || bad "the unadapted model is not pixels off"
[ "$(jq -r '.controllers["learned-jacobian"].converged <= 3' "$J")" = "true" ] || bad "learned-jacobian converged after the changes: $(jq -c '.controllers["learned-jacobian"]' "$J")"
grep -q "alt='durable timeline'" out/report.html || bad "no timeline in the report"
grep -q "Changes during the task" out/report.html || bad "no change table in the report"

[ $fails -eq 0 ] && echo "durable_mujoco: all checks passed"
exit $((fails > 0))
