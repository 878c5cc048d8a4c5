#!/usr/bin/env bash
# Nothing is written that cannot be read back or that does not explain its own data (issue 12,
# class 4): synth refuses a non-finite noise; learn refuses detections that do not move with
# the joints; refit refuses to write a model that does not explain the new samples; each with
# a message saying why, and no output file. A model whose camera has a focal length that is not
# a finite number > 0 is refused when read, naming the file and the camera.
# usage: bad_models.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/expect.bash"
source "$(dirname "$0")/lib/setup.bash" "$@"

"$DVS" synth --out d.jsonl --truth-out truth.json --samples 30 --seed 3 --quiet || { echo "dvs synth failed"; exit 1; }
"$DVS" synth --out other.jsonl --samples 12 --seed 4 --quiet || { echo "dvs synth failed"; exit 1; }

for v in nan inf -inf; do
  refused "synth_noise_$v" "--noise.*not a finite number" "$DVS" synth --out s.jsonl --noise "$v" --quiet
done
ls s.jsonl* >/dev/null 2>&1 && bad "synth wrote $(ls s.jsonl*)" || ok

# constant detections: every sample shows the first sample's detections, the joints still move
awk 'NR == 1 { print; next }
  { i = index($0, "\"obs\":"); if (NR == 2) obs = substr($0, i); print substr($0, 1, i - 1) obs }' d.jsonl >constant.jsonl
[ "$(tail -n +2 constant.jsonl | sed 's/.*"obs"://' | sort -u | wc -l)" -eq 1 ] && ok || bad "constant.jsonl is not constant"
refused learn_constant "camera 0 \(.*\): no detection moves" "$DVS" learn --data constant.jsonl --out m.json --quiet
[ -e m.json ] && bad "learn wrote a model of constant detections" || ok

# refit on samples of another world (other cameras and features): refused, nothing written
refused refit_other "does not explain the new samples.* px" \
  "$DVS" refit --model truth.json --data other.jsonl --camera 0 --out r.json --quiet
[ -e r.json ] && bad "refit wrote a model that does not explain its data" || ok
# ... while a refit on samples of the same world is written
run refit_same "$DVS" refit --model truth.json --data d.jsonl --camera 1 --out r.json --quiet
[ "$rc" -eq 0 ] && [ -s r.json ] && ok || bad "refit_same: exit $rc: $(cat refit_same.log)"

# focal lengths: truth.json (written by dump(1), one key per line) with the second camera's
# fx or fy replaced; `dvs eval` reads the model and must refuse it, naming file, key and camera
with_focal() {  # with_focal KEY VALUE: truth.json, the KEY line of cameras[1] set to VALUE
  awk -v key="\"$1\":" -v val="$2" '$1 == key && ++seen == 2 { sub(/:.*/, ": " val ",") } { print }' truth.json
}
cam1=$(grep '"name"' truth.json | sed -n 2p | sed 's/.*: "\(.*\)".*/\1/')
[ -n "$cam1" ] && ok || bad "truth.json: no second camera name"
for c in "fx -26666" "fy 0" "fx -0.0" "fy -1e-300"; do
  read -r key val <<<"$c"
  f=focal_${key}_$val.json
  with_focal "$key" "$val" >"$f"
  grep -q "\"$key\": $val," "$f" && ok || bad "$f: the edit did not apply"
  refused "focal_${key}_$val" "^dvs: error: $f: \"cameras\[1\]\.$key\" \(camera \"$cam1\"\) must be > 0.*, got ${val//./\\.}\$" \
    "$DVS" eval --model "$f" --data d.jsonl
done
# a focal length beyond a double is refused by the JSON reader, naming the file and the number
# (dvs eval's format check, net.cpp, reads the file first and does not name the key)
with_focal fx 1e999 >focal_inf.json
refused focal_inf "^dvs: error: focal_inf\.json.*1e999" "$DVS" eval --model focal_inf.json --data d.jsonl
# the unedited model is read
run focal_good "$DVS" eval --model truth.json --data d.jsonl
[ "$rc" -eq 0 ] && ok || bad "focal_good: exit $rc: $(cat focal_good.log)"

finish
