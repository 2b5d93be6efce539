#!/usr/bin/env bash
# Farm capacity on this machine: the largest N simulated robots `morphd farm` runs in real time
# beside its in-process server (every world's step lag p99 < one control period, simulated time
# >= 98 % of wall, misses < 1 % of sent). For each N, the baseline in the same run: `morphd
# loadgen` with N virtual robots (no physics, no daemons) against a `morphd serve` process with
# the same sampler, so the farm's own cost shows as the difference.
#   sim/farm/farm_ladder.sh [BUILD_DIR]
#   env: LADDER="1 2 4 6 8 10 12 16 20", SECONDS_PER=10, OUT=/tmp/morphd-farm-ladder,
#        SERVE_ARGS="--scheduler.sampler=ddpm" (for both the farm's server and the baseline's),
#        BASELINE=1 (0 = farm only), FARM_ARGS="--server.model=F --daemon.safety..." (farm only)
# Writes $OUT/farm_rt_N.json, $OUT/loadgen_N.json and $OUT/farm_capacity.json (all points and the
# knee). Needs jq.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
BIN="${1:-$ROOT/build}/bin"
OUT="${OUT:-/tmp/morphd-farm-ladder}"
LADDER="${LADDER:-1 2 4 6 8 10 12 16 20}"
SECONDS_PER="${SECONDS_PER:-10}"
SERVE_ARGS="${SERVE_ARGS:---scheduler.sampler=ddpm}"
BASELINE="${BASELINE:-1}"
FARM_ARGS="${FARM_ARGS:-}"
mkdir -p "$OUT"
cd "$ROOT"
server_pid=""
cleanup() { if [ -n "$server_pid" ]; then kill "$server_pid" 2>/dev/null || true; wait "$server_pid" 2>/dev/null || true; fi; }
trap cleanup EXIT
# The farm's server flags are the same ones under --server.
farm_serve_args=""
for a in $SERVE_ARGS; do farm_serve_args="$farm_serve_args --server.${a#--}"; done
if [ "$BASELINE" = 1 ]; then
  rm -f "$OUT/ports.json"
  # shellcheck disable=SC2086
  nice "$BIN/morphd" serve --bind_address=127.0.0.1 --tcp_port=0 --udp_port=0 --metrics_port=-1 --port_file "$OUT/ports.json" \
    --log.level=warn $SERVE_ARGS >"$OUT/serve.log" 2>&1 &
  server_pid=$!
  for _ in $(seq 100); do [ -s "$OUT/ports.json" ] && break; sleep 0.1; done
  TCP=$(jq .tcp "$OUT/ports.json")
fi
printf "%6s | %8s %8s %8s %8s %9s %9s %5s | %8s %8s %8s\n" robots farm_p50 farm_p99 miss_% wlag99 wlagmax simtime_s kept lg_p50 lg_p99 lg_miss%
for n in $LADDER; do
  a=$(( (n + 2) / 3 )); b=$(( (n + 1) / 3 )); c=$(( n / 3 ))
  robots="go1=$a"; [ "$b" -gt 0 ] && robots="$robots,stoch4=$b"; [ "$c" -gt 0 ] && robots="$robots,stoch5=$c"
  # shellcheck disable=SC2086
  nice "$BIN/morphd" farm --robots "$robots" --duration_s "$SECONDS_PER" --summary=false \
    --json "$OUT/farm_rt_$n.json" $farm_serve_args $FARM_ARGS --log.level=error 2>>"$OUT/farm.log"
  f="$OUT/farm_rt_$n.json"
  lg_p50="-" lg_p99="-" lg_miss="-"
  if [ "$BASELINE" = 1 ]; then
    nice "$BIN/morphd" loadgen --tcp_port "$TCP" --robots "$n" --seconds "$SECONDS_PER" \
      --usable_ms 16 --json "$OUT/loadgen_$n.json" >/dev/null 2>>"$OUT/loadgen.log" || true
    lg_p50=$(jq '.points[0].p50_ms' "$OUT/loadgen_$n.json")
    lg_p99=$(jq '.points[0].p99_ms' "$OUT/loadgen_$n.json")
    lg_miss=$(jq '.points[0].miss_fraction * 100' "$OUT/loadgen_$n.json")
  fi
  printf "%6s | %8s %8s %8.3f %8s %9s %9s %5s | %8s %8s %8s\n" "$n" \
    "$(jq .overall.rtt.p50_ms "$f")" "$(jq .overall.rtt.p99_ms "$f")" \
    "$(jq '.overall.miss_fraction * 100' "$f")" \
    "$(jq '[.per_robot[].world_lag_p99_ms] | max' "$f")" "$(jq '[.per_robot[].world_lag_max_ms] | max' "$f")" \
    "$(jq '[.per_robot[].sim_time_s] | min' "$f")" "$(jq .overall.kept_real_time "$f")" \
    "$lg_p50" "$lg_p99" "$lg_miss"
done
# All points in one file, with the knee (largest N that kept real time; strict: and every smaller).
{
  echo "{\"load_average_at_end\": \"$(cut -d' ' -f1-3 /proc/loadavg)\", \"seconds_per_point\": $SECONDS_PER, \"serve_args\": \"$SERVE_ARGS\", \"farm_args\": \"$FARM_ARGS\", \"points\": ["
  first=1
  for n in $LADDER; do
    [ $first = 1 ] || echo ","
    first=0
    if [ "$BASELINE" = 1 ]; then
      jq -c --argjson n "$n" --slurpfile lg "$OUT/loadgen_$n.json" \
        '{robots: $n, kept_real_time: .overall.kept_real_time, farm: .overall, world_lag_p99_ms_max: ([.per_robot[].world_lag_p99_ms] | max), world_lag_max_ms: ([.per_robot[].world_lag_max_ms] | max), sim_time_s_min: ([.per_robot[].sim_time_s] | min), loadgen_baseline: $lg[0].points[0]}' "$OUT/farm_rt_$n.json"
    else
      jq -c --argjson n "$n" '{robots: $n, kept_real_time: .overall.kept_real_time, farm: .overall, world_lag_p99_ms_max: ([.per_robot[].world_lag_p99_ms] | max), world_lag_max_ms: ([.per_robot[].world_lag_max_ms] | max), sim_time_s_min: ([.per_robot[].sim_time_s] | min)}' "$OUT/farm_rt_$n.json"
    fi
  done
  echo "]}"
} | jq '. + {knee_robots: ([.points[] | select(.kept_real_time) | .robots] | max // 0), knee_robots_strict: (reduce .points[] as $p ({ok: true, k: 0}; if .ok and $p.kept_real_time then {ok: true, k: $p.robots} else {ok: false, k: .k} end) | .k)}' \
  >"$OUT/farm_capacity.json"
echo "knee: $(jq .knee_robots "$OUT/farm_capacity.json") robots kept real time (strict: $(jq .knee_robots_strict "$OUT/farm_capacity.json")); load average $(cut -d' ' -f1-3 /proc/loadavg); $OUT/farm_capacity.json"
