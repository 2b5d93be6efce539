#!/usr/bin/env bash
# morphd's one entry point for set-up. On a fresh Debian 12 machine (as root, or with sudo):
#   ./morphd.sh demo    installs what it needs, builds, runs the demo on the shipped policy
#   ./morphd.sh test    installs what it needs, builds, runs the whole test suite
#   ./morphd.sh build   installs what it needs and builds (build/bin/)
#   ./morphd.sh deps    only installs the Debian packages (`deps --test`: also the test-only ones)
# Environment: MORPHD_BUILD_DIR (default build), MORPHD_CMAKE_ARGS (extra configure flags),
# MORPHD_JOBS (default: number of cores), MORPHD_NO_BROWSER=1 (test: do not install Chromium; the
# two browser checks of the pages are then skipped, and ctest says so).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
BUILD_DIR="${MORPHD_BUILD_DIR:-$ROOT/build}"
JOBS="${MORPHD_JOBS:-$(nproc)}"
PACKAGES=(
  cmake ninja-build g++ pkg-config git
  libprotobuf-dev protobuf-compiler libeigen3-dev libsimbody-dev
  libspdlog-dev libfmt-dev libasio-dev libsodium-dev libssl-dev python3 libpng-dev
  libgtest-dev libgmock-dev
)
# Only for `test`: a headless browser for the pages' screenshot checks (tests/app/page_check_test.cc);
# about 120 MB to fetch, 414 MB installed, 25 packages (measured: 2 min 47 s on a loaded 2-core machine).
TEST_PACKAGES=(chromium)

say() { printf '\033[1m[morphd.sh]\033[0m %s\n' "$*"; }

as_root() {
  if [ "$(id -u)" = 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo "$@"; else
    say "need root to install packages: $*"; exit 1; fi
}

deps() {
  local missing=() wanted=("${PACKAGES[@]}")
  if [ "${1:-}" = --test ] && [ "${MORPHD_NO_BROWSER:-0}" != 1 ]; then wanted+=("${TEST_PACKAGES[@]}"); fi
  for p in "${wanted[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -eq 0 ]; then
    say "Debian packages: all ${#wanted[@]} present"
    return
  fi
  say "installing Debian packages: ${missing[*]}"
  as_root apt-get update -q
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}"
}

build() {
  deps "$@"
  # shellcheck disable=SC2086
  cmake -S "$ROOT" -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release ${MORPHD_CMAKE_ARGS:-}
  cmake --build "$BUILD_DIR" -j "$JOBS"
}

run_tests() {
  build --test
  ctest --test-dir "$BUILD_DIR" --output-on-failure -j "$JOBS" --timeout 600 "$@"
}

demo() {
  build
  "$BUILD_DIR/bin/morphd" demo --out "$BUILD_DIR/demo" "$@"
}

cmd="${1:-help}"
[ $# -gt 0 ] && shift
case "$cmd" in
  deps) deps "$@" ;;
  build) build ;;
  test) run_tests "$@" ;;
  demo) demo "$@" ;;
  help|-h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0" ;;
  *) say "unknown command '$cmd' (demo, test, build, deps)"; exit 2 ;;
esac
