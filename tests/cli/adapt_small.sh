#!/usr/bin/env bash
# `dvs adapt` on a small experiment: adaptation.csv has the issue's header and one row per
# (robot, change, seed, n); a refit from 5 samples comes near the floor; a bad key is named with
# its line; planned samples go to adaptation_planned.csv with the same columns. `dvs refit` learns
# a camera the model never saw from a dataset with one more camera.
# usage: adapt_small.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"
needs jq
fails=0
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }

cat > small.yaml <<'YAML'
seed: 3
adaptation:
  robots: [ur5]
  changes: [camera_moved, marker_swapped]
  new_samples: [0, 5]
  seeds: 1
  train_samples: 40
  test_samples: 30
  sampling: [random, planned]
YAML
timeout 300 "$DVS" adapt small.yaml --out out --quiet > adapt.log 2>&1 || { cat adapt.log; bad "dvs adapt failed"; exit 1; }
head -1 out/adaptation.csv | grep -qx 'robot,change,seed,new_samples,test_mean_px,floor_px' || bad "csv header: $(head -1 out/adaptation.csv)"
[ "$(($(wc -l < out/adaptation.csv) - 1))" -eq 4 ] || bad "expected 4 rows: $(cat out/adaptation.csv)"
grep -q '^ur5,marker_swapped,3,0,nan,' out/adaptation.csv || bad "the old model cannot predict a new marker: nan expected"
head -1 out/adaptation_planned.csv | grep -qx 'robot,change,seed,new_samples,test_mean_px,floor_px' || bad "planned csv header: $(head -1 out/adaptation_planned.csv)"
[ "$(($(wc -l < out/adaptation_planned.csv) - 1))" -eq 4 ] || bad "expected 4 planned rows: $(cat out/adaptation_planned.csv)"
[ "$(jq '[.curves[] | select(.sampling == "planned")] | length' out/summary.json)" = 4 ] || bad "summary.json has no planned curves"
r=$(jq '[.curves[] | select(.new_samples == 5) | .mean_ratio] | max' out/summary.json)
awk -v r="$r" 'BEGIN { exit !(r > 0.8 && r < 1.2) }' || bad "refit from 5 samples: ratio $r to the floor"

# the same experiment refitting the true first model: other numbers (the learned model's own
# error gone), said so in summary.json and the report; a value that is not true or false refused
timeout 300 "$DVS" adapt small.yaml --out out_true --from-true-model --quiet > adapt_true.log 2>&1 ||
  { cat adapt_true.log; bad "dvs adapt --from-true-model failed"; }
[ "$(jq '.from_true_model' out_true/summary.json)" = true ] && [ "$(jq '.from_true_model' out/summary.json)" = false ] ||
  bad "summary.json does not say which first model was refitted"
cmp -s out/adaptation.csv out_true/adaptation.csv && bad "--from-true-model changed no refit"
grep -q "Refitted from the true first model" out_true/report.html || bad "the report does not say it refitted the true model"
r=$(jq '[.curves[] | select(.new_samples == 5) | .mean_ratio] | max' out_true/summary.json)
awk -v r="$r" 'BEGIN { exit !(r > 0.8 && r < 1.2) }' || bad "refit of the true model from 5 samples: ratio $r to the floor"
printf 'adaptation:\n  robots: [ur5]\n  from_true_model: maybe\n' > truth.yaml
"$DVS" adapt truth.yaml --out out5 > truth.log 2>&1 && bad "from_true_model: maybe was accepted"
grep -q "truth.yaml:3: expected true or false for 'adaptation.from_true_model', got 'maybe'" truth.log ||
  bad "a bad from_true_model not named with its line: $(cat truth.log)"

printf 'adaptation:\n  robots: [ur5]\n  sedes: 2\n' > typo.yaml
"$DVS" adapt typo.yaml --out out2 > typo.log 2>&1 && bad "a misspelt key was accepted"
grep -q "typo.yaml:3: unknown key 'sedes'" typo.log || bad "misspelt key not named with its line: $(cat typo.log)"
[ -e out2/adaptation.csv ] && bad "a failed run wrote adaptation.csv"
printf 'adaptation:\n  robots: [ur5]\n  sampling: [random, clever]\n' > sampling.yaml
"$DVS" adapt sampling.yaml --out out3 > sampling.log 2>&1 && bad "an unknown sampling was accepted"
grep -q "sampling.yaml:3:.*unknown sampling 'clever'" sampling.log || bad "unknown sampling not named with its line: $(cat sampling.log)"
printf 'adaptation:\n  robots: [ur5]\n  world: {marker: ball}\n' > marker.yaml
"$DVS" adapt marker.yaml --out out4 > marker.log 2>&1 && bad "an unknown marker was accepted"
grep -q "marker.yaml:3:.*unknown marker 'ball' (known: cloud, cube)" marker.log || bad "unknown marker not named with its line: $(cat marker.log)"
# a camera knocked 5x further than the issue's bump: the refit takes the prior's wide size,
# and summary.json says in how many seeds (the bump's own size in 8 of 8 seeds at 1x, the wide
# one in 8 of 8 at 5x: tests/core/adaptation_test.cpp)
printf 'seed: 301\nadaptation:\n  robots: [ur5]\n  changes: [camera_moved]\n  new_samples: [2]\n  seeds: 2\n  sampling: [planned]\n  bump_scale: 5\n' > knock.yaml
"$DVS" adapt knock.yaml --out knock --quiet > knock.log 2>&1 || { cat knock.log; bad "dvs adapt with bump_scale failed"; }
[ "$(jq '.curves[0].seeds_with_the_wide_prior' knock/summary.json)" = 2 ] || bad "a 5x knock without the wide prior: $(jq -c '.curves[0]' knock/summary.json)"
grep -q 'times the issue' knock/report.html || bad "the report does not say the bumps are scaled"
# a new marker from 1 sample: no feature is detected twice (two cameras at most, some facing
# away), the refit refuses, and the report and summary.json list it with its reason (the
# table's cell says "no model"); the same seed from 2 samples gives a model
printf 'seed: 3\nadaptation:\n  robots: [ur5]\n  changes: [marker_swapped]\n  new_samples: [1, 2]\n  seeds: 1\n  sampling: [random]\n' > one.yaml
"$DVS" adapt one.yaml --out one > one.log 2>&1 || { cat one.log; bad "dvs adapt with a refused refit failed"; }
jq -e '.refits_without_a_model | length == 1 and .[0].new_samples == 1 and (.[0].why | test("refit: "))' one/summary.json > /dev/null ||
  bad "the refused refit is not listed: $(jq -c .refits_without_a_model one/summary.json)"
jq -e '[.curves[] | select(.new_samples == 2)][0].seeds_with_a_model == 1' one/summary.json > /dev/null || bad "2 samples gave no model"
grep -q "Refits that gave no model (1)" one/report.html && grep -q "<b>no model 1</b>" one/report.html ||
  bad "the report does not show the refused refit"
grep -q "1 refit(s) gave no model" one.log || bad "dvs adapt did not say a refit gave no model: $(cat one.log)"
printf 'adaptation:\n  robots: [ur5]\n  bump_scale: 0\n' > bump.yaml
"$DVS" adapt bump.yaml --out out5 > bump.log 2>&1 && bad "a bump of size 0 was accepted"
grep -q "bump.yaml:3: 'adaptation.bump_scale' must be above 0" bump.log || bad "bad bump_scale not named with its line: $(cat bump.log)"

# a third camera the model has never seen: synth 3 cameras, learn from 2, refit with all 3
"$DVS" synth --robot ur5 --cameras 3 --samples 45 --seed 5 --out all3.jsonl --truth-out truth3.json > synth.log 2>&1 || { cat synth.log; bad "synth failed"; }
python3 - <<'PY' || bad "could not split the dataset"
import json
lines = open("all3.jsonl").read().splitlines()
head = json.loads(lines[0]); rows = [json.loads(l) for l in lines[1:]]
two = dict(head); two["cameras"] = head["cameras"][:2]
with open("two.jsonl", "w") as f:
    f.write(json.dumps(two) + "\n")
    for r in rows[:40]:
        f.write(json.dumps({"q": r["q"], "obs": [o for o in r["obs"] if o[0] < 2]}) + "\n")
with open("new.jsonl", "w") as f:
    f.write(json.dumps(head) + "\n")
    for r in rows[40:]:
        f.write(json.dumps(r) + "\n")
PY
"$DVS" learn --data two.jsonl --out two.json --quiet || bad "learn failed"
"$DVS" refit --model two.json --data new.jsonl --out three.json --quiet || bad "refit with a new camera failed"
[ "$(jq '.cameras | length' three.json)" = 3 ] || bad "the refitted model does not have 3 cameras"
[ "$(jq '.refit.new_cameras' three.json)" = 1 ] || bad "refit.new_cameras is not 1"
"$DVS" eval --model three.json --data new.jsonl > eval.txt 2>&1 || bad "eval of the refitted model failed"
# the refit's forecast where the robot goes (the training samples' configurations): the new
# camera, from 5 samples, is forecast worse than the two the model knew; from 2 samples, worse
# still, and warned about
"$DVS" refit --model two.json --data new.jsonl --out three_fc.json --forecast-at two.jsonl > fc.log 2>&1 || { cat fc.log; bad "refit --forecast-at failed"; }
grep -q "forecast on new samples at the 40 configurations of two.jsonl" fc.log || bad "no forecast printed: $(cat fc.log)"
jq -e '.learned.expected_ratio >= 1 and (.learned.camera_expected_ratio | length) == 3 and
       .learned.camera_expected_ratio[2] > .learned.camera_expected_ratio[0] and
       .learned.camera_expected_ratio[2] > .learned.camera_expected_ratio[1]' three_fc.json > /dev/null ||
  bad "the forecast kept in the model: $(jq -c .learned three_fc.json)"
python3 - <<'PY' || bad "could not cut the new samples to 2"
lines = open("new.jsonl").read().splitlines()
open("new2.jsonl", "w").write("\n".join(lines[:3]) + "\n")
PY
"$DVS" refit --model two.json --data new2.jsonl --out three_2.json --forecast-at two.jsonl > fc2.log 2>&1 || { cat fc2.log; bad "refit from 2 samples failed"; }
grep -q "warning: the new samples determine the module poorly" fc2.log || bad "2 samples of a new camera not warned about: $(cat fc2.log)"
jq -e ".learned.camera_expected_ratio[2] > $(jq .learned.camera_expected_ratio[2] three_fc.json)" three_2.json > /dev/null ||
  bad "2 samples forecast no worse than 5: $(jq -c .learned three_2.json)"
# without --forecast-at: at the samples the model was learned from (its learned.dataset), found
# beside the model when not in the working directory; the same forecast as asked for by name
"$DVS" refit --model two.json --data new.jsonl --out three_auto.json > auto.log 2>&1 || { cat auto.log; bad "refit without --forecast-at failed"; }
grep -q "configurations of two.jsonl (the samples the model was learned from)" auto.log || bad "no default forecast: $(cat auto.log)"
[ "$(jq .learned.expected_ratio three_auto.json)" = "$(jq .learned.expected_ratio three_fc.json)" ] ||
  bad "default forecast $(jq .learned.expected_ratio three_auto.json), asked for $(jq .learned.expected_ratio three_fc.json)"
mkdir -p elsewhere && (cd elsewhere && "$DVS" refit --model ../two.json --data ../new.jsonl --out auto.json > auto.log 2>&1) ||
  bad "refit from another directory failed"
jq -e '.learned.expected_ratio >= 1' elsewhere/auto.json > /dev/null || bad "the training samples beside the model were not found"
jq 'del(.learned.dataset)' two.json > nodata.json
"$DVS" refit --model nodata.json --data new.jsonl --out nodata_fit.json > nodata.log 2>&1 || bad "refit of a model naming no samples failed"
grep -q "no forecast of the updated model's error: .*give --forecast-at" nodata.log || bad "no forecast not said: $(cat nodata.log)"
"$DVS" refit --model two.json --data new.jsonl --out bad_fc.json --forecast-at truth3.json > badfc.log 2>&1 && bad "a model file was taken as configurations"
[ -e bad_fc.json ] && bad "a failed refit wrote its model"

# links changed by a tool adapter (dvs synth --change kinematics_changed: mm-level link errors
# and a few cm on the last link): the learned model keeps the last link in the structure, so
# the kinematics alone explain 10 new samples only to about 2x the detections' noise (seed 1:
# 0.75 px against 0.38, and 3.2 px on new samples, 8.5x the floor). Refused with both modules
# to choose, nothing written; with --structure too it is written.
"$DVS" synth --robot ur5 --samples 50 --seed 1 --out base.jsonl > synth_kc.log 2>&1 &&
  "$DVS" synth --robot ur5 --samples 10 --seed 1 --change kinematics_changed --out links.jsonl >> synth_kc.log 2>&1 &&
  "$DVS" learn --data base.jsonl --out base.json --quiet || { cat synth_kc.log; bad "synth or learn for the link change failed"; }
"$DVS" refit --model base.json --data links.jsonl --kinematics --out links_k.json > links_k.log 2>&1 &&
  bad "a refit of the kinematics alone that does not explain the samples was written"
grep -q "refit: the kinematics do not explain the new samples: .*x the detections' noise" links_k.log &&
  grep -q -- "--structure" links_k.log || bad "the refused refit does not say why and what to choose: $(cat links_k.log)"
[ -e links_k.json ] && bad "a refused refit wrote its model"
"$DVS" refit --model base.json --data links.jsonl --kinematics --structure --out links_ks.json > links_ks.log 2>&1 ||
  { cat links_ks.log; bad "the refit of the kinematics and the structure failed"; }

[ $fails -eq 0 ] && echo "adapt_small: all checks passed"
exit $((fails > 0))
