#!/usr/bin/env bash
# Set up everything from a fresh clone: a virtualenv in .venv with the build and test tools, and
# the usr_gym package (Rust extension built in release mode) installed in editable mode.
# Idempotent: re-running only rebuilds what changed.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
export VIRTUAL_ENV="$PWD/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
export PYO3_PYTHON="$VIRTUAL_ENV/bin/python"
# pip with retries: the first install downloads ~5 GB (torch's CUDA wheels), and a dropped
# connection must not fail the whole run. pip resumes a broken download (--resume-retries);
# if it still gives up, the whole install is tried again (wheels that did arrive in full come
# from pip's cache the second time).
pip_install() {
  local attempt
  for attempt in 1 2 3 4; do
    if python -m pip install --disable-pip-version-check -q "$@"; then
      return 0
    fi
    echo "pip install failed (attempt $attempt of 4); retrying in $((attempt * 20)) s" >&2
    sleep $((attempt * 20))
  done
  return 1
}
pip_install --upgrade "pip>=25.1"   # 25.1 brought --resume-retries
# build + test tools, and the RL stack (gymnasium, stable-baselines3, torch: torch from PyPI
# brings its CUDA libraries, ~5 GB, installed once per venv; pip's cache makes re-runs fast)
pip_install --resume-retries 30 "maturin>=1.9.4,<2" "numpy>=1.24" \
  "pytest>=8" "hypothesis>=6" "ruff>=0.6" "matplotlib>=3.7" \
  "gymnasium>=1.0" "stable-baselines3>=2.3" "torch>=2.2" "tensorboard>=2.14" "tqdm>=4.66" \
  "rich>=13" "moviepy>=1.0" "pygame>=2.6,<3" "torchrl>=0.15,<0.16" "av>=18.1,<19" \
  "ray[tune]>=2.52,<3" "dm-tree" "lz4" "ormsgpack>=1.7" "scipy" ${USR_GYM_EXTRA_PIP:-}
# Ray: Tune + RLlib (RLlib ships in the ray wheel; "ray[rllib]" would pin gymnasium==1.2.2 and
# downgrade it, so its other dependencies are listed instead: docs/ray.md)
# build the extension (release) and install the package in editable mode
maturin develop --release -q 2>&1 | grep -v -E '^\s*$' | tail -n 3 || { echo "maturin develop failed" >&2; exit 1; }
python -c "import usr_gym, sys; print('usr_gym', usr_gym.__version__, 'ready in', sys.prefix)"
