#!/usr/bin/env bash
# dvs servo --durable, fed the frames of a changed world (dvs synth --change: a bumped camera, a
# camera the model lacks): it names the change within three frames, re-learns that module from
# the frames, writes the new model (--save-model), and that model predicts new samples of the
# changed world near the noise floor where the old one is pixels off. Its options refuse what
# makes no sense. (The closed loop, the arm moving on the commands, is tests/core
# live_durable_test.cpp.)
# usage: servo_durable.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/expect.bash"
source "$(dirname "$0")/lib/setup.bash" "$@"
needs python3

"$DVS" synth --seed 3 --samples 50 --out train.jsonl --truth-out truth.json --quiet || { echo "dvs synth failed"; exit 1; }
sed -n 2p train.jsonl >target.json  # a sample line: its joints are the target
for change in camera_moved camera_added; do
  "$DVS" synth --seed 3 --change $change --samples 40 --out $change.jsonl --test-out ${change}_test.jsonl \
    --truth-out ${change}_truth.json --quiet || { echo "dvs synth --change $change failed"; exit 1; }
  # the samples as frames, 0.1 s apart
  awk 'NR > 1 { printf "{\"t\":%.1f,%s\n", (NR - 1) * 0.1, substr($0, 2) }' $change.jsonl >${change}_frames.jsonl
done

# --- a bumped camera. The frames are a recording, read as fast as the file gives them: each
# waits for its fits (--fit-inline), so that the same frames give the same events. (Live, the
# fits run in the background while the frames go on, as a live arm needs:
# tests/core/live_durable_test.cpp, and tests/mujoco/servo_pipe_test.cpp through a pipe.)
run moved bash -c "'$DVS' servo --durable --fit-inline --model truth.json --target target.json --save-model moved_model.json \
  --timeout 0 <camera_moved_frames.jsonl >moved_out.jsonl"
[ "$rc" -eq 0 ] && ok || bad "moved: exit $rc: $(tail -c 300 moved.log)"
grep -q "re-learning(s), the model now in moved_model.json" moved.log && ok || bad "moved: no summary line: $(tail -c 300 moved.log)"
# the events: detected within 3 frames, the camera's pose re-learned, one command per frame
python3 - moved_out.jsonl <<'PY' && ok || bad "moved: events wrong: $(grep event moved_out.jsonl | head -c 600)"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
cmds = [l for l in lines if l["type"] == "command"]
ev = [l for l in lines if l["type"] == "event"]
det = [e for e in ev if e["event"] == "detected"]
ref = [e for e in ev if e["event"] in ("refit", "refined")]
print(f"{len(cmds)} commands; " + "; ".join(f'{e["frame"]} {e["event"]} {e["module"]}' for e in ev))
sys.exit(0 if len(cmds) == 40 and det and det[0]["frame"] <= 2 and det[0]["cameras"] == ["cam1"]
         and ref and ref[0]["module"] == "camera_pose" and not any(e["event"] in ("failed", "lost") for e in ev) else 1)
PY
# the saved model against the changed world's own: 0.3 px noise on ~1700 test detections puts
# the floor's mean within about 1% of its value; a pose refitted from 10-40 frames is forecast
# at 1.01-1.04x (dvs adapt), so 1.10 is well clear of both; the old model is tens of px off.
ratio() {  # model dataset -> mean px over the true model's
  python3 - "$DVS" "$1" "$2" "$3" <<'PY'
import json, subprocess, sys
dvs, model, truth, data = sys.argv[1:]
mean = lambda m: json.loads(subprocess.run([dvs, "eval", "--model", m, "--data", data, "--json"], check=True,
                                           capture_output=True, text=True).stdout)["overall"]["mean"]
print(f"{mean(model) / mean(truth):.4f}")
PY
}
r=$(ratio moved_model.json camera_moved_truth.json camera_moved_test.jsonl)
echo "bumped camera: the saved model at ${r}x the floor"
python3 -c "import sys; sys.exit(0 if 0.9 < $r <= 1.10 else 1)" && ok || bad "moved: saved model ${r}x the floor"
r0=$(ratio truth.json camera_moved_truth.json camera_moved_test.jsonl)
echo "bumped camera: the old model at ${r0}x"
python3 -c "import sys; sys.exit(0 if $r0 > 10 else 1)" && ok || bad "moved: the old model only ${r0}x the floor"
grep -q '"durable"' moved_model.json && grep -q '"expected_ratio"' moved_model.json && ok ||
  bad "moved: the saved model does not say where it came from or its forecast"

# the same frames from the file without --fit-inline: a replay, so each frame waits for its fits
# all the same (said on stderr), and the commands and events are the --fit-inline run's (but the
# fits' wall-clock seconds); --fit-background keeps the fits beside the frames (no such line)
run moved_file bash -c "'$DVS' servo --durable --model truth.json --target target.json --timeout 0 \
  <camera_moved_frames.jsonl >moved_file_out.jsonl"
[ "$rc" -eq 0 ] && grep -q "the frames come from a file (a replay): each frame waits for its re-learning fits" \
  moved_file.log && ok || bad "moved, file: exit $rc, or no note of the replay: $(tail -c 300 moved_file.log)"
python3 - moved_out.jsonl moved_file_out.jsonl <<'PY' && ok || bad "moved, file: the output differs from --fit-inline's"
import json, sys
def lines(path):
    out = []
    for l in open(path):
        d = json.loads(l)
        d.pop("seconds", None)
        out.append(d)
    return out
a, b = lines(sys.argv[1]), lines(sys.argv[2])
print(f"{len(a)} and {len(b)} lines; {sum(x != y for x, y in zip(a, b))} differ")
sys.exit(0 if a == b else 1)
PY
run moved_background bash -c "'$DVS' servo --durable --fit-background --model truth.json --target target.json \
  --timeout 0 <camera_moved_frames.jsonl >/dev/null"
[ "$rc" -eq 0 ] && ! grep -q "the frames come from a file" moved_background.log && ok ||
  bad "moved, --fit-background: exit $rc, or taken as a replay: $(tail -c 300 moved_background.log)"

# --- a camera the model lacks: refused as a bad frame unless named by --new-camera
run added_unnamed bash -c "'$DVS' servo --durable --model truth.json --target target.json --timeout 0 \
  <camera_added_frames.jsonl >added_unnamed_out.jsonl"
grep -q '"reason":"bad_frame"' added_unnamed_out.jsonl && grep -q -- "--new-camera" added_unnamed.log && ok ||
  bad "added, unnamed: frames with camera 2 not refused, or the message does not name --new-camera: $(head -c 300 added_unnamed.log)"
run added bash -c "'$DVS' servo --durable --fit-inline --model truth.json --target target.json --new-camera cam2:640x480 \
  --save-model added_model.json --timeout 0 <camera_added_frames.jsonl >added_out.jsonl"
[ "$rc" -eq 0 ] && grep -q '"event":"refit"' added_out.jsonl && grep -q '"module":"new_camera"' added_out.jsonl && ok ||
  bad "added: no new camera learned: $(grep event added_out.jsonl | head -c 400) $(tail -c 300 added.log)"
r=$(ratio added_model.json camera_added_truth.json camera_added_test.jsonl)
echo "added camera: the saved model at ${r}x the floor"
# a new camera from 5-40 frames: 1.1-1.3x forecast from 5 (dvs adapt), less from more
python3 -c "import sys; sys.exit(0 if 0.9 < $r <= 1.15 else 1)" && ok || bad "added: saved model ${r}x the floor"

# --- the marker gone for good: 5 frames of the unchanged world, then 25 without a detection. The
# robot is stopped for good after 20 of them (marker_lost), the frames after get the same stop,
# and dvs servo exits 3 so that a supervising script knows; without --durable it exits 0.
awk 'NR > 1 && NR <= 6 { printf "{\"t\":%.1f,%s\n", (NR - 1) * 0.1, substr($0, 2) }' train.jsonl >lost_frames.jsonl
q=$(sed -n 7p train.jsonl | python3 -c 'import json, sys; print(json.dumps(json.loads(sys.stdin.read())["q"]))')
for k in $(seq 6 30); do echo "{\"t\":$k.0,\"q\":$q,\"obs\":[]}" >>lost_frames.jsonl; done
run lost bash -c "'$DVS' servo --durable --model truth.json --target target.json --timeout 0 <lost_frames.jsonl >lost_out.jsonl"
python3 - lost_out.jsonl <<'PY' && [ "$rc" -eq 3 ] && grep -q "stopped the robot for good (marker_lost)" lost.log && ok ||
import json, sys
lines = list(map(json.loads, open(sys.argv[1])))
cmds = [l for l in lines if l["type"] == "command"]
lost = [l for l in lines if l["type"] == "event" and l["event"] == "lost"]
reasons = [c.get("reason", "") for c in cmds]
print(f"{len(cmds)} commands; the last reasons: {reasons[-7:]}; lost events: {lost}")
# nothing was being re-learned when the marker went: the event names no module
if len(lost) != 1 or lost[0]["module"] is not None:
    sys.exit(1)
# frames 6-24 are features_lost (the robot holds), frame 25 marker_lost, and so every later one
sys.exit(0 if len(cmds) == 30 and reasons[24:] == ["marker_lost"] * 6 and "marker_lost" not in reasons[:24] else 1)
PY
  bad "lost: exit $rc (3 wanted), or the stops are wrong: $(tail -c 300 lost.log)"
run lost_plain bash -c "'$DVS' servo --model truth.json --target target.json --timeout 0 <lost_frames.jsonl >/dev/null"
[ "$rc" -eq 0 ] && ok || bad "lost without --durable: exit $rc, not 0"

# --- options that make no sense
refused save_alone "--save-model needs --durable" "$DVS" servo --model truth.json --target target.json --save-model x.json
refused new_alone "--new-camera needs --durable" "$DVS" servo --model truth.json --target target.json --new-camera c:640x480
refused inline_alone "--fit-inline needs --durable" "$DVS" servo --model truth.json --target target.json --fit-inline
refused background_alone "--fit-background needs --durable" "$DVS" servo --model truth.json --target target.json \
  --fit-background
refused inline_and_background "excludes" "$DVS" servo --durable --model truth.json --target target.json --fit-inline \
  --fit-background
refused bad_spec "--new-camera 'cam2': expected NAME:WIDTHxHEIGHT" "$DVS" servo --durable --model truth.json \
  --target target.json --new-camera cam2
refused bad_size "--new-camera 'cam2:640x0': expected" "$DVS" servo --durable --model truth.json --target target.json \
  --new-camera cam2:640x0
refused same_name "the model already has a camera 'cam0'" "$DVS" servo --durable --model truth.json --target target.json \
  --new-camera cam0:640x480
refused no_watch "drop --no-change-detector" "$DVS" servo --durable --no-change-detector --model truth.json --target target.json
refused save_over_model "--save-model" "$DVS" servo --durable --model truth.json --target target.json --save-model truth.json
refused newids_alone "--new-ids needs --durable" "$DVS" servo --model truth.json --target target.json --ids 0,1,2 --new-ids 3
refused newids_noids "--new-ids needs --ids" "$DVS" servo --durable --model truth.json --target target.json --new-ids 3
refused newids_count "--ids gives 2 tags, 8 corners, the model has 12 features" "$DVS" servo --durable --model truth.json \
  --target target.json --ids 0,1 --new-ids 3
refused newids_many "--new-ids: 3 tags need 12 new features, --new-features is 8" "$DVS" servo --durable \
  --model truth.json --target target.json --ids 0,1,2 --new-ids 3,4,5 --new-features 8
# with --map (any corner layout), the tags on the marker now keep the model's features and a new
# tag's corners get the ones after them (the model has 12: 12..19 with --new-features 8)
refused map_old_past "--map: '0:1=12': tag 0 is on the marker now, and the model has 12 features" "$DVS" servo \
  --durable --model truth.json --target target.json --ids 0,1,2 --new-ids 3 --map 0:0=0,0:1=12,3:0=13 --new-features 8
refused map_new_inside "--map: '3:0=5': a new tag's corners are the features after the model's, 12..19 \(--new-features 8\)" \
  "$DVS" servo --durable --model truth.json --target target.json --ids 0,1,2 --new-ids 3 --map 0:0=0,3:0=5 --new-features 8
refused map_new_past "--map: '3:2=20': a new tag's corners are the features after the model's, 12..19" "$DVS" servo \
  --durable --model truth.json --target target.json --ids 0,1,2 --new-ids 3 --map 0:0=0,3:0=19,3:2=20 --new-features 8
refused map_unknown_id "tag id 7 is not among --ids" "$DVS" servo --durable --model truth.json --target target.json \
  --ids 0,1,2 --new-ids 3 --map 0:0=0,7:0=12
finish
