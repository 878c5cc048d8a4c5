#!/usr/bin/env bash
# An interrupted `dvs run` (issue 12, class 6) leaves its output folder as the last complete run
# left it: SIGINT or SIGTERM at any point remove the run's temporary folder (DIR.tmp.PID beside
# DIR) and exit 130 / 143; a temporary folder left by a SIGKILLed run is removed by the next
# run; a run into a folder of an earlier run replaces its files, with no model of a variant
# the new run does not have.
# usage: run_interrupted.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/expect.bash"
source "$(dirname "$0")/lib/setup.bash" "$@"

# a small run, model world, controllers that need no plugin
small() {
  sed -e 's/samples: 50/samples: 20/' -e 's/trials: 10/trials: 2/' -e "s/^seed: 7/seed: $1/" \
    -e 's/controllers: \[.*\]/controllers: [learned-inference, broyden]/' "$SRC/scenarios/quickstart.yaml"
}
small 7 >a.yaml
{ small 8; printf 'variants:\n  - name: first\n  - name: second\n'; } >b.yaml

run first "$DVS" run a.yaml --out out --world model --quiet
[ "$rc" -eq 0 ] && ok || { bad "first run: exit $rc: $(tail -c 400 first.log)"; finish; exit 1; }
[ -s out/summary.json ] && [ -s out/trials.csv ] && [ -s out/report.html ] && ok || bad "first run: files missing: $(ls out)"
before=$(cd out && md5sum summary.json trials.csv report.html model_*.json)

# interrupted at several points: the folder is the first run's, no temporary is left
for when in 0.3 2 5; do
  for sig in INT TERM; do
    "$DVS" run b.yaml --out out --world model --quiet >"int_${sig}_${when}.log" 2>&1 &
    pid=$!
    sleep "$when"
    kill -"$sig" "$pid" 2>/dev/null
    wait "$pid"
    rc=$?
    code=$([ "$sig" = INT ] && echo 130 || echo 143)
    if [ "$rc" -eq "$code" ]; then
      # the folder is the earlier run's, or (a signal after the new files were moved in) the
      # new run's, complete; never a mix
      if [ "$(cd out && md5sum summary.json trials.csv report.html model_*.json)" = "$before" ]; then
        ok
      elif grep -q '"seed": 8' out/summary.json && [ -e out/model_first.json ] && [ -e out/model_second.json ] &&
        [ ! -e out/model_ur5.json ]; then
        ok
        before=$(cd out && md5sum summary.json trials.csv report.html model_*.json)
      else
        bad "SIG$sig after $when s: the folder is neither the earlier run's nor the new one's: $(ls out)"
      fi
    elif [ "$rc" -eq 0 ]; then
      before=$(cd out && md5sum summary.json trials.csv report.html model_*.json)  # it finished first
    else
      bad "SIG$sig after $when s: exit $rc (expected $code or 0): $(tail -c 300 "int_${sig}_${when}.log")"
    fi
    ls -d out.tmp.* >/dev/null 2>&1 && bad "SIG$sig after $when s: left $(ls -d out.tmp.*)" || ok
  done
done

# after a SIGKILL: the next run removes the dead run's temporary folder
sh -c 'exit 0' &
dead=$!
wait $dead
mkdir -p "out.tmp.$dead/.work" && echo half >"out.tmp.$dead/summary.json"
run second "$DVS" run b.yaml --out out --world model --quiet
[ "$rc" -eq 0 ] && ok || bad "second run: exit $rc: $(tail -c 400 second.log)"
[ -e "out.tmp.$dead" ] && bad "the dead run's out.tmp.$dead was not removed" || ok
grep -q '"seed": 8' out/summary.json && ok || bad "out/summary.json is not the second run's"
# the second run has variants first and second: the first run's model (variant ur5) is gone
[ -e out/model_ur5.json ] && bad "the first run's model_ur5.json is still beside the second run's files" || ok
[ -e out/model_first.json ] && [ -e out/model_second.json ] && ok || bad "models in out: $(ls out)"
[ -e out/.work ] && bad "out/.work left behind" || ok

finish
