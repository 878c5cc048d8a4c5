#!/usr/bin/env bash
# dvs infer (joints from image) on independent babbled samples with the true model: by default
# each sample starts from the dataset's mean joints, so the solution stays on the arm's branch
# near the samples; `--start previous` is for consecutive frames of one motion. An arm has
# several joint solutions for one flange pose, and a chain of starts through distant samples
# may wander to another (measured before the default was mean: 3.0 rad RMS).
# usage: infer_joints.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/expect.bash"
source "$(dirname "$0")/lib/setup.bash" "$@"
needs python3

"$DVS" synth --robot ur5 --marker-cube --seed 1 --samples 10 --out train.jsonl --test-out test.jsonl \
  --truth-out truth.json --quiet || { echo "dvs synth failed"; exit 1; }
run infer "$DVS" infer --model truth.json --data test.jsonl --out q.jsonl
[ "$rc" -eq 0 ] && ok || bad "infer: exit $rc: $(head -c 300 infer.log)"
# 0.3 px noise on about 8 corners a camera: every sample on the branch of its true joints (a
# branch switch moves them by a radian or more; measured here: 0.14 rad at most), the median
# within a few hundredths of a radian (a small marker leaves the wrist joints loose; measured
# 0.014), and the pixels fitted to the noise: 0.3 sqrt(pi/2) = 0.38 px mean over ~16 corners,
# whose mean has a standard deviation of about 0.05 px; 0.7 px is 6 of them.
python3 - q.jsonl <<'PY' && ok || bad "infer: joints or pixels off: $(tail -c 300 infer.log)"
import json, sys
v = [json.loads(l) for l in open(sys.argv[1])]
e = sorted(x["joint_error_rms_rad"] for x in v)
px = max(x["mean_px"] for x in v)
print(f"{len(v)} samples: joint RMS error median {e[len(e) // 2]:.3f}, max {e[-1]:.3f} rad; worst fit {px:.3f} px")
sys.exit(0 if len(v) == 100 and all(x["ok"] for x in v) and e[-1] < 0.3 and e[len(e) // 2] < 0.03 and px < 0.7 else 1)
PY
finish
