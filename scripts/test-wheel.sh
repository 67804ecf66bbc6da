#!/usr/bin/env bash
# The package as a user gets it. Needs the development venv (.venv, scripts/setup.sh: maturin and
# ziglang come with the dev extra).
#  1. README "Install from a wheel", first block, as written: the manylinux2014 abi3 wheel and the
#     sdist, into target/wheels/ (the wheel is built once; every step below installs it).
#  2. The sdist builds: pip builds a wheel from it, compiling the sdist's sources.
#  3. README's second block, as written, in an empty directory holding the wheel, with python3
#     and no Rust toolchain on PATH.
#  4. For each of Python 3.10, 3.11, 3.12, 3.13 found (pyenv's ~/.pyenv/versions/3.1X.*, else
#     python3.1X on PATH; a missing one is skipped with a message): a fresh venv, the wheel alone
#     and scripts/smoke_wheel.py --stage base, then the wheel with the env extra and
#     --stage env, with no Rust toolchain on PATH.
# Writes target/wheel-test/; prints the wall time of each step.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
DEV=${USR_GYM_DEV_VENV:-$ROOT/.venv}
WORK=$ROOT/target/wheel-test
rm -rf "$WORK" "$ROOT/target/wheels"
mkdir -p "$WORK"

# PATH without the Rust toolchain (cargo, rustc, rustup) and without the development venv
NORUST_PATH=$(printf '%s' "$PATH" | tr ':' '\n' |
  grep -v -E '(^|/)\.?(cargo|rustup)(/|$)' | grep -v -x -F "$DEV/bin" | paste -sd: -)
if env PATH="$NORUST_PATH" sh -c 'command -v cargo || command -v rustc' >/dev/null; then
  echo "test-wheel: cannot remove the Rust toolchain from PATH ($NORUST_PATH)" >&2
  exit 1
fi
norust() { env -u VIRTUAL_ENV -u PYO3_PYTHON -u CARGO_HOME -u RUSTUP_HOME PATH="$NORUST_PATH" "$@"; }

# the bash blocks of README's "Install from a wheel" section, the Nth (1-based)
readme_block() {
  awk -v want="$1" '
    /^## / { inside = ($0 == "## Install from a wheel") }
    inside && /^```bash$/ { n++; keep = (n == want); next }
    inside && /^```$/ { keep = 0; next }
    inside && keep { print }
  ' README.md
}

step() { echo "== wheel: $1"; STEP_T0=$SECONDS; }
done_step() { echo "== wheel: $1: $((SECONDS - STEP_T0)) s"; }

step "build (README block 1)"
block=$(readme_block 1)
[ -n "$block" ] || { echo "README.md: no 'Install from a wheel' build block" >&2; exit 1; }
echo "$block"
env VIRTUAL_ENV="$DEV" PATH="$DEV/bin:$PATH" bash -euo pipefail -c "$block"
shopt -s nullglob
wheels=("$ROOT"/target/wheels/usr_gym-*-cp310-abi3-*.whl)
sdists=("$ROOT"/target/wheels/usr_gym-*.tar.gz)
[ ${#wheels[@]} -eq 1 ] && [ ${#sdists[@]} -eq 1 ] ||
  { echo "expected one abi3 wheel and one sdist in target/wheels/" >&2; exit 1; }
WHEEL=${wheels[0]}
echo "wheel: $(basename "$WHEEL")"
case "$WHEEL" in
  *manylinux_2_17_x86_64*) ;;
  *) echo "the wheel is not manylinux_2_17 (manylinux2014)" >&2; exit 1 ;;
esac
done_step "build"

step "sdist builds"
# its own target directory: in target/release cargo would match the sdist's files against the
# checkout's build (fingerprints by path relative to the workspace and by mtime, and the sdist's
# files are older) and compile nothing; here a fresh clone compiles the sdist's sources, and a
# re-run recompiles what changed or went missing
env VIRTUAL_ENV="$DEV" PATH="$DEV/bin:$PATH" CARGO_TARGET_DIR="$ROOT/target/sdist-build" \
  "$DEV/bin/python" -m pip wheel --disable-pip-version-check -q --no-deps \
  -w "$WORK/from-sdist" "${sdists[0]}"
from_sdist=("$WORK"/from-sdist/usr_gym-*.whl)
[ ${#from_sdist[@]} -eq 1 ] || { echo "no wheel built from the sdist" >&2; exit 1; }
# same files as the wheel (RECORD lists them; the extension's bytes may differ: other linker)
list() { "$DEV/bin/python" -c 'import sys, zipfile; print("\n".join(sorted(n for n in zipfile.ZipFile(sys.argv[1]).namelist() if ".dist-info/" not in n)))' "$1"; }
diff <(list "$WHEEL") <(list "${from_sdist[0]}") ||
  { echo "the sdist's wheel holds other files than the wheel" >&2; exit 1; }
echo "$(basename "${from_sdist[0]}"): the same files as the wheel"
done_step "sdist"

step "README block 2, as written (python3 = $(norust python3 -c 'import sys; print(sys.version.split()[0])'))"
mkdir -p "$WORK/readme"
cp "$WHEEL" "$WORK/readme/"
block=$(readme_block 2)
[ -n "$block" ] || { echo "README.md: no 'Install from a wheel' install block" >&2; exit 1; }
echo "$block"
(cd "$WORK/readme" && norust bash -euo pipefail -c "$block")
done_step "README block 2"

found=0
for v in 3.10 3.11 3.12 3.13; do
  py=""
  for cand in $(ls -d "$HOME"/.pyenv/versions/"$v".*/bin/python3 2>/dev/null | sort -V -r) \
    "$(norust sh -c "command -v python$v" || true)"; do
    if [ -n "$cand" ] && "$cand" -c "import sys; sys.exit(sys.version_info[:2] != (${v%%.*}, ${v#*.}))" \
      2>/dev/null; then
      py=$cand
      break
    fi
  done
  if [ -z "$py" ]; then
    echo "== wheel: Python $v: not found (no ~/.pyenv/versions/$v.*, no python$v on PATH), skipped"
    continue
  fi
  found=$((found + 1))
  step "Python $v ($py)"
  venv="$WORK/py$v"
  "$py" -m venv "$venv"
  norust "$venv/bin/python" -m pip install --disable-pip-version-check -q "$WHEEL"
  (cd "$WORK" && norust "$venv/bin/python" "$ROOT/scripts/smoke_wheel.py" --stage base)
  norust "$venv/bin/python" -m pip install --disable-pip-version-check -q "$WHEEL[env]"
  (cd "$WORK" && norust "$venv/bin/python" "$ROOT/scripts/smoke_wheel.py" --stage env)
  done_step "Python $v"
done
[ "$found" -gt 0 ] || { echo "no Python 3.10-3.13 found" >&2; exit 1; }
echo "== wheel: every step passed"
