#!/usr/bin/env bash
# dvs detect (issue 11) on what `dvs collect --images` writes: plain images per camera, their
# time stamps and the joint log become the same dataset collect wrote; nearest-stamp matching
# within a tolerance skips what has no joint state; overlays and a summary; bad images and
# joint logs are named by file and line and leave no output. Skips (77) without MuJoCo.
# usage: detect_collected.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"
needs python3
failed=0
bad() {
  failed=$((failed + 1))
  echo "FAIL: $*"
}
"$DVS" detect --help >/dev/null 2>&1 || { echo "dvs has no detect command"; exit 1; }
"$DVS" collect "$SRC/scenarios/ur5.yaml" --samples 6 --seed 5 --out d.jsonl --images img >c.log 2>&1
rc=$?
if grep -q "built without the MuJoCo plugin" c.log; then
  echo "SKIP: no MuJoCo plugin"; exit 77
fi
[ $rc -eq 0 ] || { echo "FAIL: collect exit $rc: $(cat c.log)"; exit 1; }
for f in img/joints.csv img/left/stamps.csv img/right/stamps.csv img/left/sample_0000.png img/right/sample_0005.png; do
  [ -f "$f" ] || bad "collect --images did not write $f"
done

# same(A, B, [SKIP]): datasets A and B agree (header; joints to 1e-9 rad; every detection to
# 1e-6 px); SKIP = index of A's sample that B lacks
same() {
  python3 - "$@" <<'PY'
import json, sys
a = [json.loads(l) for l in open(sys.argv[1])]
b = [json.loads(l) for l in open(sys.argv[2])]
skip = int(sys.argv[3]) if len(sys.argv) > 3 else -1
ha, hb = a[0], b[0]
for k in ("format", "dof", "features", "cameras"):
    if ha[k] != hb[k]:
        sys.exit("header %s: %s vs %s" % (k, ha[k], hb[k]))
sa = [s for i, s in enumerate(a[1:]) if i != skip]
sb = b[1:]
if len(sa) != len(sb):
    sys.exit("%d samples expected, got %d" % (len(sa), len(sb)))
n = 0
for i, (x, y) in enumerate(zip(sa, sb)):
    if max(abs(p - q) for p, q in zip(x["q"], y["q"])) > 1e-9:
        sys.exit("sample %d: joints differ" % i)
    ox = {(o[0], o[1]): o[2:] for o in x["obs"]}
    oy = {(o[0], o[1]): o[2:] for o in y["obs"]}
    if ox.keys() != oy.keys():
        sys.exit("sample %d: detected features differ: %s vs %s" % (i, sorted(ox), sorted(oy)))
    for k in ox:
        if max(abs(ox[k][0] - oy[k][0]), abs(ox[k][1] - oy[k][1])) > 1e-6:
            sys.exit("sample %d feature %s: %s vs %s" % (i, k, ox[k], oy[k]))
        n += 1
print("%d samples, %d detections agree" % (len(sa), n))
PY
}

# 1. the recording collect wrote -> the dataset collect wrote
"$DVS" detect --camera left=img/left --camera right=img/right --joints img/joints.csv --ids 0,1,2 \
  --out det.jsonl --overlay ov --summary sum.json >det.log 2>&1 || bad "detect failed: $(cat det.log)"
same d.jsonl det.jsonl || bad "detected dataset differs from the collected one"
grep -q "camera 'left' (img/left, 640x480): 6 images, 6 matched" det.log || bad "summary: $(cat det.log)"
[ "$(ls ov/left/*.png ov/right/*.png 2>/dev/null | wc -l)" -eq 12 ] || bad "expected 12 overlays: $(ls -R ov)"
python3 - sum.json <<'PY' || bad "summary.json: $(cat sum.json)"
import json, sys
s = json.load(open(sys.argv[1]))
ok = s["samples"] == 6 and [c["matched"] for c in s["cameras"]] == [6, 6] and s["images_without_joint_state"] == 0
sys.exit(0 if ok else 1)
PY
# an overlay folder given with a trailing slash, written twice: replaced whole
for k in 1 2; do
  "$DVS" detect -c img/left/ -j img/joints.csv --ids 0,1,2 --out slash.jsonl --overlay ovs/ -q >slash.log 2>&1 ||
    bad "overlay ovs/ (run $k): $(cat slash.log)"
done
[ "$(ls ovs/left/*.png 2>/dev/null | wc -l)" -eq 6 ] && [ -z "$(ls -d ovs.* ovs/.* 2>/dev/null | grep -v '/\.\.*$')" ] ||
  bad "overlay folder ovs/: $(ls -aR ovs* | head)"
# JSON Lines joint log, camera named by its folder: the same dataset
python3 - img/joints.csv >joints.jsonl <<'PY'
import json, sys
rows = [l.strip().split(",") for l in open(sys.argv[1])][1:]
for r in rows:
    print(json.dumps({"t": float(r[0]), "q": [float(x) for x in r[1:]]}))
PY
"$DVS" detect -c img/left -c img/right -j joints.jsonl --ids 0,1,2 --out det2.jsonl -q >det2.log 2>&1 || bad "detect (JSON Lines) failed: $(cat det2.log)"
cmp -s det.jsonl det2.jsonl || bad "JSON Lines joint log gives a different dataset"

# --map: only tag id 1's corners, as features 0-3 (a subset, renumbered)
"$DVS" detect -c img/left -c img/right -j img/joints.csv --ids 0,1,2 --map 1:0=0,1:1=1,1:2=2,1:3=3 \
  --out map.jsonl -q >map.log 2>&1 || bad "detect --map failed: $(cat map.log)"
python3 - d.jsonl map.jsonl <<'PY' || bad "--map: wrong features"
import json, sys
a = [json.loads(l) for l in open(sys.argv[1])]
b = [json.loads(l) for l in open(sys.argv[2])]
if b[0]["features"] != 4:
    sys.exit("features: %s" % b[0]["features"])
want = [sorted([o[0], o[1] - 4, o[2], o[3]] for o in s["obs"] if 4 <= o[1] < 8) for s in a[1:]]
want = [w for w in want if w]
got = [sorted(s["obs"]) for s in b[1:]]
if len(want) != len(got) or any(len(w) != len(g) for w, g in zip(want, got)) or \
        any(abs(x[k] - y[k]) > 1e-6 for w, g in zip(want, got) for x, y in zip(w, g) for k in range(4)):
    sys.exit("tag 1's corners differ")
print("--map: %d samples with tag 1's corners" % len(got))
PY
"$DVS" detect -c img/left -j img/joints.csv --ids 0,1,2 --map 1:0=0,1:0=1 --out bad.jsonl >map2.log 2>&1 &&
  bad "a corner mapped twice was accepted"
grep -q -- "--map: '1:0=1': that corner is mapped twice" map2.log || bad "map message: $(cat map2.log)"

# 2. real-rig timing: joint states at 10 Hz, images 3 ms off them, one joint state missing
mkdir -p rig && cp -r img/left img/right rig/
python3 - img/joints.csv rig <<'PY'
import sys
rows = [l.strip().split(",") for l in open(sys.argv[1])]
with open(sys.argv[2] + "/joints.csv", "w") as f:
    f.write(",".join(rows[0]) + "\n")
    for k, r in enumerate(rows[1:]):
        if k != 3:
            f.write(",".join(["%.3f" % (0.1 * k)] + r[1:]) + "\n")
for cam, off in (("left", 0.003), ("right", -0.003)):
    with open("%s/%s/stamps.csv" % (sys.argv[2], cam), "w") as f:
        for k in range(6):
            f.write("sample_%04d.png,%.3f\n" % (k, 0.1 * k + off))
PY
"$DVS" detect -c rig/left -c rig/right -j rig/joints.csv --ids 0,1,2 --tolerance 0.005 --out rig.jsonl \
  --summary rig.json >rig.log 2>&1 || bad "detect (rig timing) failed: $(cat rig.log)"
same d.jsonl rig.jsonl 3 || bad "rig timing: wrong samples"
grep -q "skipped 1: no joint state within the tolerance" rig.log || bad "skipped frame not reported: $(cat rig.log)"
python3 -c "import json,sys; s=json.load(open('rig.json')); sys.exit(0 if s['images_without_joint_state']==2 and s['samples']==5 else 1)" ||
  bad "rig summary: $(cat rig.json)"
"$DVS" detect -c rig/left -c rig/right -j rig/joints.csv --ids 0,1,2 --tolerance 0.002 --out none.jsonl >none.log 2>&1 &&
  bad "nothing within the tolerance, yet success"
[ ! -e none.jsonl ] || bad "output written when nothing matched"

# 3. JPEG images (when ffmpeg can write them): corners within a pixel of the PNG's
if command -v ffmpeg >/dev/null; then
  mkdir -p jpg/left
  for f in img/left/sample_000*.png; do
    b=$(basename "$f" .png)
    ffmpeg -loglevel error -y -i "$f" -q:v 2 "jpg/left/$b.jpg" || bad "ffmpeg"
  done
  sed 's/\.png/.jpg/' img/left/stamps.csv >jpg/left/stamps.csv
  "$DVS" detect -c jpg/left -j img/joints.csv --ids 0,1,2 --out jpg.jsonl -q >jpg.log 2>&1 || bad "detect (JPEG) failed: $(cat jpg.log)"
  python3 - d.jsonl jpg.jsonl <<'PY' || bad "JPEG detections"
import json, sys
a = [json.loads(l) for l in open(sys.argv[1])][1:]
b = [json.loads(l) for l in open(sys.argv[2])][1:]
d = []
for x, y in zip(a, b):
    ox = {o[1]: o[2:] for o in x["obs"] if o[0] == 0}
    for o in y["obs"]:
        if o[1] in ox:
            d.append(((o[2] - ox[o[1]][0]) ** 2 + (o[3] - ox[o[1]][1]) ** 2) ** 0.5)
print("JPEG vs PNG: %d corners, max %.3f px" % (len(d), max(d)))
sys.exit(0 if len(d) >= 20 and max(d) < 1.0 else 1)
PY
fi

# 4. bad input: named by file and line (or frame), nothing written
fails() {  # fails NAME PATTERN ARGS...: detect must fail, say PATTERN, write no dataset or overlay
  local name=$1 pat=$2
  shift 2
  rm -rf out.jsonl ovb ovb.*
  "$DVS" detect "$@" --ids 0,1,2 --out out.jsonl --overlay ovb >"$name.log" 2>&1
  local rc=$?
  [ $rc -eq 2 ] || bad "$name: exit $rc (expected 2): $(cat "$name.log")"
  grep -q -- "$pat" "$name.log" || bad "$name: message: $(cat "$name.log")"
  [ ! -e out.jsonl ] && [ -z "$(ls -d ovb* 2>/dev/null)" ] || bad "$name: partial output left: $(ls -d out.jsonl ovb* 2>/dev/null)"
}
mkdir -p broken && cp -r img/left broken/ && cp img/joints.csv broken/
echo "not a png" >broken/left/sample_0004.png
fails unreadable "broken/left/sample_0004.png: cannot read this image" -c broken/left -j img/joints.csv
awk -F, -v OFS=, 'NR==4{$3=""}1' img/joints.csv >gap.csv
fails gap "gap.csv:4: column 3 (q1) is empty: a gap in the log" -c img/left -j gap.csv
awk 'NR==3{l=$0; next} NR==4{print; print l; next}1' img/joints.csv >order.csv
fails order "order.csv:4: time stamp .* is not after the previous one" -c img/left -j order.csv
awk -F, -v OFS=, 'NR==5{NF=NF-1}1' img/joints.csv >count.csv
fails count "count.csv:5: 5 joint angles, expected 6 (as on line 2)" -c img/left -j count.csv
fails hole "rig/joints.csv:5: a gap of 0.2 s after line 4" -c rig/left -j rig/joints.csv --max-gap 0.15
fails family "unknown tag family 'tag99h9'" -c img/left -j img/joints.csv --family tag99h9
fails nostamp "no time stamp for this image" -c ov/left -j img/joints.csv

[ $failed -eq 0 ] && echo "detect_collected: all checks passed"
exit $((failed > 0))
