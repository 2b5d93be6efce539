#!/usr/bin/env bash
# The fleet-failure demo on this machine, no hardware: a policy server, a simulated Go1 and a
# simulated Stoch 5 (sim/bridge, each behind its real robot's UDP wire), each driven by its own
# morphd-robot daemon; then the server is killed (SIGKILL) and restarted.
#   deploy/sim_demo.sh [BUILD_DIR]   (default build; logs in $OUT, default /tmp/morphd-sim-demo)
# Phases (seconds): serve STAND_S, server killed for DOWN_S, restarted for UP_S.
# SERVER=morphd (default) runs `morphd serve` (the shipped model, or an untrained random one);
# SERVER=fake runs the tests' morphd-fake-server, which answers every tick with a zero action
# (the default standing posture): a stand-in policy to show the watchdog without a trained one.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${1:-$ROOT/build}/bin"
OUT="${OUT:-/tmp/morphd-sim-demo}"
STAND_S="${STAND_S:-8}" DOWN_S="${DOWN_S:-4}" UP_S="${UP_S:-6}"
SERVE_ARGS="${SERVE_ARGS:-}"
SERVER_KIND="${SERVER:-morphd}"
mkdir -p "$OUT"
cd "$ROOT"
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT
serve() {
  if [ "${SERVER_KIND:-morphd}" = fake ]; then
    nice "$BIN/morphd-fake-server" --tcp_port 7800 --udp_port 7801 >>"$OUT/server.log" 2>&1 &
  else
    # shellcheck disable=SC2086
    nice "$BIN/morphd" serve --bind_address=127.0.0.1 --tcp_port=7800 --udp_port=7801 --metrics_port=7802 $SERVE_ARGS \
      >>"$OUT/server.log" 2>&1 &
  fi
  SERVER=$!
}
say() { printf '[demo %5.1fs] %s\n' "$(awk "BEGIN{print $(date +%s.%N) - $T0}")" "$*"; }
T0=$(date +%s.%N)
: >"$OUT/server.log"
serve; say "server ($SERVER_KIND) started (pid $SERVER)"
nice "$BIN/morphd" sim-robot --robot go1 --port 8007 >"$OUT/sim-go1.log" 2>&1 & SIM_GO1=$!; pids+=($SIM_GO1)
nice "$BIN/morphd" sim-robot --robot stoch5 --port 8017 >"$OUT/sim-stoch5.log" 2>&1 & SIM_S5=$!; pids+=($SIM_S5)
sleep 0.5
"$BIN/morphd-robot" --config deploy/sim-go1.txtpb >"$OUT/robot-go1.log" 2>&1 & D_GO1=$!; pids+=($D_GO1)
"$BIN/morphd-robot" --config deploy/sim-stoch5.txtpb >"$OUT/robot-stoch5.log" 2>&1 & D_S5=$!; pids+=($D_S5)
say "simulated go1 + stoch5 and their daemons started"
sleep "$STAND_S"
kill -9 "$SERVER"; wait "$SERVER" 2>/dev/null || true
say "server KILLED (SIGKILL)"
sleep "$DOWN_S"
serve; pids+=($SERVER); say "server restarted (pid $SERVER)"
sleep "$UP_S"
say "stopping"
kill -INT "$D_GO1" "$D_S5"; wait "$D_GO1" "$D_S5" 2>/dev/null || true
kill -INT "$SIM_GO1" "$SIM_S5"; wait "$SIM_GO1" "$SIM_S5" 2>/dev/null || true
kill -INT "$SERVER" 2>/dev/null || true; wait "$SERVER" 2>/dev/null || true
for r in go1 stoch5; do
  echo "--- $r: safety transitions and status (robot-$r.log)"
  grep -E "\[safety\]|\[robot\] t=" "$OUT/robot-$r.log" | sed -E 's/^[0-9T:.-]+ //' | cut -c1-200
  echo "--- $r: simulator (sim-$r.log)"
  grep -E "FALLEN|summary|t=[0-9]+\.[0-9]s height" "$OUT/sim-$r.log" | sed -E 's/^[0-9T:.-]+ //' | cut -c1-200
done
