#!/usr/bin/env bash
# A robot from its URDF (issue 11): scenarios/urdf_arm.yaml mounts the marker on tool0 of
# scenarios/robots/arm6.urdf. Collected detections match the true model taken from the file;
# a model learned from them reaches the noise floor; a URDF that is malformed, that MuJoCo
# rejects, or that has no usable chain is refused naming the scenario key, and nothing is
# written. Skips (77) without the MuJoCo plugin.
# usage: urdf_robot.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"
needs python3
failed=0
bad() {
  failed=$((failed + 1))
  echo "FAIL: $*"
}
"$DVS" collect "$SRC/scenarios/urdf_arm.yaml" --samples 40 --seed 4 --out train.jsonl --truth-out truth.json >c.log 2>&1
rc=$?
if grep -q "built without the MuJoCo plugin" c.log; then
  echo "SKIP: no MuJoCo plugin"; exit 77
fi
[ $rc -eq 0 ] || { echo "FAIL: collect exit $rc: $(cat c.log)"; exit 1; }
"$DVS" collect "$SRC/scenarios/urdf_arm.yaml" --samples 30 --seed 5 --out test.jsonl -q >c2.log 2>&1 || bad "collect test: $(cat c2.log)"
"$DVS" eval --model truth.json --data test.jsonl --json >floor.json 2>e.log || bad "eval truth: $(cat e.log)"
"$DVS" learn --data train.jsonl --out model.json >l.log 2>&1 || bad "learn failed: $(cat l.log)"
"$DVS" eval --model model.json --data test.jsonl --json >learned.json 2>e2.log || bad "eval learned: $(cat e2.log)"
python3 - floor.json learned.json <<'PY' || bad "URDF world: detections or learning"
import json, sys
f = json.load(open(sys.argv[1]))["overall"]
l = json.load(open(sys.argv[2]))["overall"]
print("URDF arm: true model %.3f px mean (%.3f median, %d corners); learned from 40 samples %.3f px (%.3fx)"
      % (f["mean"], f["median"], f["count"], l["mean"], l["mean"] / f["mean"]))
sys.exit(0 if f["mean"] < 0.35 and f["median"] < 0.25 and l["mean"] <= 1.10 * f["mean"] else 1)
PY

# bad URDFs: the scenario key, the URDF's own line where there is one, and no output
mkdir -p sc/robots
cp "$SRC/scenarios/robots/"*.yaml sc/robots/
refuse() {  # refuse NAME PATTERN: the scenario sc/NAME.yaml must be refused with PATTERN
  rm -f out.jsonl
  "$DVS" collect "sc/$1.yaml" --samples 2 --out out.jsonl >"$1.log" 2>&1
  local rc=$?
  [ $rc -eq 2 ] || bad "$1: exit $rc (expected 2): $(cat "$1.log")"
  grep -q -- "$2" "$1.log" || bad "$1: message: $(cat "$1.log")"
  [ ! -e out.jsonl ] || bad "$1: output written"
}
scenario() {  # scenario NAME URDF [FLANGE]
  sed "s|robots/arm6.urdf|robots/$2|; s|flange: tool0|flange: ${3:-tool0}|" "$SRC/scenarios/urdf_arm.yaml" >"sc/$1.yaml"
}
sed 's|</robot>||' "$SRC/scenarios/robots/arm6.urdf" >sc/robots/unclosed.urdf
scenario unclosed unclosed.urdf
refuse unclosed "sc/unclosed.yaml:10: world.robot.urdf: sc/robots/unclosed.urdf:[0-9]*: malformed XML: <robot> (line 5) is never closed"
sed 's|<link name="wrist_1_link">|&<collision><geometry><mesh filename="missing_wrist.stl"/></geometry></collision>|' \
  "$SRC/scenarios/robots/arm6.urdf" >sc/robots/mesh.urdf
scenario mesh mesh.urdf
refuse mesh "sc/mesh.yaml:10: world.robot.urdf: MuJoCo rejects sc/robots/mesh.urdf: .*missing_wrist.stl"
sed 's|name="elbow" type="revolute"|name="elbow" type="prismatic"|' "$SRC/scenarios/robots/arm6.urdf" >sc/robots/slide.urdf
scenario slide slide.urdf
refuse slide "sc/slide.yaml:10: world.robot.urdf: sc/robots/slide.urdf:28: joint 'elbow' is of type 'prismatic'"
cp "$SRC/scenarios/robots/arm6.urdf" sc/robots/arm6.urdf
scenario noflange arm6.urdf hand
refuse noflange "sc/noflange.yaml:10: world.robot.urdf: sc/robots/arm6.urdf: no link named 'hand' for the flange"
scenario nofile nowhere.urdf
refuse nofile "sc/nofile.yaml:10: world.robot.urdf: sc/robots/nowhere.urdf: cannot open the URDF"
sed 's|home_deg: \[0, -85|home_deg: [0, -400|' "$SRC/scenarios/urdf_arm.yaml" >sc/home.yaml
refuse home "sc/home.yaml:10: 'world.robot.home_deg\[1\]' is outside the URDF's limits of joint 'shoulder_lift'"
sed 's|flange: tool0|flange: tool0, tool: x|' "$SRC/scenarios/urdf_arm.yaml" >sc/typo.yaml
refuse typo "sc/typo.yaml:10: unknown key 'tool' in 'world.robot'"

[ $failed -eq 0 ] && echo "urdf_robot: all checks passed"
exit $((failed > 0))
