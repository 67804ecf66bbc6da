#!/usr/bin/env bash
# Set up everything from a fresh clone: a virtualenv in .venv with the usr_gym package installed in
# editable mode (Rust extension built in release mode) and every extra of pyproject.toml.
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
# The package in editable mode with every extra of pyproject.toml (the one dependency list).
# First the package alone: pip builds the Rust extension (release) through maturin, the build
# backend; a compile error stops here, without the retries. Then the extras' dependencies (the
# RL stack: torch from PyPI brings its CUDA libraries, ~5 GB, once per venv; pip's cache makes
# re-runs fast), retried; the second editable build finds everything compiled.
# USR_GYM_EXTRA_PIP: further requirements, if any.
# An extension module built per interpreter (not abi3) by an older checkout would be imported
# before the abi3 one that the editable build writes: remove it.
rm -f usr_gym/_core.cpython-*.so
python -m pip install --disable-pip-version-check -q --no-deps -e .
# shellcheck disable=SC2086
pip_install --resume-retries 30 -e ".[env,train,ray,plot,dev]" ${USR_GYM_EXTRA_PIP:-}
python -c "import usr_gym, sys; print('usr_gym', usr_gym.__version__, 'ready in', sys.prefix)"
