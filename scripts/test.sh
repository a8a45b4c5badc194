#!/usr/bin/env bash
# The whole test suite, from a fresh clone: sets up what it needs (a Python
# venv under target/ with the cross-check libraries), builds, lints, runs the
# Rust tests and the cross-checks against Pinocchio and MuJoCo.
#
#   bash scripts/test.sh            # everything
#   QUICK=1 bash scripts/test.sh    # skip the lints
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
export CARGO_TERM_COLOR=${CARGO_TERM_COLOR:-never}
passed=0
failed=0
failures=()
stage() { echo; echo "=== $* === (${SECONDS} s)"; }
run() { # run NAME CMD...: records the outcome, keeps going
  local name=$1; shift
  stage "$name"
  if "$@"; then passed=$((passed + 1)); else failed=$((failed + 1)); failures+=("$name"); fi
}

# --- set-up ----------------------------------------------------------------
stage "set-up"
if ! command -v cargo >/dev/null; then echo "cargo is required" >&2; exit 1; fi
if ! cargo nextest --version >/dev/null 2>&1; then
  echo "cargo-nextest missing: installing it"
  cargo install --locked cargo-nextest
fi
missing=()
command -v g++ >/dev/null || missing+=(g++)
python3 -c "import venv" 2>/dev/null || missing+=(python3-venv)
# The dashboard's browser test drives Debian's Chromium (never a downloaded one).
[ -x /usr/bin/chromium ] || missing+=(chromium)
if [ ${#missing[@]} -gt 0 ] && command -v apt-get >/dev/null; then
  echo "installing ${missing[*]} (apt)"
  apt-get update -qq && apt-get install -y -qq "${missing[@]}"
fi
# Here the browser test must run: a missing Chromium fails it instead of skipping it.
export POINTFOOT_REQUIRE_BROWSER=1
venv="$root/target/venv"
stamp="$venv/.requirements.sha"
want=$(cat tests/requirements.txt clients/python/pyproject.toml | sha256sum | cut -d' ' -f1)
if [ ! -x "$venv/bin/python" ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q --upgrade pip
  "$venv/bin/pip" install -q -r tests/requirements.txt
  # The Python client, editable: the tests always run the checked-out source.
  "$venv/bin/pip" install -q -e clients/python
  echo "$want" > "$stamp"
fi
py="$venv/bin/python"

# --- build, lint, Rust tests ------------------------------------------------
stage "build"
cargo build --workspace --all-targets
export POINTFOOT_BIN="$root/target/debug/pointfoot"

if [ -z "${QUICK:-}" ]; then
  run "rustfmt" cargo fmt --all -- --check
  run "clippy" cargo clippy --workspace --all-targets -- -D warnings
fi
run "rust tests (nextest)" cargo nextest run --workspace --no-fail-fast
run "doc tests" cargo test --workspace --doc

# --- cross-checks against independent libraries ------------------------------
run "dynamics vs Pinocchio (Hume + random trees, 200 states each)" \
  "$py" tests/crosscheck/pinocchio_check.py --bin "$POINTFOOT_BIN" \
  --urdf deploy/robots/hume/hume.urdf --random 3 --states 200
if [ -f tests/crosscheck/mujoco_check.py ]; then
  run "simulation vs MuJoCo" "$py" tests/crosscheck/mujoco_check.py --bin "$POINTFOOT_BIN"
fi
pytest_dirs=$(find tests -name 'test_*.py' -printf '%h\n' 2>/dev/null | sort -u | tr '\n' ' ')
if [ -n "$pytest_dirs" ]; then
  pytest_run() { "$py" -m pytest -q $pytest_dirs; local rc=$?; [ $rc -eq 5 ] && rc=0; return $rc; }
  run "python tests (pytest)" pytest_run
fi

echo
if [ "$failed" -gt 0 ]; then
  echo "failed stages: ${failures[*]}"
fi
echo "checks: $passed passed, $failed failed (${SECONDS} s)"
[ "$failed" -eq 0 ]
