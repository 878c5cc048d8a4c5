#!/usr/bin/env bash
# dvs collect on a shipped scenario (issue 3): dataset, true model and annotated PNGs are
# written; bad scenarios name file, line and key; a camera that never sees the marker is
# reported by name. Skips (77) when dvs was built without the MuJoCo plugin.
# usage: collect_basic.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"
failed=0
bad() {
  failed=$((failed + 1))
  echo "FAIL: $*"
}

if ! "$DVS" collect --help >/dev/null 2>&1; then
  echo "dvs has no collect command"; exit 1
fi
"$DVS" collect "$SRC/scenarios/ur5.yaml" --samples 4 --out probe.jsonl --quiet >probe.log 2>&1
if grep -q "built without the MuJoCo plugin" probe.log; then
  echo "SKIP: no MuJoCo plugin"; exit 77
fi

# a small collection with images and the true model
"$DVS" collect "$SRC/scenarios/ur5.yaml" --samples 8 --seed 3 --out d.jsonl --images img --truth-out truth.json >c.log 2>&1
rc=$?
[ $rc -eq 0 ] || bad "collect exit $rc: $(cat c.log)"
[ "$(wc -l <d.jsonl)" -eq 9 ] || bad "expected header + 8 samples in d.jsonl"
head -1 d.jsonl | grep -q '"format":"durablevs-dataset/1"' || bad "dataset header: $(head -1 d.jsonl)"
head -1 d.jsonl | grep -q '"features":12' || bad "12 features expected"
grep -q '"format": *"durablevs-model/1"' truth.json || bad "truth model format"
[ "$(ls img/*.png 2>/dev/null | wc -l)" -eq 16 ] || bad "expected 16 PNGs (8 samples x 2 cameras), got $(ls img | wc -l)"
[ -f img/sample_0000_left.png ] && [ -f img/sample_0007_right.png ] || bad "PNG names"
head -c 8 img/sample_0000_left.png | od -An -c | grep -q "P   N   G" || bad "not a PNG"
grep -q "8 samples from" c.log || bad "no summary: $(cat c.log)"
# the true model predicts the detections to the detector's accuracy
"$DVS" eval --model truth.json --data d.jsonl --json >e.json 2>e.log || bad "eval failed: $(cat e.log)"
python3 - e.json <<'PY' || bad "true model error on collected data"
import json, sys
o = json.load(open(sys.argv[1]))["overall"]
print("true model on 8 samples: mean %.3f median %.3f px over %d corners" % (o["mean"], o["median"], o["count"]))
sys.exit(0 if o["mean"] < 0.35 and o["median"] < 0.25 and o["count"] >= 48 else 1)
PY
# the same seed gives the same data
"$DVS" collect "$SRC/scenarios/ur5.yaml" --samples 8 --seed 3 --out d2.jsonl --quiet >/dev/null 2>&1
cmp -s <(sed 's/,"t":[0-9.e-]*//' d.jsonl) <(sed 's/,"t":[0-9.e-]*//' d2.jsonl) || bad "same seed, different data"

# bad scenarios: file, line and key
mkdir -p sc/robots
cp "$SRC"/scenarios/robots/*.yaml sc/robots/
cat >sc/typo.yaml <<'Y'
seed: 1
world:
  robot: ur5
  cameras:
    - {name: left, position: [1.5, 0, 1], look_at: [0.4, 0, 0.4]}
    - {name: right, position: [1.5, 0.4, 1], lok_at: [0.4, 0, 0.4]}
Y
"$DVS" collect sc/typo.yaml --out x.jsonl >t.log 2>&1
rc=$?
[ $rc -ne 0 ] || bad "typo accepted"
grep -q "sc/typo.yaml:6: unknown key 'lok_at' in 'world.cameras\[1\]'" t.log || bad "typo message: $(cat t.log)"
[ ! -e x.jsonl ] || bad "output written for a bad scenario"
sed 's/robot: ur5/robot: ur4/' sc/typo.yaml | sed 's/lok_at/look_at/' >sc/norobot.yaml
"$DVS" collect sc/norobot.yaml --out x.jsonl >r.log 2>&1 && bad "unknown robot accepted"
grep -q "sc/norobot.yaml:3: unknown robot 'ur4' for 'world.robot'" r.log || bad "robot message: $(cat r.log)"
sed 's/lok_at/look_at/; s/fovy: 30//' sc/typo.yaml | sed 's/{name: left,/{name: left, fovy: narrow,/' >sc/type.yaml
"$DVS" collect sc/type.yaml --out x.jsonl >y.log 2>&1 && bad "wrong type accepted"
grep -q "sc/type.yaml:5: expected a number for 'world.cameras\[0\].fovy', got 'narrow'" y.log || bad "type message: $(cat y.log)"

# a camera looking away is reported by name
sed "s/lok_at: \[0.4, 0, 0.4\]/look_at: [3, 2, 1]/" sc/typo.yaml >sc/blind.yaml
sed -i "s/{name: left, position: \[1.5, 0, 1\], look_at: \[0.4, 0, 0.4\]}/$(grep -o '{name: left[^}]*}' "$SRC/scenarios/ur5.yaml" | sed 's/[][\/&]/\\&/g')/" sc/blind.yaml
"$DVS" collect sc/blind.yaml --samples 3 --out blind.jsonl >b.log 2>&1
rc=$?
[ $rc -eq 3 ] || bad "blind camera: exit $rc (expected 3): $(cat b.log)"
grep -q "camera 'right' never saw the marker" b.log || bad "blind camera not named: $(cat b.log)"

# a broken GL driver gives one clear message, not a crash (Mesa segfaults on this one)
GALLIUM_DRIVER=no_such_driver "$DVS" collect "$SRC/scenarios/ur5.yaml" --samples 2 --out gl.jsonl >gl.log 2>&1
rc=$?
if [ $rc -ne 0 ]; then
  [ $rc -eq 2 ] && grep -q "OSMesa" gl.log || bad "broken GL driver: exit $rc: $(cat gl.log)"
  [ "$(grep -c . gl.log)" -eq 1 ] || bad "broken GL driver: more than one line: $(cat gl.log)"
fi

# collect.up_to is the runner's (it learns between rounds): dvs collect says so, and collects
# collect.samples
sed 's/^collect: {samples: 50, babble_rad: 0.3}/collect: {samples: 3, babble_rad: 0.3, up_to: 60}/' \
  "$SRC/scenarios/ur5.yaml" >upto.yaml
grep -q "up_to: 60" upto.yaml || bad "test setup: no up_to in upto.yaml"
"$DVS" collect upto.yaml --seed 3 --out upto.jsonl >upto.log 2>&1 || bad "collect with up_to: $(cat upto.log)"
[ "$(wc -l <upto.jsonl)" -eq 4 ] || bad "collect with up_to: expected header + 3 samples"
grep -q "collect.up_to (60) is for dvs run" upto.log && grep -q "collecting collect.samples (3)" upto.log ||
  bad "collect with up_to said nothing of it: $(cat upto.log)"

[ $failed -eq 0 ] && echo "collect_basic: all checks passed"
exit $((failed > 0))
