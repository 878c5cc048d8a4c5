# Checks shared by the bad-input regressions (source after setup.bash).
#   run NAME CMD...            runs CMD (time limit 120 s; 4 GB of address space, unless under a
#                              sanitizer, which reserves more); leaves $rc and NAME.log
#   refused NAME PATTERN CMD... CMD must exit 1..127 within the limits, and print PATTERN (grep -E)
#   ok / bad MESSAGE / finish  count and report
passed=0
failed=0
ok() { passed=$((passed + 1)); }
bad() {
  failed=$((failed + 1))
  echo "FAIL: $*"
}

run() {
  local name=$1
  shift
  # bounded memory: an input that makes a command allocate gigabytes fails here
  if [ -n "${ASAN_OPTIONS:-}" ]; then
    timeout 120 "$@" >"$name.log" 2>&1
  else
    (ulimit -v 4000000 && exec timeout 120 "$@") >"$name.log" 2>&1
  fi
  rc=$?
}

refused() {
  local name=$1 pattern=$2
  shift 2
  run "$name" "$@"
  if [ "$rc" -eq 0 ]; then
    bad "$name: exit code 0 (not refused): $(head -c 300 "$name.log")"
  elif [ "$rc" -eq 124 ]; then
    bad "$name: timed out"
  elif [ "$rc" -ge 128 ]; then
    bad "$name: crashed (exit $rc): $(tail -c 300 "$name.log")"
  elif grep -qE -- "$pattern" "$name.log"; then
    ok
  else
    bad "$name: message does not match /$pattern/: $(head -c 400 "$name.log")"
  fi
}

finish() {
  echo "$passed passed, $failed failed"
  [ "$failed" -eq 0 ] && [ "$passed" -gt 0 ]
}
