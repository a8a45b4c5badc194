#!/usr/bin/env bash
# Regenerates the dashboard's screenshots, docs/figures/dashboard/{flat,platform}.png:
# runs tests/python/test_dashboard.py against a `pointfoot serve` on loopback
# ports, in the system Chromium, and copies the screenshots it takes there.
#
#   bash scripts/screenshots.sh              # the debug binary, the page from disk
#   POINTFOOT_BIN=target/release/pointfoot bash scripts/screenshots.sh
#
# Needs the binary (cargo build -p pointfoot), /usr/bin/chromium
# (apt-get install chromium) and a Python with pytest and playwright (the
# venv of scripts/test.sh, target/venv, or PYTHON=...). It builds nothing.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
py=${PYTHON:-$root/target/venv/bin/python}
if [ ! -x "$py" ]; then py=python3; fi
export POINTFOOT_BIN=${POINTFOOT_BIN:-$root/target/debug/pointfoot}
export POINTFOOT_DASHBOARD_DIR=${POINTFOOT_DASHBOARD_DIR:-$root/server/assets/dashboard}
export POINTFOOT_SCREENSHOTS="$root/docs/figures/dashboard"
if [ ! -x "$POINTFOOT_BIN" ]; then echo "no $POINTFOOT_BIN: cargo build -p pointfoot" >&2; exit 1; fi
if [ ! -x "${POINTFOOT_CHROMIUM:-/usr/bin/chromium}" ]; then echo "no Chromium: apt-get install chromium" >&2; exit 1; fi
mkdir -p "$POINTFOOT_SCREENSHOTS"
"$py" -m pytest -q -x tests/python/test_dashboard.py
ls -l "$POINTFOOT_SCREENSHOTS"/flat.png "$POINTFOOT_SCREENSHOTS"/platform.png
