#!/usr/bin/env bash
# The quick variant of the paper's evaluation (scenarios/paper_quick.yaml: simulated UR5, one
# seed, 50 training and 100 held-out samples): table2.csv has the issue's columns and every
# method; DVS is within 1.1x the noise floor; the ablations and the networks are measured and
# finite; and the three DVS variants beat every network (measured: by 50x or more). The whole
# measured ordering is printed, not asserted. Fig. 3a-c runs from a small adaptation file (one
# seed, 0, 2 and 10 new samples): fig3abc.csv has adaptation.csv's columns and a row per change
# and sample count, and 10 new samples bring every change within 1.5x the floor (the shipped
# 5-seed curves: 1.03-1.20x). Skips without the MuJoCo or torch plugin.
# usage: paper_quick.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"
needs jq python3
cp -r "$SRC/scenarios/robots" "$SRC/scenarios/ur5.yaml" .
{ cat "$SRC/scenarios/paper_quick.yaml"; echo "  adaptation: adaptation_small.yaml"; } > paper_quick.yaml
cat > adaptation_small.yaml <<'YAML'
seed: 1
adaptation:
  robots: [ur5]
  new_samples: [0, 2, 10]
  seeds: 1
  train_samples: 50
  test_samples: 50
YAML
timeout 600 "$DVS" run paper_quick.yaml --out out --world mujoco >run.log 2>&1
rc=$?
if [ "$rc" -ne 0 ]; then
  grep -q "built without\|not built\|MuJoCo plugin" run.log && { echo "SKIP: $(tail -1 run.log)"; exit 77; }
  cat run.log; echo "0 passed, 1 failed"; exit 1
fi
grep -q "built without the torch plugin" run.log && { echo "SKIP: no torch plugin"; exit 77; }
python3 - out run.log <<'PY'
import csv, json, math, os, sys
out = sys.argv[1]
fails = []
# the files it says it wrote are the files in the folder
said = [l for l in open(sys.argv[2]) if l.startswith("dvs run: wrote in ")]
named = [n.rstrip("/") for n in said[-1].split(":", 2)[2].rsplit(" (", 1)[0].split()] if said else []
if sorted(named) != sorted(os.listdir(out)):
    fails.append(f"it says it wrote {sorted(named)}, the folder has {sorted(os.listdir(out))}")
rows = list(csv.DictReader(open(f"{out}/table2.csv")))
head = open(f"{out}/table2.csv").readline().strip()
if head != "environment,samples,method,seed,test_mean_px,floor_px":
    fails.append(f"table2.csv header is {head!r}")
methods = ["nn1", "nn2", "nn3", "nn4", "dvs-nofull", "dvs-onlyfull", "dvs"]
got = {r["method"]: r for r in rows}
for m in methods:
    if m not in got:
        fails.append(f"no row for {m}")
err = {}
for m, r in got.items():
    try:
        e, f = float(r["test_mean_px"]), float(r["floor_px"])
    except ValueError:
        fails.append(f"{m}: not measured: {r}")
        continue
    if not (math.isfinite(e) and math.isfinite(f) and e > 0 and f > 0):
        fails.append(f"{m}: not finite: {r}")
    err[m] = e
    floor = f
if "dvs" in err and not err["dvs"] <= 1.10 * floor:
    fails.append(f"dvs {err['dvs']:.3f} px is more than 1.1x the floor {floor:.3f} px")
nets = [err[m] for m in methods[:4] if m in err]
for m in methods[4:]:
    if m in err and nets and not err[m] < min(nets):
        fails.append(f"{m} {err[m]:.3f} px does not beat every network (best {min(nets):.3f} px)")
j = json.load(open(f"{out}/table2.json"))
order = j.get("ordering", {}).get("ur5/50", "")
if len(order.split(" < ")) != 7:
    fails.append(f"ordering not reported: {order!r}")
html = open(f"{out}/report.html").read()
if "Table II" not in html or "paper" not in html:
    fails.append("report.html lacks Table II or the paper's numbers")
# Fig. 3a-c
head = open(f"{out}/fig3abc.csv").readline().strip()
if head != "robot,change,seed,new_samples,test_mean_px,floor_px":
    fails.append(f"fig3abc.csv header is {head!r}")
adapt = list(csv.DictReader(open(f"{out}/fig3abc.csv")))
kinds = {"camera_moved", "camera_added", "camera_refocused", "marker_swapped", "kinematics_changed"}
if {r["change"] for r in adapt} != kinds or len(adapt) != 15:
    fails.append(f"fig3abc.csv: {len(adapt)} rows, changes {sorted({r['change'] for r in adapt})}")
for r in adapt:
    if r["new_samples"] == "10" and not float(r["test_mean_px"]) <= 1.5 * float(r["floor_px"]):
        fails.append(f"Fig. 3a-c: {r['change']} from 10 samples: {r['test_mean_px']} px, floor {r['floor_px']} px")
if "alt='adaptation curves'" not in html:
    fails.append("report.html lacks the adaptation curves")
print("floor %.3f px; " % floor + ", ".join(f"{m} {err[m]:.3f}" for m in methods if m in err))
print("measured ordering: " + order)
for f in fails:
    print("FAIL: " + f)
print(f"{0 if fails else 1} passed, {1 if fails else 0} failed")
sys.exit(1 if fails else 0)
PY
