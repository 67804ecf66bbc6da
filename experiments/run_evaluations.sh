#!/usr/bin/env bash
# Held-out evaluation of the PPO experiment runs with many episodes (experiments/LOG.md).
#
# The scenario spread of the return (random paths, Table 3 initial cases, composite disturbance)
# is large: one episode's return has a standard deviation of ~165 on the gait task (~230 with
# effort weight 40, ~76 on the trigger task). With 64 episodes the 95 % CI of a mean is about
# +-43 on the gait task, wider than the gaps between policies, so the unpaired reading of the
# return criterion cannot be decided. With EPISODES (default 1024) held-out episodes per row it
# shrinks to about +-10. Reset seeds from 50000 (never used in
# training), every row on the same episodes.
#
#   gait_r3:      the round-3 pure-PPO gait runs (start: the paper's parameters)
#   gait_r4:      the round-4 pure-PPO gait runs (round 3 with effort weight 40)
#   gait_grid:    the round-2 gait runs started at the probe's constant (the constant as a row)
#   trigger_r3:   the round-3 pure-PPO trigger runs (start: the paper's thresholds)
#   trigger_grid: the round-2 trigger runs started at the probe's constant (ditto)
#
# Usage: bash experiments/run_evaluations.sh [gait_r3|gait_r4|gait_grid|trigger_r3|trigger_grid ...]
# (default: all five; outputs in results/<name>/; about 1.2 min per row at 1024 episodes on 2
# cores, e.g. 5 min for gait_r3's 4 rows)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
EPISODES=${EPISODES:-1024}
RES=${RES:-results}   # output folder prefix: $RES/<name>
GRID='[{"alpha": 0.11, "omega": 1.1, "beta": 1.6, "varsigma": 2.0, "kappa": 2.0}]'
TRIG_GRID='[{"eps": 1.0, "sigma_0": 8e-6, "k_1": 25.0}]'
EVAL=(training/evaluate.py --episodes "$EPISODES" --num-envs 64 --controllers fixed_time)
for arm in "${@:-gait_r3 gait_r4 gait_grid trigger_r3 trigger_grid}"; do
  for a in $arm; do
    case $a in
      gait_r3) $PY "${EVAL[@]}" runs/gait_r3_s{0,1,2} --out "$RES"/gait_r3 ;;
      gait_r4) $PY "${EVAL[@]}" runs/gait_r4_s{0,1,2} --out "$RES"/gait_r4 ;;
      gait_grid) $PY "${EVAL[@]}" runs/gait_grid_s{0,1,2} --constants "$GRID" --out "$RES"/gait_grid ;;
      trigger_r3) $PY "${EVAL[@]}" runs/trigger_r3_s{0,1,2} --out "$RES"/trigger_r3 ;;
      trigger_grid)
        $PY "${EVAL[@]}" runs/trigger_grid_s{0,1,2} --constants "$TRIG_GRID" --out "$RES"/trigger_grid ;;
      *) echo "unknown arm $a" >&2; exit 2 ;;
    esac
  done
done
