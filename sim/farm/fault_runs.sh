#!/usr/bin/env bash
# The farm under faults: 20 % exchange loss and one server restart, each beside the same run
# without faults (the baseline), for two servers:
#   policy:   the farm's in-process `morphd serve` (the shipped model, else an untrained random
#             one) restarted by the farm itself (--faults.restart_at_s);
#   stand-in: tests/clients' morphd-fake-server answering every tick with the zero action (the
#             default standing posture), so that the watchdog's story is visible without a
#             trained policy; this script kills it (SIGTERM) and starts it again.
#   sim/farm/fault_runs.sh [BUILD_DIR]
#   env: OUT=/tmp/morphd-farm-faults, ROBOTS=go1=2,stoch4=2,stoch5=2, SECONDS_RUN=15,
#        RESTART_AT=5, DOWN=2, LOSS=0.2, PORT=7910 (the stand-in's TCP port; UDP is PORT+1),
#        MODEL=file (the in-process server's model; "" = what `morphd serve` finds), STANDIN=1,
#        EXTRA="--daemon.safety.stand_up_s=0.02 ..." (more farm flags for every run)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
BIN="${1:-$ROOT/build}/bin"
OUT="${OUT:-/tmp/morphd-farm-faults}"
ROBOTS="${ROBOTS:-go1=2,stoch4=2,stoch5=2}"
SECONDS_RUN="${SECONDS_RUN:-15}" RESTART_AT="${RESTART_AT:-5}" DOWN="${DOWN:-2}" LOSS="${LOSS:-0.2}"
PORT="${PORT:-7910}"
MODEL="${MODEL:-}" STANDIN="${STANDIN:-1}" EXTRA="${EXTRA:-}"
model_flag=()
[ -n "$MODEL" ] && model_flag=(--server.model="$MODEL")
mkdir -p "$OUT"
cd "$ROOT"
fake_pid=""
cleanup() { if [ -n "$fake_pid" ]; then kill "$fake_pid" 2>/dev/null || true; wait "$fake_pid" 2>/dev/null || true; fi; }
trap cleanup EXIT
farm() {  # name, extra flags...
  local name=$1; shift
  # shellcheck disable=SC2086
  echo "== $name (load average $(cut -d' ' -f1-3 /proc/loadavg))"
  nice "$BIN/morphd" farm --robots "$ROBOTS" --duration_s "$SECONDS_RUN" --json "$OUT/$name.json" \
    --plots "$OUT/$name" --log.level=error $EXTRA "$@" 2>>"$OUT/farm.log"
}
fake() {
  nice "$BIN/morphd-fake-server" --tcp_port "$PORT" --udp_port $((PORT + 1)) >>"$OUT/fake.log" 2>&1 &
  fake_pid=$!
  sleep 0.3
}
farm policy_baseline "${model_flag[@]}"
farm policy_loss20_restart "${model_flag[@]}" --faults.loss="$LOSS" \
  --faults.restart_at_s="$RESTART_AT" --faults.restart_down_s="$DOWN"
[ "$STANDIN" = 1 ] || exit 0
# The stand-in can only stand: command standing still, so that tracking reads as standing.
printf 'command { vx: 0 gait: "trot" }\n' >"$OUT/stand.txtpb"
fake
farm standin_baseline --config "$OUT/stand.txtpb" --serve=false --tcp_port="$PORT"
kill "$fake_pid"; wait "$fake_pid" 2>/dev/null || true; fake_pid=""
fake
( sleep "$RESTART_AT"; kill "$fake_pid"; wait "$fake_pid" 2>/dev/null || true
  sleep "$DOWN"; nice "$BIN/morphd-fake-server" --tcp_port "$PORT" --udp_port $((PORT + 1)) \
    --duration $((SECONDS_RUN - RESTART_AT - DOWN + 3)) >>"$OUT/fake.log" 2>&1 ) &
restarter=$!
# The farm's clock starts after its sessions open (~0.1 s): the restart lands at ~RESTART_AT.
farm standin_loss20_restart --config "$OUT/stand.txtpb" --serve=false --tcp_port="$PORT" \
  --faults.loss="$LOSS"
wait "$restarter" || true
fake_pid=""
