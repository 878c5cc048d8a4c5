#!/usr/bin/env bash
# `dvs learn --method nn2` trains one of the paper's neural baselines into a network file
# (durablevs-net/1) and `dvs eval` judges it with the model metric, detecting the format; the
# same seed gives the same file; libtorch is loaded only by the training. Skips when dvs was
# built without the torch plugin.
# usage: learn_nn.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"
needs jq
fails=0
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }
"$DVS" synth --out train.jsonl --test-out test.jsonl --truth-out truth.json --samples 40 --seed 3 >synth.log 2>&1 || { cat synth.log; exit 1; }
if ! "$DVS" learn --data train.jsonl --out a.json --method nn2 --seed 4 >learn.log 2>&1; then
  grep -q "built without" learn.log && { echo "SKIP: no torch plugin"; exit 77; }
  cat learn.log; exit 1
fi
# dvs opens libtorch only to train: the training opens the plugin's module, a command that
# trains nothing starts without it (the dynamic loader's list of the files it opens)
LD_DEBUG=files "$DVS" learn --data train.jsonl --out b.json --method nn2 --seed 4 --quiet 2>ld_learn.log ||
  bad "second training failed"
grep -q "libdurablevs_torch.so" ld_learn.log || bad "the training did not open the torch plugin's module"
LD_DEBUG=files "$DVS" --help 2>ld_help.log >/dev/null || bad "dvs --help failed"
grep -q "libtorch" ld_help.log && bad "dvs --help loads libtorch: $(grep -m1 libtorch ld_help.log)"
[ "$(jq -r .format a.json)" = "durablevs-net/1" ] || bad "format is $(jq -r .format a.json)"
[ "$(jq -r .method a.json)" = "nn2" ] || bad "method"
[ "$(jq '.layers | length' a.json)" = "2" ] || bad "nn2 has $(jq '.layers | length' a.json) layers, expected 2"
[ "$(jq '.layers[0].weights | length' a.json)" = "200" ] || bad "nn2's hidden layer is not 200 wide"
[ "$(jq -r '.layers[0].activation' a.json)" = "relu" ] || bad "nn2's hidden layer is not relu"
cmp -s <(jq -c .layers a.json) <(jq -c .layers b.json) || bad "same seed, different networks"
"$DVS" eval --model a.json --data test.jsonl --json >eval.json 2>eval.err || { cat eval.err; bad "eval of a network failed"; }
"$DVS" eval --model truth.json --data test.jsonl --json >floor.json || bad "eval of the truth failed"
nn=$(jq .overall.mean eval.json)
fl=$(jq .overall.mean floor.json)
n=$(jq .overall.count eval.json)
[ "$n" = "$(jq .overall.count floor.json)" ] || bad "the network was judged on $n observations, the model on $(jq .overall.count floor.json)"
# finite, worse than the noise floor (a network has no structure), and a real fit (< 100 px)
awk -v a="$nn" -v f="$fl" 'BEGIN { exit !(a > f && a < 100) }' || bad "network error $nn px (floor $fl px)"
# a network file given where a model is needed is named in the error
"$DVS" infer --model a.json --data test.jsonl --out q.jsonl >infer.log 2>&1 && bad "infer accepted a network file"
grep -q "a.json" infer.log || bad "infer's error does not name the file: $(head -c 300 infer.log)"
echo "network $nn px, floor $fl px on $n observations"
if [ "$fails" -eq 0 ]; then echo "1 passed, 0 failed"; else echo "0 passed, 1 failed"; fi
[ "$fails" -eq 0 ]
