#!/usr/bin/env bash
# The issue-5 experiments: PPO on the default task (gait+suppression, composite disturbance,
# random paths) and on the trigger task, 3 seeds each, with the criteria reward
# (usr_gym.envs.rewards, reward="criteria"). The 3 seeds of a task train side by side (one Rust
# thread and one torch thread each), the gait task first, then the trigger task.
# Usage: bash training/run_experiments.sh [GAIT_MINUTES] [TRIGGER_MINUTES]
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
GAIT_MIN=${1:-26}
TRIG_MIN=${2:-13}
mkdir -p runs
for seed in 0 1 2; do
  nice -n 19 $PY training/train_ppo.py --action-mode gait+suppression --seed "$seed" \
    --timesteps 2000000 --max-wall-minutes "$GAIT_MIN" --reward criteria \
    --reward-weights '{"progress": 1.0, "cross_track": 2.0, "head": 2.0, "effort": 10.0}' \
    --gamma 0.99 --lr 6e-4 --log-std-init -2.5 --num-threads 1 --eval-every 40000 \
    --out "runs/gait_s$seed" --no-progress-bar > "runs/gait_s$seed.log" 2>&1 &
done
wait
for seed in 0 1 2; do
  nice -n 19 $PY training/train_ppo.py --action-mode trigger --seed "$seed" \
    --timesteps 2000000 --max-wall-minutes "$TRIG_MIN" --reward criteria \
    --reward-weights '{"progress": 0.0, "cross_track": 3.0, "head": 0.0, "events": 2.0, "effort": 2.0}' \
    --gamma 0.99 --lr 6e-4 --log-std-init -2.5 --num-threads 1 --eval-every 40000 \
    --out "runs/trigger_s$seed" --no-progress-bar > "runs/trigger_s$seed.log" 2>&1 &
done
wait
