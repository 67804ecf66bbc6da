#!/usr/bin/env bash
# The main job from a fresh clone: set up, then run the default scenario (the paper's controller,
# observer, dynamic triggering and composite disturbance on the default path) and print its metrics.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/python -m usr_gym.simulate --duration 120 --out out/default_run.npz "$@"
