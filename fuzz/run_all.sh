#!/bin/sh
# Every fuzz target for SECONDS each (default 600), one after another; prints each one's
# final stats. usage: fuzz/run_all.sh [SECONDS] [BUILD_DIR]
set -eu
seconds=${1:-600} build=${2:-build}
here=$(cd "$(dirname "$0")" && pwd)
status=0
for t in frame_reader datagram textproto model_file dataset; do
  echo "== fuzz_$t, $seconds s"
  sh "$here/run.sh" "$build/fuzz/fuzz_$t" "$here/corpus/$t" "$seconds" 2>&1 |
    grep -E "stat::|ERROR|SUMMARY|crash-|Done" || true
  [ -z "$(ls crash-* leak-* 2>/dev/null)" ] || status=1
done
exit $status
