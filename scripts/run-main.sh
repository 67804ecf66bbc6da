#!/usr/bin/env bash
# The main job from a fresh clone: set up, then evaluate the paper's controller (its fixed
# parameters as the policy) against Ref1, Ref2 and PD on a batch of 16 robots in the
# path-following environment, print the table (mean and 95% CI) and write a trajectory plot.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/python -m usr_gym.evaluate --policy paper --episodes 16 --num-envs 16 \
  --out out/eval_paper "$@"
