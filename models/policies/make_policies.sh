#!/usr/bin/env bash
# Regenerates the shipped policies (v14, observation layout 3, 2026-12-25; issue 13;
# models/policies/README.md): session 12's "S" recipe with the trunk-velocity estimate of
# proto/leg_kinematics.h (the code the daemons run), three more stages on the cells the last
# model missed, its BC, and the zero-shot model. (The v8 recipe is make_layout2.sh.)
#   data:    v9.mdds = 600k samples (trot, pace with 0.3 of the slopes downhill, then pronk,
#            bound; DART 0.02, 5 % held ticks), s4.mdds = v9.mdds + Stoch 4 uphill 10-16 degrees
#            (100k more, seed 45), g1.mdds = s4.mdds + Go1 bound uphill 10-16 degrees (50k more,
#            seed 46), t4.mdds = g1.mdds + Go1 bound turning on flat ground (50k, seed 47),
#            Stoch 4 pace uphill (75k, seed 48) and Go1 pronk uphill (30k, seed 49), t7.mdds =
#            t4.mdds + Go1 turning in every gait (trot, pronk, pace 40k each, bound 100k; seeds
#            51-54) from the expert with the yaw feedforward, t9.mdds = t7.mdds without its Stoch 4
#            uphill pace (collected at DART 0.02 + holds, under which the expert walks 0.39 there)
#            and that cell collected again at DART 0.005 (150k, seed 57)
#   default: 48,000 steps from scratch on v9.mdds (x0 prediction, lr 1e-3 + EMA), then 16,000
#            more on each of s4.mdds (default_stage2.model = v10), g1.mdds (default_stage3 = v11)
#            and t4.mdds (default_stage4 = v12), then 8,000 on t7.mdds (default_stage5 = v13)
#            and 8,000 on t9.mdds (default.model = v14), each `--init` from the last
#   bc:      the same network, data and steps (`--bc`)
#   zero-shot: the first stage's recipe without the Stoch 4 trot cell, 16,000 steps on s4.mdds
#   eval:    the issue's 48-cell command on seeds 1000 and 5000 for default and BC (JSON + text)
# The shipped v14 trained its first three stages on data from the expert as it was before the
# Stoch 4 uphill pace retune of 2026-12-25 (sim/experts/expert_controller.cc; main 3384502) and
# its first four stages' Go1 turning samples from the expert before the Go1 yaw feedforward (main
# eff4c57); t7.mdds's 220k Go1 turning samples and t9.mdds's Stoch 4 uphill pace (all of that
# cell's uphill samples there) come from today's. Every other uphill sample is from DART 0.02 +
# holds, under which the expert struggles uphill (28 of 48 cells pass so executed;
# sim/experts/results/velocity_integral/). A run from scratch collects every stage with today's
# expert.
# Usage: ./morphd.sh build && models/policies/make_policies.sh [WORK_DIR]  (default build/policies;
# the binary must be a layout-3 build, the default; MORPHD=... names another)
# STAGE=data|train1|train|eval|all (default all; train1 = the two 48k stages only). Every step is
# resumable: collect skips what the file holds, each training run checkpoints every 1000 steps
# and resumes from its checkpoint, a model that exists is not retrained (so a work dir holding
# v11's models as default_stage3.model and bc_stage3.model, with empty default_stage{1,2}.model
# and bc_stage{1,2}.model, and its g1.mdds, trains only the fourth stages: how v12 was made;
# v12's models as default_stage4.model and bc_stage4.model, and its t4.mdds: how v13 was made;
# v13's as default_stage5.model and bc_stage5.model with its t7.mdds: how v14 was made), an
# eval whose JSON exists is not rerun. The DDPM and BC chains train side by side (two
# processes). Time on this 2-core machine: data ~10 min, the two 48k stages side by side
# ~60 min, each pair of 16k stages ~17-19 min, each 8k pair ~9-10 min, zero-shot ~10 min, each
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

N=100000 N4=300000 NG=100000 NY=150000 NP=150000 NR=80000 S1=48000 S2=16000 S3=16000 S4=16000
S5=8000 S6=8000 NT=90000 NO=120000 NA=90000 NB=250000 NS=150000 SZ=16000 SEEDS=10 DUR=20
if [ "${SMOKE:-0}" = 1 ]; then
  N=1000 N4=3000 NG=1000 NY=1500 NP=1500 NR=800 S1=480 S2=160 S3=160 S4=160
  S5=80 S6=80 NT=900 NO=1200 NA=900 NB=2500 NS=1500 SZ=160 SEEDS=1 DUR=4
fi
mkdir -p "$WORK"
cd "$WORK"

if [ "$STAGE" = data ] || [ "$STAGE" = all ]; then
  "$MORPHD" collect --out v9.mdds --workers 2 --gaits trot,pace --samples "$N" \
    --action_noise 0.02 --hold_probability 0.05 --downhill_fraction 0.3 --seed 41
  "$MORPHD" collect --out v9.mdds --workers 2 --gaits pronk,bound --samples "$N" \
    --action_noise 0.02 --hold_probability 0.05 --downhill_fraction 0 --seed 42
  # extend FROM TO SEED [collect flags]: TO.mdds = a copy of the finished FROM.mdds (TO.copied
  # says the copy is complete) + the samples of the cells the flags name (collect tops each
  # cell up to --samples per robot); uphill: the same on 10-16 degree slopes up.
  extend() {
    local from=$1 to=$2 seed=$3
    shift 3
    [ -f "$to.copied" ] || { cp "$from.mdds" "$to.mdds.tmp" && mv "$to.mdds.tmp" "$to.mdds" && touch "$to.copied"; }
    "$MORPHD" collect --out "$to.mdds" --workers 2 --action_noise 0.02 --hold_probability 0.05 \
      --seed "$seed" "$@"
  }
  uphill() {
    local from=$1 to=$2 seed=$3
    shift 3
    extend "$from" "$to" "$seed" --flat_fraction 0 --min_slope 10 --max_slope 16 --downhill_fraction 0 "$@"
  }
  uphill v9 s4 45 --robots stoch4 --samples "$N4"
  uphill s4 g1 46 --robots go1 --gaits bound --samples "$NG"  # the cell v10 falls in
  # v11's failing cells on seeds 1000 (Go1 bound yaw, Stoch 4 pace up) and its closest pass
  # (Go1 pronk up, match 0.85): turning-only Go1 bound on flat ground, and the two uphill
  extend g1 t4 47 --robots go1 --gaits bound --samples "$NY" --flat_fraction 1 --axes wz
  uphill g1 t4 48 --robots stoch4 --gaits pace --samples "$NP"
  uphill g1 t4 49 --robots go1 --gaits pronk --samples "$NR"
  # v12's failing cell (Go1 bound yaw -0.16) and Go1's other yaw cells (-0.04 to -0.10): the
  # expert turned through its yaw integral, which the policy cannot see; with the feedforward
  # (sim/experts/expert_controller.cc) Go1 turning data in every gait (the cells' --samples are
  # t4's counts + 40k, bound + 100k)
  extend t4 t7 51 --robots go1 --gaits trot --samples "$NT" --axes wz
  extend t4 t7 52 --robots go1 --gaits pronk --samples "$NO" --axes wz
  extend t4 t7 53 --robots go1 --gaits pace --samples "$NA" --axes wz
  extend t4 t7 54 --robots go1 --gaits bound --samples "$NB" --axes wz
  # v13's one failing cell (Stoch 4 pace up: +0.06 / +0.11, one fall) overshot on labels meant
  # for noisy execution: under DART 0.02 + holds the expert walks 0.39 there and falls 2 in 10,
  # its integral grown to make up for it; at 0.005 + holds 0.48, 10/10
  # (sim/experts/results/velocity_integral/). t9.mdds = t7.mdds without that cell's uphill
  # samples (`morphd dataset` writes it whole or not at all), then the cell topped up by NS
  # uphill samples at DART 0.005 (its --samples = what flat and downhill samples it kept + NS).
  [ -f t9.mdds ] || "$MORPHD" dataset --in t7.mdds --out t9.mdds --exclude stoch4:pace:uphill > t9_filter.json
  kept=$("$MORPHD" dataset --in t7.mdds | grep -o '"stoch4/pace":{[^}]*}' || true)
  flat=$(grep -o '"flat":[0-9]*' <<< "$kept" | cut -d: -f2 || true)
  down=$(grep -o '"downhill":[0-9]*' <<< "$kept" | cut -d: -f2 || true)
  "$MORPHD" collect --out t9.mdds --workers 2 --action_noise 0.005 --hold_probability 0.05 \
    --seed 57 --robots stoch4 --gaits pace --samples $(( ${flat:-0} + ${down:-0} + NS )) \
    --flat_fraction 0 --min_slope 10 --max_slope 16 --downhill_fraction 0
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
  for f in v9.mdds s4.copied g1.copied t4.copied t7.copied t9.mdds; do [ -f "$f" ] || { say "$f missing: run STAGE=data first"; exit 2; }; done
  second=1
  [ "$STAGE" = train1 ] && second=0
  chain() {  # PREFIX FINAL [train flags]: v9.mdds, then s4, g1, t4, t7 and t9.mdds, each from the last
    local p=$1 final=$2
    shift 2
    train "${p}_stage1" v9.mdds "$S1" "$@"
    [ $second = 1 ] || return 0
    train "${p}_stage2" s4.mdds "$S2" "$@" --init "${p}_stage1.model"
    train "${p}_stage3" g1.mdds "$S3" "$@" --init "${p}_stage2.model"
    train "${p}_stage4" t4.mdds "$S4" "$@" --init "${p}_stage3.model"
    train "${p}_stage5" t7.mdds "$S5" "$@" --init "${p}_stage4.model"
    train "$final" t9.mdds "$S6" "$@" --init "${p}_stage5.model"
  }
  chain default default --schedule.prediction SAMPLE &
  ddpm=$!
  chain bc bc_baseline --bc &
  bc=$!
  wait $ddpm || { say "the DDPM chain failed (default_stage{1..5}.log, default.log)"; exit 1; }
  wait $bc || { say "the BC chain failed (bc_stage{1..5}.log, bc_baseline.log)"; exit 1; }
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
