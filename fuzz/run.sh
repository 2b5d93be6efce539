#!/bin/sh
# Runs one libFuzzer target on its seed corpus for SECONDS (new inputs go to a temporary
# directory, so the committed corpus is never changed). A crash or leak exits non-zero and
# leaves the input as ./crash-<sha1> (or $FUZZ_ARTIFACTS/...).
# usage: fuzz/run.sh build/fuzz/fuzz_<target> fuzz/corpus/<target> [SECONDS]
set -eu
bin=$1 corpus=$2 seconds=${3:-60}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
artifacts=${FUZZ_ARTIFACTS:-$PWD}
exec "$bin" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
  -artifact_prefix="$artifacts/" "$work" "$corpus"
