#!/usr/bin/env bash
# Regenerates the shipped policies (v11, observation layout 3, 2026-12-25; issue 13;
# models/policies/README.md): session 12's "S" recipe with the trunk-velocity estimate of
# proto/leg_kinematics.h (the code the daemons run), a third stage on Go1 bound uphill, its BC,
# and the zero-shot model. (This file was make_layout3.sh; the v8 recipe is make_layout2.sh.)
#   data:    v9.mdds = 600k samples (trot, pace with 0.3 of the slopes downhill, then pronk,
#            bound; DART 0.02, 5 % held ticks), s4.mdds = v9.mdds + Stoch 4 uphill 10-16 degrees
#            (100k more, seed 45), g1.mdds = s4.mdds + Go1 bound uphill 10-16 degrees (50k more,
#            seed 46)
#   default: 48,000 steps from scratch on v9.mdds (x0 prediction, lr 1e-3 + EMA), 16,000 more on
#            s4.mdds (`--init`; default_stage2.model = v10), 16,000 more on g1.mdds (`--init`; v11)
#   bc:      the same network, data and steps (`--bc`)
#   zero-shot: the first stage's recipe without the Stoch 4 trot cell, 16,000 steps on s4.mdds
#   eval:    the issue's 48-cell command on seeds 1000 and 5000 for default and BC (JSON + text)
# Usage: ./morphd.sh build && models/policies/make_policies.sh [WORK_DIR]  (default build/policies;
# the binary must be a layout-3 build, the default; MORPHD=... names another)
# STAGE=data|train1|train|eval|all (default all; train1 = the two 48k stages only). Every step is
# resumable: collect skips what the file holds, each training run checkpoints every 1000 steps
# and resumes from its checkpoint, a model that exists is not retrained (so a work dir holding
# v10's default_stage2.model and bc_stage2.model, from git history at 954eb84
# models/policies/layout3/, with empty default_stage1.model and bc_stage1.model, trains only
# the third stages: how v11 was made), an eval whose JSON exists is not rerun. The DDPM and BC
# chains train side by side (two processes). Time on this 2-core machine: data ~8 min, the two
# 48k stages side by side ~60 min, each pair of 16k stages ~17 min, zero-shot ~10 min, each
# 48-cell eval 3-5 min alone.
# SMOKE=1: the same pipeline at a hundredth of the data and steps, to check it end to end.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
MORPHD="${MORPHD:-$ROOT/build/bin/morphd}"
WORK="${1:-$ROOT/build/policies}"
STAGE="${STAGE:-all}"
say() { printf '[make_policies] %s\n' "$*" >&2; }
[ -x "$MORPHD" ] || { say "$MORPHD not found: build it for layout 3 (see the top of this file)"; exit 2; }
"$MORPHD" version | grep -q "observation layout v3" ||
  { say "$MORPHD is not a layout-3 build ('morphd version' says: $("$MORPHD" version | grep layout))"; exit 2; }
case "$STAGE" in data|train1|train|eval|all) ;; *) say "STAGE must be data, train1, train, eval or all, not '$STAGE'"; exit 2 ;; esac

N=100000 N4=300000 NG=100000 S1=48000 S2=16000 S3=16000 SZ=16000 SEEDS=10 DUR=20
if [ "${SMOKE:-0}" = 1 ]; then N=1000 N4=3000 NG=1000 S1=480 S2=160 S3=160 SZ=160 SEEDS=1 DUR=4; fi
mkdir -p "$WORK"
cd "$WORK"

if [ "$STAGE" = data ] || [ "$STAGE" = all ]; then
  "$MORPHD" collect --out v9.mdds --workers 2 --gaits trot,pace --samples "$N" \
    --action_noise 0.02 --hold_probability 0.05 --downhill_fraction 0.3 --seed 41
  "$MORPHD" collect --out v9.mdds --workers 2 --gaits pronk,bound --samples "$N" \
    --action_noise 0.02 --hold_probability 0.05 --downhill_fraction 0 --seed 42
  # uphill FROM TO SEED [collect flags]: TO.mdds = a copy of the finished FROM.mdds (TO.copied
  # says the copy is complete) + uphill 10-16 degree samples of the cells the flags name.
  uphill() {
    local from=$1 to=$2 seed=$3
    shift 3
    [ -f "$to.copied" ] || { cp "$from.mdds" "$to.mdds.tmp" && mv "$to.mdds.tmp" "$to.mdds" && touch "$to.copied"; }
    "$MORPHD" collect --out "$to.mdds" --workers 2 --flat_fraction 0 --min_slope 10 --max_slope 16 \
      --downhill_fraction 0 --action_noise 0.02 --hold_probability 0.05 --seed "$seed" "$@"
  }
  uphill v9 s4 45 --robots stoch4 --samples "$N4"
  uphill s4 g1 46 --robots go1 --gaits bound --samples "$NG"  # the cell v10 falls in
fi

train() {  # NAME DATA STEPS [flags]
  local name=$1 data=$2 steps=$3
  shift 3
  [ -f "$name.model" ] && [ ! -f "$name.ckpt" ] && { say "$name.model exists"; return; }
  local resume=()
  [ -f "$name.ckpt" ] && resume=(--resume "$name.ckpt")
  "$MORPHD" train --data "$data" --out "$name.model" --train.steps "$steps" \
    --train.checkpoint "$name.ckpt" --train.checkpoint_every 1000 --train.log_every 500 \
    "${resume[@]}" "$@" 2> "$name.log"
  rm -f "$name.ckpt"  # finished: the model is the result; a rerun skips it
}
if [ "$STAGE" = train1 ] || [ "$STAGE" = train ] || [ "$STAGE" = all ]; then
  for f in v9.mdds s4.copied g1.copied; do [ -f "$f" ] || { say "$f missing: run STAGE=data first"; exit 2; }; done
  second=1
  [ "$STAGE" = train1 ] && second=0
  chain() {  # STAGE1 STAGE2 FINAL [train flags]: v9.mdds, then s4.mdds and g1.mdds, each from the last
    local s1=$1 s2=$2 final=$3
    shift 3
    train "$s1" v9.mdds "$S1" "$@"
    [ $second = 1 ] || return 0
    train "$s2" s4.mdds "$S2" "$@" --init "$s1.model"
    train "$final" g1.mdds "$S3" "$@" --init "$s2.model"
  }
  chain default_stage1 default_stage2 default --schedule.prediction SAMPLE &
  ddpm=$!
  chain bc_stage1 bc_stage2 bc_baseline --bc &
  bc=$!
  wait $ddpm || { say "the DDPM chain failed (default_stage1.log, default_stage2.log, default.log)"; exit 1; }
  wait $bc || { say "the BC chain failed (bc_stage1.log, bc_stage2.log, bc_baseline.log)"; exit 1; }
  [ $second = 1 ] &&
    train zero_shot_no_stoch4_trot s4.mdds "$SZ" --schedule.prediction SAMPLE --exclude stoch4:trot
fi

if [ "$STAGE" = eval ] || [ "$STAGE" = all ]; then
  for m in default bc_baseline; do
    [ -f "$m.model" ] || { say "$m.model missing: run STAGE=train first"; exit 2; }
    for seed in 1000 5000; do
      out="eval_${m}_block$seed"
      [ -f "$out.json" ] && { say "$out.json exists"; continue; }
      "$MORPHD" eval --controller policy --model "$m.model" --cases flat,slope,lateral,yaw \
        --seeds "$SEEDS" --duration "$DUR" --seed "$seed" --json "$out.json.tmp" > "$out.txt"
      mv "$out.json.tmp" "$out.json"
    done
  done
fi
say "done in $WORK; copy default.model, bc_baseline.model and zero_shot_no_stoch4_trot.model to models/policies/ to ship them"
