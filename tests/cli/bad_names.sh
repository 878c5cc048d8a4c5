#!/usr/bin/env bash
# Names, messages and refusals (issue 12, classes 5, 7 and 8): camera, robot and variant names
# that would go into MuJoCo's XML or a file name are refused by the scenario reader, naming the
# key and line; each message names the file, line, key or argument at fault; duplicate YAML
# keys, duplicate camera names and impossible settings are refused before the work starts.
# usage: bad_names.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/expect.bash"
source "$(dirname "$0")/lib/setup.bash" "$@"

# (controllers that need no plugin: the sanitizer build, scripts/sanitize.sh, has none)
base() { sed -e 's/samples: 50/samples: 20/' -e 's/controllers: \[.*\]/controllers: [learned-inference, broyden]/' "$SRC/scenarios/quickstart.yaml"; }
line_of() { grep -n -- "$1" "$2" | head -1 | cut -d: -f1; }
# run_refused NAME PATTERN: dvs run NAME.yaml (model world) is refused and writes nothing
run_refused() {
  refused "$1" "$2" "$DVS" run "$1.yaml" --out "out_$1" --world model --quiet
  [ -e "out_$1" ] && bad "$1: wrote out_$1" || ok
}

# ---- names that would be markup or paths
base | sed 's/{name: left,/{name: "x\\"\/><include file=\\"\/etc\/hostname\\"\/><camera name=\\"y",/' >xml.yaml
run_refused xml "xml.yaml:$(line_of 'name: "x' xml.yaml): 'world.cameras\[0\].name': name 'x\"/><include.* is not allowed"
base | sed "s/{name: right,/{name: \"it's\",/" >quote.yaml
run_refused quote "quote.yaml:$(line_of "it's" quote.yaml): 'world.cameras\[1\].name'"
{ base; printf 'variants:\n  - name: a/b\n'; } >variant.yaml
run_refused variant "variant.yaml:$(line_of 'name: a/b' variant.yaml): 'variants\[0\].name': name 'a/b' is not allowed"
mkdir -p lab/robots  # a scenario folder of its own: lab/robots/evil.yaml
sed 's/^name: .*/name: "ur5<x>"/' "$SRC/scenarios/robots/ur5.yaml" >lab/robots/evil.yaml
base | sed 's/robot: ur5/robot: evil/' >lab/robot_name.yaml
refused robot_name "lab/robots/evil.yaml:[0-9]+: 'name': name 'ur5<x>' is not allowed" \
  "$DVS" run lab/robot_name.yaml --out out_robot_name --world model --quiet

# ---- messages that name what is wrong
"$DVS" synth --out d.jsonl --truth-out truth.json --samples 12 --seed 3 --quiet || { echo "dvs synth failed"; exit 1; }
refused refit_camera "--camera 99999999999999999999: the model truth.json has no camera" \
  "$DVS" refit --model truth.json --data d.jsonl --camera 99999999999999999999 --out r.json --quiet
mkdir -p folder
refused collect_folder "folder: is a folder, not a YAML file" "$DVS" collect folder --out c.jsonl --quiet
refused run_folder "folder: is a folder, not a YAML file" "$DVS" run folder --out out_folder --world model --quiet
base | sed 's/robot: ur5/robot: robots\/x.yaml/' >robot_path.yaml
refused robot_path "robot_path.yaml:[0-9]+: unknown robot 'robots/x.yaml' .*looked for $SRC/scenarios/robots/x.yaml;" \
  "$DVS" run robot_path.yaml --out out_robot_path --world model --quiet
grep -q "robots/robots\|yaml.yaml" robot_path.log && bad "robot_path: names a path never looked at: $(cat robot_path.log)" || ok
base | sed 's/focal_pct: 1,/focal_pct: 100,/' >focal.yaml
run_refused focal "focal.yaml:$(line_of focal_pct focal.yaml): 'servo.calibration.focal_pct' must be in \[0, 50\)"
# a model whose second camera lacks cx: the message names the camera
awk '/"cx"/ && ++n == 2 { next } { print }' truth.json >nocx.json
refused model_cx 'nocx.json: missing key "cameras\[1\].cx"' "$DVS" eval --model nocx.json --data d.jsonl
refused unknown_command "unknown command 'frobnicate' \(commands: .*learn" "$DVS" frobnicate --out x

# ---- refused when it should be
{ base; echo "seed: 8"; } >dupkey.yaml
run_refused dupkey "dupkey.yaml:$(line_of '^seed: 8' dupkey.yaml): duplicate key 'seed' \(first given on line $(line_of '^seed: 7' dupkey.yaml)\)"
base | sed 's/gain: 3.0/gain: 3.0\n  gain: 30/' >dupkey2.yaml
run_refused dupkey2 "dupkey2.yaml:$(line_of 'gain: 30' dupkey2.yaml): duplicate key 'gain'"
base | sed 's/min_visible: 8/min_visible: 1000/' >min_visible.yaml
run_refused min_visible "min_visible.yaml: 'servo.targets.min_visible' is 1000, more than the 12 features of the marker"
base | sed 's/min_visible: 8/min_visible: 13/' >min_visible13.yaml
run_refused min_visible13 "min_visible13.yaml: 'servo.targets.min_visible' is 13, more than the 12 features of the marker"
{ base; printf 'variants:\n  - name: a\n  - name: b\n    servo: {targets: {min_visible: 20}}\n'; } >min_visible_variant.yaml
run_refused min_visible_variant "'variants\[1\].servo.targets.min_visible' is 20, more than the 12 features"
base | sed 's/{name: right,/{name: left,/' >dupcam.yaml
run_refused dupcam "dupcam.yaml:[0-9]+: 'world.cameras\[1\]': camera name 'left' is used twice"
head -1 d.jsonl | sed 's/"name":"cam1"/"name":"cam0"/' >dupcam.jsonl
tail -n +2 d.jsonl >>dupcam.jsonl
grep -q '"cam0".*"cam0"' dupcam.jsonl && ok || bad "dupcam.jsonl: the header was not edited: $(head -1 dupcam.jsonl)"
refused dataset_dupcam 'dupcam.jsonl:1: "cameras\[1\].name": camera name "cam0" is used twice' \
  "$DVS" learn --data dupcam.jsonl --out m.json --quiet

finish
