#!/usr/bin/env bash
# Counts and indices (issue 12, classes 2 and 3): every count and index is an exact integer in
# its declared range, refused within seconds and a bounded amount of memory (4 GB of address
# space here) with a message naming the file, line and key or the argument; nothing is
# truncated to 32 bits, nothing wraps, no given option silently falls back to a default.
# usage: bad_counts.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/expect.bash"
source "$(dirname "$0")/lib/setup.bash" "$@"

"$DVS" synth --out d.jsonl --truth-out truth.json --samples 20 --seed 3 --quiet || { echo "dvs synth failed"; exit 1; }
header=$(head -1 d.jsonl)
body() { tail -n +2 d.jsonl; }
# with_header NAME SED: the dataset with its header edited
with_header() { { printf '%s\n' "$header" | sed "$2"; body; } >"$1"; }

# ---- dataset headers: bounded before anything is allocated
with_header features.jsonl 's/"features":12/"features":100000000/'
refused learn_features 'features.jsonl:1: "features": 100000000 out of range \(1\.\.1024\)' \
  "$DVS" learn --data features.jsonl --out m.json --quiet
with_header dof.jsonl 's/"dof":6/"dof":4294967302/'
refused learn_dof 'dof.jsonl:1: "dof": 4294967302 out of range' "$DVS" learn --data dof.jsonl --out m.json --quiet
cams=$(for c in $(seq 0 1999); do printf '{"name":"c%d","width":640,"height":480},' "$c"; done)
with_header cameras.jsonl "s/\"cameras\":\[.*\]/\"cameras\":[${cams%,}]/"
refused learn_cameras 'cameras.jsonl:1: .*2000 cameras, at most 16' "$DVS" learn --data cameras.jsonl --out m.json --quiet
refused eval_cameras 'cameras.jsonl:1: .*2000 cameras' "$DVS" eval --model truth.json --data cameras.jsonl

# ---- indices: exact, whatever their size (no 4294967296 read as camera 0, no 2^64-1 as -1)
n=$(($(wc -l <d.jsonl) + 1))
{ cat d.jsonl; echo '{"q":[0,0,0,0,0,0],"obs":[[4294967296,0,100,100]]}'; } >camidx.jsonl
refused learn_camidx "camidx.jsonl:$n: .*camera index 4294967296 out of range \(0\.\.1\)" "$DVS" learn --data camidx.jsonl --out m.json --quiet
{ cat d.jsonl; echo '{"q":[0,0,0,0,0,0],"obs":[[0,18446744073709551615,100,100]]}'; } >featidx.jsonl
refused eval_featidx "featidx.jsonl:$n: .*feature index 18446744073709551615 out of range" "$DVS" eval --model truth.json --data featidx.jsonl
{ cat d.jsonl; echo '{"q":[0,0,0,0,0,1.2e29],"obs":[]}'; } >joint.jsonl
refused learn_joint "joint.jsonl:$n: .*q\[5\].*not a joint angle" "$DVS" learn --data joint.jsonl --out m.json --quiet
ls m.json* >/dev/null 2>&1 && bad "a refused learn wrote $(ls m.json*)" || ok

# ---- seeds: exact unsigned integers in range
refused learn_seed_neg "--seed.*'-1' is not an unsigned" "$DVS" learn --data d.jsonl --out m.json --seed -1 --quiet
refused learn_seed_big "--seed.*out of range" "$DVS" learn --data d.jsonl --out m.json --seed 18446744073709551616 --quiet
refused synth_seed "--seed.*'1.5' is not an unsigned" "$DVS" synth --out s.jsonl --seed 1.5 --quiet
refused collect_seed_big "--seed.*'4294967296' is out of range \(0\.\.4294967295\)" \
  "$DVS" collect "$SRC/scenarios/ur5.yaml" --out c.jsonl --seed 4294967296 --quiet
# seeds 2^32 and 0 are different seeds for synth
"$DVS" synth --out s0.jsonl --samples 3 --seed 0 --quiet && "$DVS" synth --out s32.jsonl --samples 3 --seed 4294967296 --quiet
cmp -s s0.jsonl s32.jsonl && bad "synth --seed 4294967296 gives the data of --seed 0" || ok

# ---- collect: a given option is used or refused, never replaced by the scenario's
for v in 0 -1; do
  refused "collect_samples_$v" "--samples.*$v" "$DVS" collect "$SRC/scenarios/ur5.yaml" --out c.jsonl --samples "$v" --quiet
done
refused collect_seed_neg "--seed.*'-1' is not an unsigned" "$DVS" collect "$SRC/scenarios/ur5.yaml" --out c.jsonl --seed -1 --quiet
for v in -1 nan inf; do
  refused "collect_babble_$v" "--babble.*$v" "$DVS" collect "$SRC/scenarios/ur5.yaml" --out c.jsonl --babble "$v" --quiet
done
refused synth_test_samples "--test-samples.*2000000000" "$DVS" synth --out s.jsonl --test-out t.jsonl --test-samples 2000000000 --quiet
refused synth_noise_nan "--noise.*nan.*not a finite" "$DVS" synth --out s.jsonl --noise nan --quiet
refused learn_huber_nan "--huber.*not a finite" "$DVS" learn --data d.jsonl --out m.json --huber nan --quiet
ls c.jsonl* s.jsonl* t.jsonl* >/dev/null 2>&1 && bad "a refused command wrote $(ls c.jsonl* s.jsonl* t.jsonl*)" || ok

# ---- YAML counts: bounded before anything is allocated
base() { sed -e 's/samples: 50/samples: 20/' "$SRC/scenarios/quickstart.yaml"; }
base | sed 's/  trials: 10/  trials: 2147483647/' >trials.yaml
line=$(grep -n "trials:" trials.yaml | cut -d: -f1)
refused run_trials "trials.yaml:$line: 'servo.trials' must be an integer in \[1, 10000\], got 2147483647" \
  "$DVS" run trials.yaml --out out_trials --world model --quiet
# two controllers that need no plugin (a dvs without ViSP refuses learned-jacobian first)
base | sed 's/  max_steps: 150/  max_steps: 10000/; s/  trials: 10/  trials: 10000/' |
  sed 's/controllers: \[.*\]/controllers: [learned-inference, broyden]/' >steps.yaml
refused run_steps "steps.yaml:.*trials x max_steps x controllers = 200000000 recorded steps" \
  "$DVS" run steps.yaml --out out_steps --world model --quiet
base | sed 's/samples: 20/samples: 99999999999/' >samples.yaml
refused run_samples "samples.yaml:[0-9]+: 'collect.samples' must be an integer in \[1, 100000\]" \
  "$DVS" run samples.yaml --out out_samples --world model --quiet
base | sed 's/test_samples: 20/test_samples: 1e9/' >test_samples.yaml
refused run_test_samples "test_samples.yaml:[0-9]+: .*'learn.test_samples', got '1e9'" \
  "$DVS" run test_samples.yaml --out out_test_samples --world model --quiet
ls -d out_* >/dev/null 2>&1 && bad "a refused run wrote $(ls -d out_*)" || ok

finish
