#!/usr/bin/env bash
# dvs learn forecasts its model's error on new samples, the model keeps it, and dvs eval shows
# it beside the error it measures, and says so when the data are not like the training data.
# usage: learn_forecast.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/expect.bash"
source "$(dirname "$0")/lib/setup.bash" "$@"
needs python3

"$DVS" synth --robot xarm6 --seed 5 --samples 30 --out train.jsonl --test-out test.jsonl --truth-out truth.json \
  --quiet || { echo "dvs synth failed"; exit 1; }
"$DVS" synth --robot xarm6 --seed 6 --samples 30 --out other.jsonl --test-out other_test.jsonl --quiet ||
  { echo "dvs synth failed"; exit 1; }
run learn "$DVS" learn --data train.jsonl --out model.json
[ "$rc" -eq 0 ] && ok || bad "learn: exit $rc: $(tail -c 300 learn.log)"
grep -qE "forecast on new samples: 1\.[0-9]+x the noise floor" learn.log && ok ||
  bad "learn printed no forecast: $(tail -c 400 learn.log)"

# the axes drawn to the arm's design: printed, listed in the model (an xArm 6: 2-3 parallel, the
# others perpendicular), none with --axis-tolerance 0, and a tolerance out of range refused
grep -q "axes     drawn to the arm's design (0.2 deg): .*2-3 parallel" learn.log && ok ||
  bad "learn printed no axes drawn to the design: $(grep axes learn.log)"
python3 -c 'import json, sys; a = json.load(open("model.json"))["learned"]["axes"]; print(a); sys.exit(0 if "2-3 parallel" in a else 1)' &&
  ok || bad "model.json lists no learned.axes with 2-3 parallel"
run learn_free "$DVS" learn --data train.jsonl --out free.json --axis-tolerance 0
[ "$rc" -eq 0 ] && ! grep -q "drawn to the arm" learn_free.log &&
  python3 -c 'import json, sys; sys.exit(0 if json.load(open("free.json"))["learned"]["axes"] == [] else 1)' && ok ||
  bad "learn --axis-tolerance 0: exit $rc: $(grep axes learn_free.log)"
run learn_bad "$DVS" learn --data train.jsonl --out bad.json --axis-tolerance -1
[ "$rc" -ne 0 ] && [ ! -e bad.json ] && grep -q -- "--axis-tolerance" learn_bad.log && ok ||
  bad "learn --axis-tolerance -1: exit $rc: $(cat learn_bad.log)"

# the cameras drawn to how cameras are made: printed, the spreads kept in the model, none with
# --no-camera-prior (the learned.camera_prior spreads all 0)
grep -q "cameras  drawn to how cameras are made: square pixels (1%), the principal point at the centre (3% of the width)" learn.log &&
  python3 -c 'import json, sys; p = json.load(open("model.json"))["learned"]["camera_prior"]; print(p); sys.exit(0 if p == {"aspect": 0.01, "principal": 0.03, "tangential": 0.01} else 1)' &&
  ok || bad "learn printed or kept no camera prior: $(grep cameras learn.log)"
run learn_nocam "$DVS" learn --data train.jsonl --out nocam.json --no-camera-prior
[ "$rc" -eq 0 ] && ! grep -q "how cameras are made" learn_nocam.log &&
  python3 -c 'import json, sys; p = json.load(open("nocam.json"))["learned"]["camera_prior"]; sys.exit(0 if set(p.values()) == {0} else 1)' &&
  ok || bad "learn --no-camera-prior: exit $rc: $(grep cameras learn_nocam.log)"

# the same world: the measured error is the forecast, to the spread of one seed about its
# forecast (0.013-0.03 of the floor) and of a 100-sample mean (about 2%): within 10%
run eval_same "$DVS" eval --model model.json --data test.jsonl --json
python3 - eval_same.log <<'PY' && ok || bad "eval on the same world: $(head -c 400 eval_same.log)"
import json, sys
j = json.load(open(sys.argv[1]))
f, m = j["forecast"], j["overall"]["mean"]
print(f"forecast {f['mean_px']:.4f} px ({f['ratio']:.3f}x), measured {m:.4f} px")
sys.exit(0 if 0.9 < m / f["mean_px"] < 1.1 and 1.0 < f["ratio"] < 1.2 and not f["far_above"] else 1)
PY
# ... and each camera's own forecast beside its error, to the same 10% (each camera has half the
# detections: a 100-sample mean's spread of about 3%)
python3 - eval_same.log <<'PY' && ok || bad "eval per camera on the same world: $(head -c 600 eval_same.log)"
import json, sys
cams = json.load(open(sys.argv[1]))["cameras"]
for c in cams:
    print(f"{c['name']}: forecast {c['forecast_mean_px']:.4f} px, measured {c['mean']:.4f} px")
sys.exit(0 if len(cams) == 2 and all(0.9 < c["mean"] / c["forecast_mean_px"] < 1.1 for c in cams) else 1)
PY
run eval_table "$DVS" eval --model model.json --data test.jsonl
grep -qE "^camera .* forecast px$" eval_table.log && grep -qE "^cam1 +[0-9]+( +[0-9.]+){4}$" eval_table.log && ok ||
  bad "eval's table has no forecast column: $(head -c 400 eval_table.log)"
# one tag, two cameras, seed 10: camera 0 sees it in 6 of the 50 samples; the overall forecast
# (1.10x) hides it, its own (1.35x) does not, and learn says how many samples would do
"$DVS" synth --planar --features 4 --seen-only --seed 10 --out tag.jsonl --quiet || { echo "dvs synth failed"; exit 1; }
run learn_tag "$DVS" learn --data tag.jsonl --out tag_model.json
[ "$rc" -eq 0 ] && grep -qE "forecast per camera: cam0 1\.[0-9]+x \(marker in 6 of 50 samples\), cam1" learn_tag.log &&
  grep -qE "warning: the training data determine camera cam0 poorly: .*in 6 of 50 samples\); about [0-9]+ samples in which it detects the marker would give 1.05x" learn_tag.log &&
  ! grep -q "determine camera cam1" learn_tag.log && ok ||
  bad "learn, one tag: exit $rc, no warning about camera cam0: $(grep -E 'forecast|warning' learn_tag.log)"
python3 -c 'import json, sys; r = json.load(open("tag_model.json"))["learned"]["camera_expected_ratio"]; print(r); sys.exit(0 if len(r) == 2 and r[0] > 1.25 > r[1] else 1)' &&
  ok || bad "tag_model.json: no learned.camera_expected_ratio with camera 0 above 1.25"
# --start: the fit from a model learned before stays where it is (one start, the same training
# error to 1e-4 px), from the true model too; the start model's gauge is named; a start of
# another shape is refused by its file, and no model is written
run learn_warm "$DVS" learn --data train.jsonl --out warm.json --start model.json
[ "$rc" -eq 0 ] && grep -q "init: the given model" learn_warm.log && ok || bad "learn --start: exit $rc: $(tail -c 300 learn_warm.log)"
python3 - model.json warm.json <<'PY' && ok || bad "learn --start moved the model"
import json, sys
a, b = (json.load(open(f))["learned"] for f in sys.argv[1:])
print(a["train_mean_px"], b["train_mean_px"], b["starts_tried"], b.get("start"))
sys.exit(0 if abs(a["train_mean_px"] - b["train_mean_px"]) < 1e-4 and b["starts_tried"] == 1 and b["start"] == "model.json" else 1)
PY
python3 -c 'import json, sys; g = json.load(open("warm.json"))["gauge"]; print(g); sys.exit(0 if g == "that of the start model, model.json" else 1)' &&
  ok || bad "warm.json does not name its gauge"
run learn_truth "$DVS" learn --data train.jsonl --out from_truth.json --start truth.json
[ "$rc" -eq 0 ] && ok || bad "learn --start truth.json: exit $rc: $(tail -c 300 learn_truth.log)"
refused learn_start_tag "--start tag_model.json: the start model has 6 joints, 2 camera\(s\) and 4 features; the dataset 6, 2 and [0-9]+" \
  "$DVS" learn --data train.jsonl --out never.json --start tag_model.json
[ -e never.json ] && bad "a refused --start wrote its model" || ok
refused learn_start_nofull "--start model.json: a fit from a given model is stage C's, and the method nofull has none" \
  "$DVS" learn --data train.jsonl --out never.json --start model.json --method nofull

# another world (other cameras): far above the forecast, and said so
run eval_other "$DVS" eval --model model.json --data other_test.jsonl
[ "$rc" -eq 0 ] && grep -q "not like the training data" eval_other.log && ok ||
  bad "eval on another world: exit $rc, no warning: $(head -c 400 eval_other.log)"
# ... and no lens hint then: a misfit that large bends the residuals whatever the lens
! grep -q "radial pattern" eval_other.log && ok || bad "eval on another world hints at a lens: $(cat eval_other.log)"
# a model without a forecast (the true model) shows none
run eval_truth "$DVS" eval --model truth.json --data test.jsonl
[ "$rc" -eq 0 ] && ! grep -q "forecast" eval_truth.log && ok || bad "eval of the true model: $(head -c 300 eval_truth.log)"
# dvs servo's change detector takes the model's forecast error as its usual error, and says so
python3 -c 'import json; print(json.dumps({"obs": [[0, j, 300 + 10 * (j % 2), 200 + 10 * (j // 2)] for j in range(4)]}))' >target.json
run servo "$DVS" servo --model model.json --target target.json </dev/null
want=$(python3 -c 'import json; print("%g" % json.load(open("eval_same.log"))["forecast"]["mean_px"])')
[ "$rc" -eq 0 ] && grep -q "usual error as $want px (its forecast by dvs learn)" servo.log && ok ||
  bad "servo: exit $rc, not the forecast $want px: $(cat servo.log)"
run servo_truth "$DVS" servo --model truth.json --target target.json </dev/null
[ "$rc" -eq 0 ] && grep -q "usual error as 0.3 px (no forecast" servo_truth.log && ok || bad "servo, true model: $(cat servo_truth.log)"
# an arm held still: the same 30 views, each in 3 frames (the frames' own noise added), are
# forecast as 30 views, and said so; 2 views in 30 frames are refused
python3 - <<'PY' || bad "could not write the held-still datasets"
import json, random
random.seed(7)
lines = open("train.jsonl").read().splitlines()
rows = [json.loads(l) for l in lines[1:]]
def frames(views, each, out):
    with open(out, "w") as f:
        f.write(lines[0] + "\n")
        for r in views:
            for _ in range(each):
                f.write(json.dumps({"q": r["q"], "obs": [[c, j, u + random.gauss(0, 0.3), v + random.gauss(0, 0.3)]
                                                          for c, j, u, v in r["obs"]]}) + "\n")
frames(rows, 3, "still3.jsonl")
frames(rows[:2], 15, "still2.jsonl")
PY
run learn_still "$DVS" learn --data still3.jsonl --out still.json
[ "$rc" -eq 0 ] && grep -q "from the information in these 90 samples (30 distinct views: the others repeat one, an arm held still)" learn_still.log &&
  ok || bad "learn from repeated views: exit $rc: $(grep -E 'forecast|error' learn_still.log)"
refused learn_still2 "too few distinct arm configurations to determine the model: the 30 samples with at least 3 detections hold 2 " \
  "$DVS" learn --data still2.jsonl --out never.json
[ -e never.json ] && bad "a refused learn wrote its model" || ok
finish
