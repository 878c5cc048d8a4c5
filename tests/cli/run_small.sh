#!/usr/bin/env bash
# `dvs run` end to end on a small scenario in the model world (no rendering): collect, learn,
# servo with all four controllers; checks summary.json outcomes, trials.csv, a self-contained
# report.html, and that the same seed gives the same numbers.
# usage: run_small.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"
needs jq
fails=0
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }

# The quickstart world with fewer samples and trials (robot names resolve in SOURCE/scenarios).
sed -e 's/samples: 50/samples: 40/' -e 's/trials: 10/trials: 4/' -e 's/name: quickstart/name: small/' \
  -e 's/kind: errors, focal_pct: 1, principal_px: 3, extrinsic_mm: 5, extrinsic_deg: 0.5, kinematics: nominal, marker: nominal/kind: exact/' \
  "$SRC/scenarios/quickstart.yaml" > small.yaml
cp -r "$SRC/scenarios/robots" robots

timeout 300 "$DVS" run small.yaml --out out1 --world model --quiet > run1.log 2>&1 || { cat run1.log; bad "dvs run failed"; exit 1; }
for f in summary.json trials.csv report.html; do [ -s "out1/$f" ] || bad "out1/$f missing"; done
J=out1/summary.json
check() {  # check JQ_EXPR DESCRIPTION: the expression must be true
  [ "$(jq -r "$1" "$J")" = "true" ] || bad "$2 ($(jq -c "$3" "$J"))"
}
for c in learned-jacobian calibrated-visp learned-inference broyden; do
  check ".controllers[\"$c\"].trials == 4" "$c: 4 trials" ".controllers[\"$c\"]"
done
# The learned model inside vpServo and exact calibrated ViSP reach the target (noise 0.15 px).
check '.controllers["learned-jacobian"].success_rate == 1 and .controllers["learned-jacobian"].median_final_px < 0.6' \
  "learned-jacobian converges" '.controllers["learned-jacobian"]'
check '.controllers["calibrated-visp"].success_rate == 1 and .controllers["calibrated-visp"].median_final_px < 0.6' \
  "calibrated-visp (exact) converges" '.controllers["calibrated-visp"]'
check '.controllers["learned-inference"].success_rate >= 0.75' "learned-inference converges" '.controllers["learned-inference"]'
check '.controllers["broyden"].success_rate >= 0.75' "broyden converges" '.controllers["broyden"]'
check '.variants[0].learning.test_mean_px < 0.5' "learned model reconstructs held-out pixels" '.variants[0].learning'
check '.seed == 7 and (.variants[0].learning.stages | length) >= 1' "seed and learning stages recorded" '.variants[0].learning.stages'
# the forecast per camera beside the whole's, both cameras well seen (40 samples, 0.15 px)
check '(.variants[0].learning.camera_expected_ratio | length) == 2 and ([.variants[0].learning.camera_expected_ratio[] | (. > 1 and . < 1.2)] | all)' \
  "each camera's forecast recorded" '.variants[0].learning'
check '.controllers["learned-jacobian"].control_step_us > 0' "control step time recorded (speed is dvs bench's business, not a test's)" '.controllers["learned-jacobian"]'

# trials.csv: a header and one row per step; every trial's last row has its stop reason.
head -1 out1/trials.csv | grep -q '^variant,controller,trial,step,error_px,matched,converged,stop_reason$' || bad "trials.csv header"
rows=$(($(wc -l < out1/trials.csv) - 1))
[ "$rows" -ge 16 ] || bad "trials.csv has only $rows rows"
grep -q ',learned-jacobian,3,.*,converged$' out1/trials.csv || bad "trials.csv lacks learned-jacobian trial 3"

# report.html: self-contained (no external src/href), plots, camera views and an animation embedded.
R=out1/report.html
grep -q "src='data:image/png;base64," "$R" || bad "report has no embedded PNG"
grep -q "src='data:image/gif;base64," "$R" || bad "report has no embedded GIF animation"
[ "$(grep -o "src='data:image/png" "$R" | wc -l)" -ge 5 ] || bad "report has fewer than 5 images (2 plots + 3 views)"
grep -Eq "(src|href)=['\"](http|file|/)" "$R" && bad "report refers to external files"
grep -q "learned-jacobian" "$R" || bad "report lacks the controller table"
grep -Eq "per camera: left 1\.[0-9]{3}x, right 1\.[0-9]{3}x\)" "$R" || bad "report lacks the forecast per camera"

# Same seed, same numbers.
timeout 300 "$DVS" run small.yaml --out out2 --world model --quiet > run2.log 2>&1 || bad "second run failed"
a=$(jq -c '[.controllers[] | [.converged, .median_final_px, .median_steps]]' out1/summary.json)
b=$(jq -c '[.controllers[] | [.converged, .median_final_px, .median_steps]]' out2/summary.json)
[ "$a" = "$b" ] || bad "not deterministic: $a vs $b"
cmp -s out1/trials.csv out2/trials.csv || bad "trials.csv differs between identical runs"

[ $fails -eq 0 ] && echo "run_small: all checks passed"
exit $((fails > 0))
