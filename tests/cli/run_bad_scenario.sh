#!/usr/bin/env bash
# `dvs run` with bad scenario sections: errors name the file, the line and the key, and nothing
# is written; a scenario whose trials cannot work (targets that no camera can see well enough)
# ends each trial with a named reason and the run still completes.
# usage: run_bad_scenario.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"
needs jq
cp -r "$SRC/scenarios/robots" robots
fails=0
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }
# controllers that need no plugin: a dvs without ViSP (scripts/sanitize.sh) would refuse the
# quickstart's learned-jacobian before the key each case checks
base() {
  sed -e 's/samples: 50/samples: 30/' -e 's/trials: 10/trials: 2/' \
    -e 's/controllers: \[.*\]/controllers: [learned-inference, broyden]/' "$SRC/scenarios/quickstart.yaml"
}

# expect_error NAME PATTERN...: dvs run NAME.yaml must fail, print every PATTERN, write nothing.
expect_error() {
  local name=$1; shift
  timeout 120 "$DVS" run "$name.yaml" --out "out_$name" --world model --quiet > "$name.log" 2>&1
  local rc=$?
  [ $rc -ne 0 ] || bad "$name: exit code 0"
  for p in "$@"; do grep -q -- "$p" "$name.log" || bad "$name: message lacks '$p': $(cat "$name.log")"; done
  [ -e "out_$name/summary.json" ] && bad "$name: wrote a summary"
}

base | sed 's/  max_steps: 150/  max_stpes: 150/' > typo.yaml
line=$(grep -n max_stpes typo.yaml | cut -d: -f1)
expect_error typo "typo.yaml:$line:" "unknown key 'max_stpes'" "servo"

base | sed 's/controllers: \[learned-inference,/controllers: [learned-jacobain,/' > controller.yaml
expect_error controller "controller.yaml:" "unknown controller 'learned-jacobain'"

base | sed 's/  gain: 3.0/  gain: fast/' > gain.yaml
expect_error gain "gain.yaml:" "servo.gain"

{ base; printf 'events:\n  - {bump_camera: {camera: middle, translation_mm: [10, 0, 0]}}\n'; } > event.yaml
expect_error event "no camera 'middle'"

{ base; printf 'events:\n  - {at: sometime, bump_camera: {camera: left}}\n'; } > when.yaml
expect_error when "when.yaml:" "events\[0\].at"

{ base; printf 'variants:\n  - name: a\n    servo: {trails: 3}\n'; } > variant.yaml
line=$(grep -n trails variant.yaml | cut -d: -f1)
expect_error variant "variant.yaml:$line:" "unknown key 'trails' in 'variants\[0\].servo'"

# Trials that cannot work: every camera must see 40 features of a 12-feature marker. Refused
# before any work (issue 12), naming the key.
base | sed 's/min_visible: 8/min_visible: 40/' > unreachable.yaml
expect_error unreachable "unreachable.yaml: 'servo.targets.min_visible' is 40, more than the 12 features"

# Changes during the task that cannot happen: refused before any work, naming the event.
{ base; printf 'events:\n  - {at: {trial: 1}, refocus_camera: {camera: middle, focal_pct: 5}}\n'; } > refocus.yaml
expect_error refocus "refocus.yaml: 'events\[0\].refocus_camera.camera': no camera 'middle'"
{ base; printf 'events:\n  - {at: {trial: 5}, swap_marker: {ids: [4, 5, 6]}}\n'; } > late.yaml
expect_error late "late.yaml: 'events\[0\].at.trial' is 5, but servo.trials is 2"
{ base; printf 'events:\n  - {at: {trial: 1, step: 150}, swap_marker: {ids: [4, 5, 6]}}\n'; } > deep.yaml
expect_error deep "deep.yaml: 'events\[0\].at.step' is 150, but servo.max_steps is 150: no trial gets that far"
{ base; printf 'events:\n  - {at: {trial: 1, stpe: 3}, swap_marker: {ids: [4, 5, 6]}}\n'; } > stpe.yaml
line=$(grep -n stpe stpe.yaml | cut -d: -f1)
expect_error stpe "stpe.yaml:$line:" "unknown key 'stpe'"
{ base; printf 'events:\n  - {at: {trial: 1}, add_camera: {name: left, position: [1, 1, 1], look_at: [0, 0, 0.4]}}\n'; } > twice.yaml
expect_error twice "twice.yaml: 'events\[0\].add_camera.name': the world has a camera 'left' already"
{ base; printf 'events:\n  - {at: before_servo, swap_marker: {ids: [4, 5, 6]}}\n'; } > early.yaml
expect_error early "early.yaml: 'events\[0\]': swap_marker happens during the task only"

# Cameras that see nothing: learning cannot work and no target is visible; the run still
# completes and says why in the summary.
base | sed 's/look_at: \[0.419, -0.199, 0.335\]/look_at: [3, 3, 5]/' > blind.yaml
timeout 300 "$DVS" run blind.yaml --out out_blind --world model --quiet > blind.log 2>&1 || bad "blind: the run did not complete: $(cat blind.log)"
J=out_blind/summary.json
[ "$(jq -r '.variants[0].learning.ok' "$J")" = "false" ] || bad "blind: learning did not report failure"
jq -r '.variants[0].learning.error' "$J" | grep -q "samples" || bad "blind: learning error does not say why: $(jq -r '.variants[0].learning.error' "$J")"
[ "$(jq -r '.controllers["broyden"].stop_reasons.target_not_visible' "$J")" = "2" ] || bad "blind: $(jq -c '.controllers' "$J")"

[ $fails -eq 0 ] && echo "run_bad_scenario: all checks passed"
exit $((fails > 0))
