#!/usr/bin/env bash
# The latency-vs-robots curves and knees of `morphd serve` for the 60-step DDPM and the 10-step
# DDIM sampler, each from its own server process, driven by `morphd loadgen --sweep` (open loop,
# from the intended send time, usable = OK/DEGRADED within 10 ms; knee = largest count with
# p99 <= 10 ms and < 0.1 % misses).
#   sim/farm/loadgen_sweeps.sh [BUILD_DIR]
#   env: OUT=/tmp/morphd-loadgen, SECONDS_PER=5, PATIENCE=3,
#        DDPM_SWEEP=5,10,...  DDIM_SWEEP=20,40,...
# Writes $OUT/loadgen_sweep_ddpm60.json and $OUT/loadgen_sweep_ddim10.json. Needs jq.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
BIN="${1:-$ROOT/build}/bin"
OUT="${OUT:-/tmp/morphd-loadgen}"
SECONDS_PER="${SECONDS_PER:-5}"
PATIENCE="${PATIENCE:-3}"
DDPM_SWEEP="${DDPM_SWEEP:-5,10,15,20,25,30,35,40,50,60}"
DDIM_SWEEP="${DDIM_SWEEP:-20,40,60,80,100,120,140,160,200,240}"
mkdir -p "$OUT"
cd "$ROOT"
server_pid=""
cleanup() { if [ -n "$server_pid" ]; then kill "$server_pid" 2>/dev/null || true; wait "$server_pid" 2>/dev/null || true; fi; }
trap cleanup EXIT
for key in ddpm60 ddim10; do
  if [ $key = ddpm60 ]; then args="--scheduler.sampler=ddpm"; sweep="$DDPM_SWEEP"
  else args="--scheduler.sampler=ddim --scheduler.steps=10"; sweep="$DDIM_SWEEP"; fi
  rm -f "$OUT/ports_$key.json"
  # shellcheck disable=SC2086
  nice "$BIN/morphd" serve --bind_address=127.0.0.1 --tcp_port=0 --udp_port=0 --metrics_port=-1 --port_file "$OUT/ports_$key.json" \
    --log.level=warn $args >"$OUT/serve_$key.log" 2>&1 &
  server_pid=$!
  for _ in $(seq 100); do [ -s "$OUT/ports_$key.json" ] && break; sleep 0.1; done
  tcp=$(jq .tcp "$OUT/ports_$key.json")
  before=$(cut -d' ' -f1-3 /proc/loadavg)
  echo "== $key ($args), load average $before"
  nice "$BIN/morphd" loadgen --tcp_port "$tcp" --sweep "$sweep" --seconds "$SECONDS_PER" \
    --patience "$PATIENCE" --json "$OUT/raw_$key.json"
  after=$(cut -d' ' -f1-3 /proc/loadavg)
  jq --arg k "$key" --arg a "$args" --arg b "$before" --arg e "$after" \
    '{sampler: $k, serve_args: $a, load_average_before: $b, load_average_after: $e} + .' \
    "$OUT/raw_$key.json" >"$OUT/loadgen_sweep_$key.json"
  kill "$server_pid"; wait "$server_pid" 2>/dev/null || true; server_pid=""
done
