#!/usr/bin/env bash
# The issue-5 experiments: PPO on the default task (gait+suppression, composite disturbance,
# random paths) and on the trigger task, 3 seeds each, one after the other on this machine.
# Usage: bash training/run_experiments.sh [GAIT_MINUTES] [TRIGGER_MINUTES]
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
GAIT_MIN=${1:-18}
TRIG_MIN=${2:-8}
for seed in 0 1 2; do
  $PY training/train_ppo.py --action-mode gait+suppression --seed "$seed" \
    --timesteps 2000000 --max-wall-minutes "$GAIT_MIN" --reward-weights '{"head": 10.0, "effort": 10.0}' \
    --out "runs/gait_s$seed" --no-progress-bar
done
for seed in 0 1 2; do
  $PY training/train_ppo.py --action-mode trigger --seed "$seed" \
    --timesteps 2000000 --max-wall-minutes "$TRIG_MIN" --reward-weights '{"events": 10.0}' \
    --out "runs/trigger_s$seed" --no-progress-bar
done
