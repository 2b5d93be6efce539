#!/usr/bin/env bash
# The issue-13 farm fault run (20 % exchange loss, one 1 s server outage) repeated with the
# outage at several moments, so that it falls in different phases of every robot's gait: one
# real-time farm run per restart time. A robot frozen by the watchdog mid-stride (a diagonal
# pair in the air) tips over or not depending on that phase, so one run says little; this
# counts the robot-runs that fell out of all of them. Writes OUT/<tag>_<t>.json (the farm's
# JSON) and OUT/<tag>.json ({tag, flags, model (the served model's id), runs, robot_runs,
# falls, fell: [{restart_at_s, robot}]}), prints one line per run and the total. Needs an idle
# machine (real time) and jq.
#   sim/farm/outage_sweep.sh TAG [extra farm flags...]
#   env: MORPHD=build/bin/morphd, MODEL=models/policies/default.model, OUT=/tmp/morphd-outage,
#        ROBOTS=go1=2,stoch4=2,stoch5=2, TIMES="4.5 4.6 ... 5.5", LOSS=0.2, SECONDS_RUN=15
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
MORPHD="${MORPHD:-$ROOT/build/bin/morphd}"
MODEL="${MODEL:-$ROOT/models/policies/default.model}"
OUT="${OUT:-/tmp/morphd-outage}"
ROBOTS="${ROBOTS:-go1=2,stoch4=2,stoch5=2}"
TIMES="${TIMES:-4.5 4.6 4.7 4.8 4.9 5.0 5.1 5.2 5.3 5.4 5.5}"
LOSS="${LOSS:-0.2}" SECONDS_RUN="${SECONDS_RUN:-15}"
[ $# -ge 1 ] || { echo "usage: $0 TAG [extra farm flags...]" >&2; exit 2; }
tag=$1
shift
case "$tag" in *[!A-Za-z0-9_.-]*|"") echo "$0: TAG must be letters, digits, _ . -" >&2; exit 2;; esac
command -v jq > /dev/null || { echo "$0: needs jq" >&2; exit 2; }
[ -x "$MORPHD" ] || { echo "$0: $MORPHD not found: build first" >&2; exit 2; }
[ -f "$MODEL" ] || { echo "$0: model $MODEL not found" >&2; exit 2; }
mkdir -p "$OUT"
fell="[]" runs=0 robot_runs=0
for t in $TIMES; do
  json="$OUT/${tag}_$t.json"
  "$MORPHD" farm --robots "$ROBOTS" --clock realtime --duration_s "$SECONDS_RUN" \
    --faults.loss "$LOSS" --faults.restart_at_s "$t" --server.model "$MODEL" "$@" \
    --summary=false --json "$json" > "$OUT/${tag}_$t.log" 2>&1 ||
    { echo "$0: farm run at $t s failed (log: $OUT/${tag}_$t.log)" >&2; exit 1; }
  these=$(jq -c --argjson t "$t" '[.per_robot[] | select(.falls > 0) | {restart_at_s: $t, robot: .name}]' "$json")
  n=$(jq '.per_robot | length' "$json")
  fell=$(jq -c -n --argjson a "$fell" --argjson b "$these" '$a + $b')
  runs=$((runs + 1)) robot_runs=$((robot_runs + n))
  echo "$tag restart_at_s $t: $(jq length <<< "$these") of $n fell $(jq -r 'map(.robot) | join(" ")' <<< "$these")"
done
falls=$(jq length <<< "$fell")
model_id=$(jq -r '.farm.model // "unknown"' "$json")
jq -n --arg tag "$tag" --arg flags "$*" --arg model "$model_id" --argjson runs "$runs" \
  --argjson rr "$robot_runs" --argjson fell "$fell" \
  '{tag: $tag, flags: $flags, model: $model, runs: $runs, robot_runs: $rr, falls: ($fell | length), fell: $fell}' \
  > "$OUT/$tag.json"
echo "$tag: $falls of $robot_runs robot-runs fell ($runs runs; $OUT/$tag.json)"
