#!/usr/bin/env bash
# The whole test suite from a fresh clone: setup, lint, Rust tests, Python tests, the wheel
# (built once, smoke-tested on every Python 3.10-3.13 found) and the dependency floors.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export VIRTUAL_ENV="$PWD/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
export PYO3_PYTHON="$VIRTUAL_ENV/bin/python"
echo "== lint"
cargo fmt --all -- --check
cargo clippy --workspace --all-targets -- -D warnings
ruff check usr_gym tests training scripts
ruff format --check usr_gym tests training scripts
echo "== rust tests"
cargo test -p usr_core --release
echo "== rust tests of the portable-only build (no x86-64 kernels, as on other architectures)"
USR_GYM_PORTABLE_BUILD=1 cargo clippy -p usr_core --all-targets --target-dir target/portable-only -- -D warnings
USR_GYM_PORTABLE_BUILD=1 cargo test -p usr_core --release --target-dir target/portable-only
echo "== python tests"
python -m pytest -q tests
echo "== wheel: build once, README install commands, Python 3.10-3.13 smoke tests without Rust"
bash scripts/test-wheel.sh
echo "== dependency floors: the env tests on the lowest allowed numpy / gymnasium / tomli"
bash scripts/test-floors.sh
