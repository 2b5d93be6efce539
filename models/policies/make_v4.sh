#!/usr/bin/env bash
# Regenerates the shipped policies of 2026-12-17 (models/policies/README.md): the v4 dataset,
# default.model (DDPM), bc_baseline.model (BC, same data, network and steps) and
# zero_shot_no_stoch4_trot.model (DDPM without the Stoch 4 trot cell).
# Usage: models/policies/make_v4.sh [WORK_DIR]   (default: build/v4; about 1.2 GB of data there)
# Every step is resumable: the dataset is appended to (collect skips what is there) and each
# training run checkpoints every 1000 steps and resumes from its checkpoint when run again.
# Measured on the 2-core machine, shared with other work (load 9-11): collection 636 s,
# each training run 10-14 min at 34-63k samples/s.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
MORPHD="${MORPHD:-$ROOT/build/bin/morphd}"
WORK="${1:-$ROOT/build/v4}"
mkdir -p "$WORK"
cd "$WORK"
[ -x "$MORPHD" ] || { echo "make_v4.sh: $MORPHD not found: run ./morphd.sh build first" >&2; exit 2; }

# Data: DART noise 0.02 rad on the executed actions and 5 % held ticks (the clean expert action
# is the label); 0.3 of the sloped episodes descend, for the gaits whose expert walks down 15
# degrees (trot, pace: sim/experts/results/expert_downhill_2seeds.json). 200k samples per robot.
"$MORPHD" collect --out v4.mdds --workers 2 --gaits trot,pace --samples 100000 \
  --action_noise 0.02 --hold_probability 0.05 --downhill_fraction 0.3 --seed 41
"$MORPHD" collect --out v4.mdds --workers 2 --gaits pronk,bound --samples 100000 \
  --action_noise 0.02 --hold_probability 0.05 --downhill_fraction 0 --seed 42

train() {  # NAME STEPS [flags]
  local name=$1 steps=$2
  shift 2
  local resume=()
  [ -f "$name.ckpt" ] && resume=(--resume "$name.ckpt")
  "$MORPHD" train --data v4.mdds --out "$name.model" --train.steps "$steps" \
    --train.checkpoint "$name.ckpt" --train.checkpoint_every 1000 --train.log_every 500 \
    "${resume[@]}" "$@"
}
train default 8000
train bc_baseline 8000 --bc
train zero_shot_no_stoch4_trot 8000 --exclude stoch4:trot
echo "make_v4.sh: models in $WORK; copy them to models/policies/ to ship them"
