#!/usr/bin/env bash
# Outputs (issue 12, class 1; and synth's temporaries, class 6): an --out that is a device, a
# FIFO or a folder is refused with a reason and left as it was (/dev/null stays a device); an
# --out that is one of the inputs (under any spelling) is refused and the input is unchanged;
# two outputs on one path are refused; an interrupted synth leaves neither its output nor a
# temporary; a temporary left by a killed writer is removed by the next write.
# usage: bad_outputs.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/expect.bash"
source "$(dirname "$0")/lib/setup.bash" "$@"

"$DVS" synth --out d.jsonl --truth-out truth.json --samples 30 --seed 3 --quiet || { echo "dvs synth failed"; exit 1; }
sum_d=$(md5sum <d.jsonl)
sum_t=$(md5sum <truth.json)

# ---- devices, FIFOs, folders: refused, and still what they were
mkfifo fifo
mkdir folder
for target in /dev/null fifo folder; do
  n=$(basename "$target")
  refused "learn_$n" "$target.*(device|FIFO|folder)" "$DVS" learn --data d.jsonl --out "$target" --quiet
  refused "synth_$n" "$target.*(device|FIFO|folder)" "$DVS" synth --out "$target" --samples 5 --quiet
  refused "infer_$n" "$target.*(device|FIFO|folder)" "$DVS" infer --model truth.json --data d.jsonl --out "$target"
  refused "refit_$n" "$target.*(device|FIFO|folder)" "$DVS" refit --model truth.json --data d.jsonl --camera 0 --out "$target"
  refused "synth_truth_$n" "--truth-out $target.*(device|FIFO|folder)" "$DVS" synth --out s.jsonl --truth-out "$target" --quiet
done
[ -c /dev/null ] && ok || bad "/dev/null is no longer a character device"
[ -p fifo ] && ok || bad "fifo is no longer a FIFO"
[ -d folder ] && [ -z "$(ls -A folder)" ] && ok || bad "folder was changed: $(ls -la folder)"
ls s.jsonl* >/dev/null 2>&1 && bad "synth wrote s.jsonl although --truth-out was refused" || ok
# a folder that does not exist
refused learn_nofolder "no/such/model.json.*folder.*does not exist" "$DVS" learn --data d.jsonl --out no/such/model.json --quiet
# dvs run: --out must be a folder
: >plainfile
refused run_file "plainfile.*not a folder" "$DVS" run "$SRC/scenarios/quickstart.yaml" --out plainfile --world model --quiet

# ---- an output that is an input: refused, the input unchanged
refused learn_self "is the input" "$DVS" learn --data d.jsonl --out ./d.jsonl --quiet
ln d.jsonl hardlink.jsonl
refused learn_hardlink "is the input" "$DVS" learn --data d.jsonl --out hardlink.jsonl --quiet
refused refit_self "is the input" "$DVS" refit --model truth.json --data d.jsonl --camera 0 --out truth.json
refused infer_self "is the input" "$DVS" infer --model truth.json --data d.jsonl --out "$PWD/d.jsonl"
[ "$(md5sum <d.jsonl)" = "$sum_d" ] && ok || bad "the dataset d.jsonl was changed"
[ "$(md5sum <truth.json)" = "$sum_t" ] && ok || bad "the model truth.json was changed"
# two outputs on one path
refused synth_same "same file as --out" "$DVS" synth --out x.jsonl --test-out ./x.jsonl --quiet
ls x.jsonl* >/dev/null 2>&1 && bad "synth wrote x.jsonl with clashing outputs" || ok

# ---- a regular file is still replaced atomically, and a stale temporary of a dead writer removed
sh -c 'exit 0' &
dead=$!
wait $dead
echo partial >"m.json.tmp.$dead"
run learn_good "$DVS" learn --data d.jsonl --out m.json --quiet
[ "$rc" -eq 0 ] && ok || bad "learn_good: exit $rc: $(tail -c 300 learn_good.log)"
[ -e "m.json.tmp.$dead" ] && bad "the stale temporary m.json.tmp.$dead was not removed" || ok
run eval_good "$DVS" eval --model m.json --data d.jsonl
[ "$rc" -eq 0 ] && ok || bad "eval_good: the learned model cannot be read: $(cat eval_good.log)"

# ---- an interrupted synth: SIGTERM at some point of a large synth leaves no partial output
"$DVS" synth --out big.jsonl --samples 200000 --seed 9 --quiet 2>big.log &
pid=$!
sleep 1.5
kill -TERM "$pid" 2>/dev/null
wait "$pid"
rc=$?
if [ "$rc" -eq 0 ]; then
  # finished before the signal: the file must be complete
  run eval_big "$DVS" eval --model truth.json --data big.jsonl
  [ "$rc" -ne 0 ] && bad "synth finished but big.jsonl does not read back" || ok
elif [ "$rc" -eq $((128 + 15)) ]; then
  [ -e big.jsonl ] && bad "an interrupted synth left big.jsonl" || ok
else
  bad "synth after SIGTERM: exit $rc (expected 0 or 143): $(cat big.log)"
fi
ls big.jsonl.tmp.* >/dev/null 2>&1 && bad "an interrupted synth left $(ls big.jsonl.tmp.*)" || ok

finish
