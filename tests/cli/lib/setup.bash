# Sourced first by every tests/cli/*.sh with the arguments ctest passes:
#   DVS_EXE SCRATCH_DIR SOURCE_DIR
# Sets DVS, S, SRC and makes a fresh scratch folder the working directory.
set -u
DVS=${1:?dvs executable}
S=${2:?scratch folder}
SRC=${3:?source folder}
rm -rf "$S" && mkdir -p "$S" && cd "$S" || exit 1

# needs TOOL...: skip (exit 77, ctest's SKIP_RETURN_CODE) when a tool is missing.
needs() {
  local t
  for t in "$@"; do
    command -v "$t" >/dev/null || { echo "SKIP: $t missing"; exit 77; }
  done
}
