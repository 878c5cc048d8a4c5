#!/usr/bin/env bash
# Issue 3's target on the UR5: a model learned by `dvs learn` from 50 collected samples
# predicts a separate collected test set of 100 samples within 1.2x of that test set's noise
# floor (the true model's error) and under 0.5 px mean. Skips (77) without the MuJoCo plugin.
# usage: collect_learn_ur5.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"

"$DVS" collect "$SRC/scenarios/ur5.yaml" --samples 4 --out probe.jsonl --quiet >probe.log 2>&1
if grep -q "built without the MuJoCo plugin" probe.log; then
  echo "SKIP: no MuJoCo plugin"; exit 77
fi
set -e
"$DVS" collect "$SRC/scenarios/ur5.yaml" --samples 50 --out train.jsonl --truth-out truth.json
"$DVS" collect "$SRC/scenarios/ur5.yaml" --samples 100 --seed 1001 --out test.jsonl --quiet
"$DVS" learn --data train.jsonl --out learned.json --quiet
"$DVS" eval --model truth.json --data test.jsonl --json >truth_eval.json
"$DVS" eval --model learned.json --data test.jsonl --json >learned_eval.json
set +e
python3 - truth_eval.json learned_eval.json <<'PY'
import json, sys
t = json.load(open(sys.argv[1]))["overall"]["mean"]
l = json.load(open(sys.argv[2]))["overall"]["mean"]
print("UR5, 100 test samples: true model (noise floor) %.4f px, learned %.4f px, ratio %.3f" % (t, l, l / t))
ok = l <= 1.2 * t and l < 0.5
print("PASS" if ok else "FAIL: learned model must be within 1.2x of the noise floor and under 0.5 px")
sys.exit(0 if ok else 1)
PY
