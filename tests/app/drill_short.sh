#!/bin/sh
# ctest app.drill_short: `morphd drill` shortened to 12 s. Three morphd-server replicas on
# 127.0.0.1/.2/.3, go1 + stoch4 + stoch5 walking through their daemons against the fleet name;
# the busiest replica SIGKILLed at 4 s and restarted at 6.5 s, the busiest then drained
# (SIGTERM) at 8.5 s and replaced. The drill exits 0 only if no robot fell, every event moved
# at least one robot, each moved robot had an answer from another replica within the bound,
# the drained replica exited 0 by itself and both restarts said ready.
# The bound is 0.2 s (twice the watchdog's hold_s: a robot answered within it has at most begun
# to settle, and blends straight back) times MORPHD_TEST_TIME_SCALE (sanitizers, loaded machines). The port is drawn from the shell's
# pid so that two checkouts' suites on one machine do not collide.
# Usage: drill_short.sh path/to/morphd [extra drill flags]
set -eu
morphd=$1
shift
scale=${MORPHD_TEST_TIME_SCALE:-1}
bound=$(awk -v s="$scale" 'BEGIN { printf "%.3f", 0.2 * s }')
port=$((20000 + ($$ * 7) % 30000))
exec "$morphd" drill --duration_s 12 --kill_at_s 4 --restart_at_s 6.5 --drain_at_s 8.5 \
  --failover_bound_s "$bound" --tcp_port "$port" \
  --server_args "--scheduler.sampler=ddim --scheduler.max_batch=8" "$@"
