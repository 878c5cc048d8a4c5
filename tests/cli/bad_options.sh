#!/usr/bin/env bash
# A mistyped command line: every refusal exits 2 (as `--help` says), names the command, says
# the option it did not know with the nearest one it has, and points to `--help`; `dvs` alone
# lists the commands. --help itself exits 0.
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
[ -e m.json ] || [ -e x.jsonl ] && bad "a refused command line wrote an output" || ok

finish
