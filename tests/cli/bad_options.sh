#!/usr/bin/env bash
# A mistyped command line: every refusal exits 2 (as `--help` says), names the command, says
# the option it did not know with the nearest one it has, and points to `--help`; `dvs` alone
# lists the commands. --help itself exits 0. A scenario file given to a command it is not for
# says, at its line, which command it is for.
# usage: bad_options.sh DVS_EXE SCRATCH_DIR SOURCE_DIR
source "$(dirname "$0")/lib/setup.bash" "$@"
source "$(dirname "$0")/lib/expect.bash"

# status NAME CODE PATTERN CMD...: CMD exits with CODE and prints PATTERN (grep -E)
status() {
  local name=$1 code=$2 pattern=$3
  shift 3
  run "$name" "$@"
  if [ "$rc" -ne "$code" ]; then
    bad "$name: exit $rc, not $code: $(head -c 300 "$name.log")"
  elif ! grep -qE -- "$pattern" "$name.log"; then
    bad "$name: message does not match /$pattern/: $(head -c 400 "$name.log")"
  else
    ok
  fi
}

status misspelled_required 2 "^dvs learn: error: unknown option '--dta' \(did you mean --data\?\); --data is required" \
  "$DVS" learn --dta train.jsonl --out m.json
status misspelled 2 "^dvs collect: error: unknown option '--sampls' \(did you mean --samples\?\)$" \
  "$DVS" collect "$SRC/scenarios/ur5.yaml" --out x.jsonl --sampls 3
status two_unknown 2 "unknown option '--modl' \(did you mean --model\?\), unknown option '--zzzz'" \
  "$DVS" eval --modl m.json --data d.jsonl --zzzz
status far_from_any 2 "^dvs learn: error: unknown option '--colour-of-the-sky'$" \
  "$DVS" learn --data d.jsonl --out m.json --colour-of-the-sky blue
status bad_value 2 "^dvs learn: error: --method: nn5 not in" "$DVS" learn --data d.jsonl --out m.json --method nn5
status missing 2 "^dvs learn: error: --out is required" "$DVS" learn --data d.jsonl
status points_to_help 2 "^Run 'dvs learn --help' for its options\.$" "$DVS" learn --data d.jsonl
status unknown_command 2 "unknown command 'paper' \(commands: .*run" "$DVS" paper x.yaml
status no_command 2 "^Subcommands:|learn" "$DVS"
status help 0 "--data" "$DVS" learn --help
# each kind of scenario file to another command
cp "$SRC/scenarios/quickstart.yaml" "$SRC/scenarios/adaptation.yaml" "$SRC/scenarios/learner.yaml" \
  "$SRC/scenarios/paper_quick.yaml" .
status run_to_adapt 2 \
  "^dvs: error: quickstart.yaml:[0-9]+: 'world' makes this a file for 'dvs run': run 'dvs run quickstart.yaml'" \
  "$DVS" adapt quickstart.yaml --out out
status adapt_to_sweep 2 "adaptation.yaml:[0-9]+: 'adaptation' makes this a file for 'dvs adapt'" \
  "$DVS" sweep adaptation.yaml --out out
status sweep_to_run 2 "learner.yaml:[0-9]+: 'sweep' makes this a file for 'dvs sweep'" "$DVS" run learner.yaml --out out
status paper_to_adapt 2 "paper_quick.yaml:[0-9]+: 'paper' makes this a file for 'dvs run'" \
  "$DVS" adapt paper_quick.yaml --out out
sed 's/^paper:/papr:/' paper_quick.yaml >papr.yaml
status misspelled_paper 2 \
  "papr.yaml:[0-9]+: unknown key 'papr' in '<top level>' \(allowed: .*; or 'paper', for the paper's" \
  "$DVS" run papr.yaml --out out
[ -e out ] && bad "a refused scenario wrote its folder" || ok
[ -e m.json ] || [ -e x.jsonl ] && bad "a refused command line wrote an output" || ok

finish
