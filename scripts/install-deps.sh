#!/usr/bin/env bash
# Installs every dependency of DurableVS from Debian 12 packages (run as root).
# Nothing is fetched at build or run time; this script is the only install step.
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive
pkgs=(
  build-essential cmake ninja-build pkg-config ccache
  libeigen3-dev libnlopt-cxx-dev libnlopt-dev
  nlohmann-json3-dev libyaml-cpp-dev libcli11-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libopencv-dev
  libvisp-dev
  libmujoco-dev libosmesa6-dev libqhull-dev
  libapriltag-dev
  gnuplot-nox ffmpeg
  jq python3
  chromium  # headless, to look at the HTML reports as a person would (tests/cli/report_width.sh)
  libtorch-dev libopenblas0-serial
)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
echo "dependencies: all ${#pkgs[@]} packages installed"
