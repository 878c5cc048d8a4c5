# Sourced by scripts/build.sh and scripts/sanitize.sh: compile through ccache when it is
# installed (scripts/install-deps.sh installs it) and DVS_CCACHE is not OFF. Sets the array
# dvs_launcher (CMake arguments) and defines dvs_ccache_report.
#
# The cache is ccache's own (~/.cache/ccache unless CCACHE_DIR says otherwise), shared by every
# clone: CCACHE_BASEDIR is set to this tree so that ccache hashes paths relative to it, and
# CMakeLists.txt maps the tree's path out of the objects (-ffile-prefix-map), so that a fresh
# clone's build is served by an earlier clone's objects of the same sources. A cold cache builds
# about as fast as no cache.
dvs_launcher=()
dvs_ccache_counts() {  # "hits misses" so far, from ccache's statistics
  ccache --print-stats 2>/dev/null | awk -F'\t' '$1 == "direct_cache_hit" || $1 == "preprocessed_cache_hit" { h += $2 }
    $1 == "cache_miss" { m += $2 } END { printf "%d %d\n", h, m }'
}
case "${DVS_CCACHE:-ON}" in
  ON)
    if command -v ccache >/dev/null 2>&1; then
      export CCACHE_BASEDIR="$PWD"
      dvs_launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
      read -r dvs_hits0 dvs_misses0 < <(dvs_ccache_counts)
    else
      dvs_launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=)
    fi
    ;;
  OFF) dvs_launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=) ;;  # (set empty: CMake keeps a launcher in its cache)
  *) echo "DVS_CCACHE must be ON or OFF, not '${DVS_CCACHE}'" >&2; exit 2 ;;
esac

dvs_ccache_report() {  # one line: how much of this build the cache served
  [ "${dvs_launcher[0]}" = "-DCMAKE_CXX_COMPILER_LAUNCHER=ccache" ] || return 0
  local h m
  read -r h m < <(dvs_ccache_counts)
  echo "ccache: $((h - dvs_hits0)) of $((h - dvs_hits0 + m - dvs_misses0)) compilations served from the cache"
}
