#!/usr/bin/env bash
# The environment tests on the lowest versions pyproject.toml allows: numpy and gymnasium at the
# floors of the base dependencies and the env extra (and tomli's, a Python 3.10 dependency), in
# a fresh venv of the oldest Python found among 3.10 and 3.11 (numpy's floor has no wheel for
# 3.12+), with the wheel of target/wheels/ (scripts/test-wheel.sh builds it) and the test extra's
# test tools, from outside the checkout (the installed package is the one tested).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
DEV=${USR_GYM_DEV_VENV:-$ROOT/.venv}
WORK=$ROOT/target/floors-test
shopt -s nullglob
wheels=("$ROOT"/target/wheels/usr_gym-*-cp310-abi3-*.whl)
[ ${#wheels[@]} -eq 1 ] || { echo "test-floors: run scripts/test-wheel.sh first (one wheel in target/wheels/)" >&2; exit 1; }
WHEEL=${wheels[0]}
T0=$SECONDS

# "name==floor" for every NAME>=FLOOR of [project] dependencies and the env extra
mapfile -t pins < <("$DEV/bin/python" - <<'EOF'
import re
import tomllib

project = tomllib.load(open("pyproject.toml", "rb"))["project"]
for req in project["dependencies"] + project["optional-dependencies"]["env"]:
    m = re.match(r"^([A-Za-z0-9_.-]+)\s*>=\s*([0-9][0-9.]*)", req)
    name = m.group(1) if m else ""
    if name in ("numpy", "gymnasium", "tomli"):
        print(f"{name}=={m.group(2)}")
EOF
)
[ ${#pins[@]} -eq 3 ] || { echo "test-floors: expected the numpy, gymnasium and tomli floors, got: ${pins[*]}" >&2; exit 1; }

py=""
for v in 3.10 3.11; do
  for cand in $(ls -d "$HOME"/.pyenv/versions/"$v".*/bin/python3 2>/dev/null | sort -V -r) \
    "$(command -v "python$v" || true)"; do
    if [ -n "$cand" ] && "$cand" -c "import sys; sys.exit(sys.version_info[:2] != (${v%%.*}, ${v#*.}))" 2>/dev/null; then
      py=$cand
      break 2
    fi
  done
done
[ -n "$py" ] || { echo "test-floors: no Python 3.10 or 3.11 found" >&2; exit 1; }
# tomli is a dependency on 3.10 only
if [ "$("$py" -c 'import sys; print(sys.version_info[:2] >= (3, 11))')" = True ]; then
  mapfile -t pins < <(printf '%s\n' "${pins[@]}" | grep -v '^tomli==')
fi
echo "== floors: $("$py" --version) with ${pins[*]}"
rm -rf "$WORK"
"$py" -m venv "$WORK/venv"
"$WORK/venv/bin/python" -m pip install --disable-pip-version-check -q --upgrade pip
"$WORK/venv/bin/python" -m pip install --disable-pip-version-check -q "$WHEEL[env,test]" "${pins[@]}"
"$WORK/venv/bin/python" - "${pins[@]}" <<'EOF'
import importlib.metadata
import sys

for pin in sys.argv[1:]:
    name, want = pin.split("==")
    have = importlib.metadata.version(name)
    print(f"{name} {have} (floor {want})")
    h, w = ([int(x) for x in v.split(".")] for v in (have, want))
    n = max(len(h), len(w))
    assert h + [0] * (n - len(h)) == w + [0] * (n - len(w)), f"{name} {have} is not {want}"
EOF
cd "$WORK"
"$WORK/venv/bin/pytest" -q -p no:cacheprovider --rootdir "$ROOT" -c "$ROOT/pyproject.toml" \
  "$ROOT"/tests/test_env_*.py "$ROOT/tests/test_package.py"
echo "== floors: passed in $((SECONDS - T0)) s"
