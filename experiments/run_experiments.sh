#!/usr/bin/env bash
# The PPO experiments (experiments/LOG.md), PPO with the criteria reward
# (usr_gym.envs.rewards, reward="criteria"), 3 seeds per task/arm, all runs of one stage side by
# side (one Rust thread and one torch thread each).
#
# ROUND=1 (default; run 2026-12-13): 0.5 s decisions, full action ranges, gait task
#   (gait+suppression, composite disturbance, random paths) then trigger task.
#   Usage: bash experiments/run_experiments.sh [GAIT_MINUTES] [TRIGGER_MINUTES]
# ROUND=2 (run 2026-12-13): 5 s decisions, narrowed action ranges, gait effort weight 20, two gait
#   arms side by side (6 runs):
#     gait_paper_sS: the policy starts at the paper's parameters (pure PPO);
#     gait_grid_sS:  it starts at (0.11, 1.1, 1.6, 2, 2), the best constant set of
#                    experiments/probes/reward_align.py (reset seeds 30000..: neither training nor
#                    held-out seeds);
#   then the trigger task, events weight 6, effort 1, arms TRIG_ARMS (default "paper"):
#     trigger_sS:      starts at the paper's parameters;
#     trigger_grid_sS: starts at (eps 1.0, sigma_0 8e-6, k_1 25), the best constant set of
#                      experiments/probes/trigger_align.py (TRIG_ARMS=grid, or "paper grid").
#   Usage: ROUND=2 [TRIG_ARMS=...] bash experiments/run_experiments.sh [GAIT_MIN] [TRIGGER_MIN] [gait|trigger|all]
#   (run as ROUND=2 ... 26 13 gait, then ... 26 13 trigger, then
#   ROUND=2 TRIG_ARMS=grid ... 26 13 trigger)
# ROUND=3 (run 2026-12-14): round 2's pure-PPO arms (start at the paper's parameters, same reward,
#   ranges and hyperparameters) with more compute per run: 3 runs at a time instead of 6, on the
#   packed core, so each run collects several times round 2's decisions in its
#   minutes. gait_r3_sS for GAIT_MIN, then trigger_r3_sS for TRIGGER_MIN.
#   Usage: ROUND=3 bash experiments/run_experiments.sh [GAIT_MIN] [TRIGGER_MIN] [gait|trigger|all]
#   (run as ROUND=3 ... 28 28 all)
# ROUND=4 (run 2026-12-14): ROUND=3's gait arm with the effort weight 40 instead of 20 (round 3's
#   pure-PPO gait runs met speed, head swing and RMSE but kept +0.9..+1.5 % torque), runs
#   gait_r4_sS. Usage: ROUND=4 bash experiments/run_experiments.sh [GAIT_MIN] 0 gait
#   (run as ROUND=4 ... 26 0 gait)
# Every round passes --seed-scheme offset, the seeding these runs were made with (training env i
# seeded seed + i, so the three seeds share 15 of 16 scenario streams; experiments/LOG.md, "Seeds").
# This script and run_evaluations.sh run against the training code they were made with, commit
# 9a2c2d8 (usr-gym 0.1.0 plus the seed schemes): `git worktree add ../usr-gym-exp 9a2c2d8`.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
GAIT_MIN=${1:-26}
TRIG_MIN=${2:-13}
ROUND=${ROUND:-1}
mkdir -p runs
# launch NAME ARGS...: one training run in the background, output in runs/NAME{,.log}
launch() {
  local name=$1
  shift
  nice -n 19 $PY training/train_ppo.py "$@" --out "runs/$name" > "runs/$name.log" 2>&1 &
}
if [[ $ROUND == 1 ]]; then
  R1=(--timesteps 2000000 --reward criteria --gamma 0.99 --lr 6e-4 --log-std-init -2.5
    --num-threads 1 --eval-every 40000 --no-progress-bar --seed-scheme offset)
  for seed in 0 1 2; do
    launch "gait_s$seed" --action-mode gait+suppression --seed "$seed" \
      --max-wall-minutes "$GAIT_MIN" "${R1[@]}" \
      --reward-weights '{"progress": 1.0, "cross_track": 2.0, "head": 2.0, "effort": 10.0}'
  done
  wait
  for seed in 0 1 2; do
    launch "trigger_s$seed" --action-mode trigger --seed "$seed" \
      --max-wall-minutes "$TRIG_MIN" "${R1[@]}" \
      --reward-weights '{"progress": 0.0, "cross_track": 3.0, "head": 0.0, "events": 2.0, "effort": 2.0}'
  done
  wait
  exit 0
fi
STAGE=${3:-all}
GAIT_RANGES='{"action_ranges": {"alpha": [0.05, 0.13], "omega": [0.8, 1.8], "beta": [0.9, 1.6], "varsigma": [1.0, 3.0], "kappa": [1.0, 3.0]}}'
GAIT_W='{"progress": 1.0, "cross_track": 2.0, "head": 2.0, "effort": 20.0}'
GRID='{"alpha": 0.11, "omega": 1.1, "beta": 1.6, "varsigma": 2.0, "kappa": 2.0}'
TRIG_RANGES='{"action_ranges": {"eps": [0.3, 3.0], "sigma_0": [5e-6, 2e-5], "k_1": [5.0, 30.0]}}'
TRIG_GRID='{"eps": 1.0, "sigma_0": 8e-6, "k_1": 25.0}'
TRIG_W='{"progress": 0.0, "cross_track": 3.0, "head": 0.0, "events": 6.0, "effort": 1.0}'
COMMON=(--timesteps 2000000 --reward criteria --decision-interval 5 --gamma 0.99 --lr 1e-3
  --log-std-init -1.0 --n-steps 32 --batch-size 128 --num-threads 1 --eval-every 4000
  --no-progress-bar --seed-scheme offset)
# gait NAME SEED INIT EXTRA... / trigger NAME SEED INIT EXTRA...: one run of each task
gait() {
  local name=$1 seed=$2 init=$3
  shift 3
  launch "$name" --action-mode gait+suppression --seed "$seed" --max-wall-minutes "$GAIT_MIN" \
    --reward-weights "$GAIT_W" --env-kwargs "$GAIT_RANGES" --init-params "$init" "$@"
}
trigger() {
  local name=$1 seed=$2 init=$3
  shift 3
  launch "$name" --action-mode trigger --seed "$seed" --max-wall-minutes "$TRIG_MIN" \
    --reward-weights "$TRIG_W" --env-kwargs "$TRIG_RANGES" --init-params "$init" "$@"
}
if [[ $ROUND == 3 || $ROUND == 4 ]]; then
  R3=("${COMMON[@]}" --eval-every 16000)
  [[ $ROUND == 4 ]] && GAIT_W=${GAIT_W/\"effort\": 20.0/\"effort\": 40.0}
  if [[ $STAGE == gait || $STAGE == all ]]; then
    for seed in 0 1 2; do
      gait "gait_r${ROUND}_s$seed" "$seed" paper "${R3[@]}"
    done
    wait
  fi
  if [[ $ROUND == 3 && ( $STAGE == trigger || $STAGE == all ) ]]; then
    for seed in 0 1 2; do
      trigger "trigger_r3_s$seed" "$seed" paper "${R3[@]}"
    done
    wait
  fi
  exit 0
fi
if [[ $STAGE == gait || $STAGE == all ]]; then
  for seed in 0 1 2; do
    for arm in paper grid; do
      init=paper; [[ $arm == grid ]] && init=$GRID
      gait "gait_${arm}_s$seed" "$seed" "$init" "${COMMON[@]}"
    done
  done
  wait
fi
if [[ $STAGE == trigger || $STAGE == all ]]; then
  for arm in ${TRIG_ARMS:-paper}; do
    init=paper; name=trigger; [[ $arm == grid ]] && init=$TRIG_GRID && name=trigger_grid
    for seed in 0 1 2; do
      trigger "${name}_s$seed" "$seed" "$init" "${COMMON[@]}"
    done
  done
  wait
fi
