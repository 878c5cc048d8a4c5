#!/usr/bin/env bash
# Real lenses in the MuJoCo world (issue 11): scenarios/ur5_lens.yaml distorts both cameras'
# renders (cv::remap) before AprilTag detection. Learned with --lens auto the model finds the
# lens, is written as durablevs-model/2 and predicts held-out detections within 1.1x the true
# model's error; learned without it, the model is worse and `dvs eval` shows the radial
# pattern of its residuals. A lens given with the wrong count or folding the image is refused.
# Skips (77) when dvs was built without the MuJoCo plugin.
# usage: lens_mujoco.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"
needs jq python3
fails=0
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }

timeout 300 "$DVS" collect "$SRC/scenarios/ur5_lens.yaml" --samples 160 --out all.jsonl --truth-out truth.json --quiet > collect.log 2>&1
rc=$?
if [ $rc -ne 0 ] && grep -q "built without the MuJoCo plugin" collect.log; then
  echo "SKIP: no MuJoCo plugin"; exit 77
fi
[ $rc -eq 0 ] || { cat collect.log; bad "collect failed"; exit 1; }
python3 - <<'PY' || bad "could not split the dataset"
lines = open("all.jsonl").read().splitlines()
open("train.jsonl", "w").write("\n".join([lines[0]] + lines[1:101]) + "\n")
open("test.jsonl", "w").write("\n".join([lines[0]] + lines[101:]) + "\n")
PY
grep -q '"distortion"' truth.json || bad "the true model has no lens"

"$DVS" learn --data train.jsonl --out auto.json > auto.log 2>&1 || { cat auto.log; bad "learn --lens auto failed"; }
grep -q "lens pattern" auto.log || bad "learn did not report the lens: $(tail -3 auto.log)"
[ "$(jq -r .format auto.json)" = "durablevs-model/2" ] || bad "a distorted model is not durablevs-model/2"
"$DVS" learn --data train.jsonl --out off.json --lens off --quiet || bad "learn --lens off failed"
[ "$(jq -r .format off.json)" = "durablevs-model/1" ] || bad "a pinhole model is not durablevs-model/1"

mean() { "$DVS" eval --model "$1" --data test.jsonl --json | jq '.overall.mean'; }
floor=$(mean truth.json); with=$(mean auto.json); without=$(mean off.json)
echo "held-out mean: true model $floor px, learned with the lens $with px, without $without px"
awk -v a="$with" -v f="$floor" 'BEGIN { exit !(a <= 1.1 * f) }' || bad "with the lens: $with px, floor $floor px (more than 1.1x)"
awk -v a="$with" -v b="$without" 'BEGIN { exit !(b >= 1.2 * a) }' || bad "without the lens ($without px) is not clearly worse than with it ($with px)"
"$DVS" eval --model off.json --data test.jsonl > off_eval.txt 2>&1
grep -q "radial pattern" off_eval.txt || bad "eval of the pinhole model shows no radial pattern: $(cat off_eval.txt)"
# its forecast counts the information in its data, not what it lacks: its training error says that
grep -q "its error on its own training detections: .* above that forecast" off_eval.txt ||
  bad "eval of the pinhole model does not say its training error is above its forecast: $(cat off_eval.txt)"
grep -q "not like the training data" off_eval.txt && bad "eval of the pinhole model calls the test data unlike its training data: $(cat off_eval.txt)"
"$DVS" eval --model auto.json --data test.jsonl > auto_eval.txt 2>&1
grep -q "radial pattern" auto_eval.txt && bad "eval of the model with the lens still shows a radial pattern: $(cat auto_eval.txt)"
[ "$("$DVS" eval --model off.json --data test.jsonl --json | jq '[.cameras[].radial.lens_like] | all')" = "true" ] \
  || bad "eval --json: lens_like is not set for both cameras"

# bad lenses: the key is named with its line
sed 's/distortion: \[-0.2, 0.05, 0.0008, -0.0005\]/distortion: [-0.2, 0.05, 0.0008]/' "$SRC/scenarios/ur5_lens.yaml" > three.yaml
"$DVS" collect three.yaml --samples 2 --out x.jsonl > three.log 2>&1 && bad "a lens of 3 numbers was accepted"
grep -q "three.yaml:1[0-9]:.*world.cameras\[0\].distortion" three.log || bad "3-number lens not named: $(cat three.log)"
sed 's/distortion: \[-0.2, 0.05, 0.0008, -0.0005\]/distortion: [-3, 0, 0, 0]/' "$SRC/scenarios/ur5_lens.yaml" > fold.yaml
"$DVS" collect fold.yaml --samples 2 --out y.jsonl > fold.log 2>&1 && bad "a folding lens was accepted"
grep -q "folds the image" fold.log || bad "folding lens not explained: $(cat fold.log)"
[ -e x.jsonl ] || [ -e y.jsonl ] && bad "a refused scenario wrote a dataset"

[ $fails -eq 0 ] && echo "lens_mujoco: all checks passed"
exit $((fails > 0))
