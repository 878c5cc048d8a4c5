#!/usr/bin/env bash
# `dvs sweep` on a small sweep file: sweep.csv has its header and one row per dataset,
# summary.json counts them per setup, the report is written; the same sweep against the first as
# its baseline changed nothing; a bad file or baseline is refused by line and key with nothing
# written.
# usage: sweep_small.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"
source "$(dirname "$0")/lib/expect.bash"
needs jq

cat >small.yaml <<'YAML'
seed: 3
sweep:
  robots: [ur5]
  setups: [{marker: tag, cameras: 1}, {marker: cloud, cameras: 2}]
  noise_px: [0.3]
  seeds: 2
  train_samples: 40
  test_samples: 40
YAML
run sweep "$DVS" sweep small.yaml --out out --jobs 2 --truth-start
if [ "$rc" -ne 0 ]; then
  bad "dvs sweep: exit $rc: $(tail -c 300 sweep.log)"
else
  ok
  head -1 out/sweep.csv | grep -qx 'robot,marker,cameras,noise_px,seed,learned,ratio,forecast_ratio,train_mean_px,test_mean_px,floor_px,rejected,starts,seconds,truth_start_ratio,noise_read_px' \
    && ok || bad "csv header: $(head -1 out/sweep.csv)"
  [ "$(($(wc -l <out/sweep.csv) - 1))" -eq 4 ] && ok || bad "expected 4 rows: $(cat out/sweep.csv)"
  [ "$(jq '.datasets' out/summary.json)" = 4 ] && ok || bad "summary.json datasets: $(jq -c . out/summary.json | head -c 300)"
  [ "$(jq '[.setups[].datasets] | add' out/summary.json)" = 4 ] && ok || bad "summary.json setups do not add up"
  # 40 samples of a tag or a cloud learn near the floor (forecast about 1.05-1.08x): 1.3x is far out
  worst=$(jq '.max_ratio' out/summary.json)
  awk -v r="$worst" 'BEGIN { exit !(r > 0.95 && r < 1.3) }' && ok || bad "worst ratio $worst"
  # each dataset learned from its true model too: the same data, so near the floor as well
  [ "$(jq '.from_the_true_model.fitted' out/summary.json)" = 4 ] && ok || bad "not every dataset fitted from the truth: $(jq -c .from_the_true_model out/summary.json)"
  truth=$(cut -d, -f15 out/sweep.csv | tail -n +2 | sort -g | tail -1)
  awk -v r="$truth" 'BEGIN { exit !(r > 0.95 && r < 1.3) }' && ok || bad "worst ratio from the true model $truth"
  grep -q "from the true model" out/report.html && ok || bad "the report does not show the fits from the true model"
  # the learner's misses: listed (none here: each of these 4 is within 1.10x learned)
  [ "$(jq -c '.learner_misses' out/summary.json)" = "[]" ] && grep -q "<h2>The learner's misses</h2>" out/report.html &&
    grep -q "the learner's misses (refused or above 1.10x, within it from the true model): 0" sweep.log && ok ||
    bad "no list of the learner's misses: $(jq -c '.learner_misses' out/summary.json)"
  # the noise level stage A read, over the true 0.3 px: to the spread of 40 samples' estimate
  read=$(jq '.noise_read.mean_ratio' out/summary.json)
  awk -v r="$read" 'BEGIN { exit !(r > 0.7 && r < 1.4) }' && grep -q "<h2>The noise level the learner read</h2>" out/report.html &&
    ok || bad "noise level read: $read"
  grep -q "<h2>Per setup</h2>" out/report.html && ok || bad "the report has no table of setups"
  grep -q "\[4/4\]" sweep.log && ok || bad "no progress line per dataset: $(head -c 300 sweep.log)"
fi

# the same sweep against the first as its baseline, with one job: nothing changed
run again "$DVS" sweep small.yaml --out out_again --jobs 1 --baseline out/sweep.csv
if [ "$rc" -ne 0 ]; then
  bad "dvs sweep --baseline: exit $rc: $(tail -c 300 again.log)"
else
  [ "$(jq '.baseline.all.paired' out_again/summary.json)" = 4 ] && ok || bad "baseline not paired: $(jq -c .baseline out_again/summary.json)"
  [ "$(jq '.baseline.all.changed' out_again/summary.json)" = 0 ] && ok || bad "the same sweep changed: $(jq -c .baseline out_again/summary.json)"
  grep -q "all: 0 of 4 changed" again.log && ok || bad "no comparison on stderr: $(tail -c 300 again.log)"
  grep -q "<h2>Against the baseline</h2>" out_again/report.html && ok || bad "the report has no comparison"
fi
# a baseline that is not a sweep.csv is refused before any dataset is learned
refused baseline "small.yaml:1: not a sweep.csv of dvs sweep" "$DVS" sweep small.yaml --out out4 --baseline small.yaml
[ -e out4/sweep.csv ] && bad "a refused baseline wrote sweep.csv" || ok
grep -q "\[1/4\]" baseline.log && bad "the sweep ran before the baseline was read" || ok

printf 'sweep:\n  robots: [ur5]\n  setups:\n    - {marker: ball, cameras: 1}\n' >ball.yaml
refused ball "ball.yaml:4: 'sweep.setups\[0\].marker': unknown marker 'ball' \(known: tag, cube, cloud\)" \
  "$DVS" sweep ball.yaml --out out2
[ -e out2/sweep.csv ] && bad "a refused sweep wrote sweep.csv" || ok
refused jobs "--jobs" "$DVS" sweep small.yaml --out out3 --jobs 0
finish
