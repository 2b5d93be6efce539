#!/usr/bin/env bash
# Regenerates the v8 policies (shipped 2026-12-18 to 2026-12-25, observation layout 2; models/policies/README.md):
# needs a layout-2 build (`MORPHD_BUILD_DIR=build-l2 MORPHD_CMAKE_ARGS=-DMORPHD_OBS_LAYOUT=2
# ./morphd.sh build`, then MORPHD=build-l2/bin/morphd; `morphd version` says "observation layout v2"). The v6 dataset
# (the v4 recipe, collected in observation layout 2: each history step carries the trunk angular
# velocity), default.model (DDPM whose denoiser predicts the clean action, --schedule.prediction
# SAMPLE) and bc_baseline.model (BC, same data, network and steps), 48,000 steps x 4,096 each,
# and zero_shot_no_stoch4_trot.model (the default.model recipe without the Stoch 4 trot cell,
# 16,000 steps, as shipped). v6, v7 and v8 differ only in STEPS (16,000, 32,000, 48,000): the
# learning rate and EMA do not depend on the total, so a run resumed from a shorter one's
# checkpoint is bit-exact with one run; `STEPS=16000` makes v6 again, `STEPS=32000` v7.
# The data is collected by the expert as it was then (models/policies/expert_v6.txtpb, merged
# over the built-in one: Go1 and Stoch 4 uphill bound at soft joints, before 2026-12-18's
# gain-equivalent targets; without it the shipped expert collects different bound samples).
# (This file was make_v6.sh, then make_v7.sh, then make_policies.sh.)
# Usage: MORPHD=<layout-2 binary> models/policies/make_layout2.sh [WORK_DIR]   (default: build-l2/policies; ~0.6 GB of data)
# Every step is resumable: the dataset is appended to (collect skips what is there) and each
# training run checkpoints every 1000 steps and resumes from its checkpoint when run again.
# Timings: see the card (models/policies/README.md).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
MORPHD="${MORPHD:-$ROOT/build-l2/bin/morphd}"
WORK="${1:-$ROOT/build-l2/policies}"
STEPS="${STEPS:-48000}"
mkdir -p "$WORK"
cd "$WORK"
[ -x "$MORPHD" ] || { echo "make_layout2.sh: $MORPHD not found: build for layout 2 first" >&2; exit 2; }
"$MORPHD" version | grep -q "observation layout v2" ||
  { echo "make_layout2.sh: $MORPHD is not a layout-2 build" >&2; exit 2; }

# Data: DART noise 0.02 rad on the executed actions and 5 % held ticks (the clean expert action
# is the label); 0.3 of the sloped episodes descend, for the gaits whose expert walks down 15
# degrees (trot, pace: sim/experts/results/expert_downhill_2seeds.json). 200k samples per robot.
"$MORPHD" collect --out v6.mdds --workers 2 --gaits trot,pace --samples 100000 \
  --action_noise 0.02 --hold_probability 0.05 --downhill_fraction 0.3 --seed 41 \
  --expert_config "$ROOT/models/policies/expert_v6.txtpb"
"$MORPHD" collect --out v6.mdds --workers 2 --gaits pronk,bound --samples 100000 \
  --action_noise 0.02 --hold_probability 0.05 --downhill_fraction 0 --seed 42 \
  --expert_config "$ROOT/models/policies/expert_v6.txtpb"

train() {  # NAME STEPS [flags]
  local name=$1 steps=$2
  shift 2
  local resume=()
  [ -f "$name.ckpt" ] && resume=(--resume "$name.ckpt")
  "$MORPHD" train --data v6.mdds --out "$name.model" --train.steps "$steps" \
    --train.checkpoint "$name.ckpt" --train.checkpoint_every 1000 --train.log_every 500 \
    "${resume[@]}" "$@"
}
train default "$STEPS" --schedule.prediction SAMPLE
train bc_baseline "$STEPS" --bc
train zero_shot_no_stoch4_trot 16000 --schedule.prediction SAMPLE --exclude stoch4:trot
echo "make_layout2.sh: models in $WORK; copy them to models/policies/ to ship them"
