#!/usr/bin/env bash
# `dvs run` of a durable task whose changes cannot all be explained, in the model world: two
# changes at once (a camera bumped and the other refocused before trial 3) and a marker put out
# of every view before trial 8 (swapped for one 5 m up: never seen again). The run completes and
# writes every file; summary.json names both changes, the first re-learned in full, the second
# never detected, with no module (null, as the durable events' module is); the trials after it
# end with a reason.
# Skips (77) when this dvs has no durable controller (built without the ViSP plugin, as
# scripts/sanitize.sh builds it).
# usage: durable_bad_cases.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"
needs jq
cp -r "$SRC/scenarios/robots" robots
fails=0
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }

{
  sed -e '/^events:/,$d' -e 's/trials: 40/trials: 12/' \
      -e 's/controllers: \[durable, learned-jacobian, calibrated-visp, broyden\]/controllers: [durable, broyden]/' \
      "$SRC/scenarios/durable.yaml"
  cat <<'EOF'
events:
  - {at: {trial: 3}, bump_camera: {camera: left, translation_mm: [15, -10, 5], rotation_deg: [1.0, -1.5, 0.5]}}
  - {at: {trial: 3}, refocus_camera: {camera: right, focal_pct: 6, principal_px: [5, -4]}}
  - {at: {trial: 8}, swap_marker: {ids: [3, 4, 5], offset: [0, 0, 5]}}
EOF
} > bad.yaml
grep -q "trials: 12" bad.yaml && grep -q "controllers: \[durable, broyden\]" bad.yaml ||
  { bad "could not shorten durable.yaml"; exit 1; }

timeout 300 "$DVS" run bad.yaml --out out --world model --quiet > run.log 2>&1
rc=$?
if [ $rc -ne 0 ] && grep -q "needs the ViSP plugin" run.log; then
  echo "no durable controller in this dvs: skipped"; exit 77
fi
[ $rc -eq 0 ] || { cat run.log; bad "dvs run exited $rc"; exit 1; }
for f in summary.json report.html; do [ -s "out/$f" ] || bad "out/$f not written"; done
J=out/summary.json
jq -r '.changes[] | "\(.kind): named after \(.detected_after_frames) frames, first \(.module_first), held \(.module); \(.outcome)"' "$J"
[ "$(jq -r '.changes | length' "$J")" = 2 ] || bad "expected 2 changes: $(jq -c '.changes' "$J")"
[ "$(jq -r '.changes[0].kind' "$J")" = "camera_moved+camera_refocused" ] || bad "first change: $(jq -c '.changes[0].kind' "$J")"
[ "$(jq -r '.changes[0].module_first' "$J")" = "full" ] || bad "two changes at once not re-learned in full"
# the marker out of view: never detected, nothing re-learned; null, not a name or ""
jq -e '.changes[1] | .module_first == null and .module == null and .detected_after_frames == null' "$J" > /dev/null ||
  bad "the lost marker's modules and frames are not null: $(jq -c '.changes[1] | {module_first, "module": .module, detected_after_frames}' "$J")"
jq -r '.changes[1].outcome' "$J" | grep -q "not detected" || bad "outcome: $(jq -r '.changes[1].outcome' "$J")"
[ "$(jq -r '.changes[1].converged_after' "$J")" = 0 ] || bad "trials converged on a marker out of view"
[ $fails -eq 0 ] && echo "PASS" || exit 1
