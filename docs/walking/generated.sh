#!/usr/bin/env bash
# The generated-robot experiments of docs/walking.md ("Generated robots"):
# the family (Hume's proportions: 1, 5, 20, 60 kg × 0.2, 0.5, 1.0 m × SEA,
# geared) and N random bipeds, each walked 200 steps in place with seeds
# given. One line per walk: name, seed, steps walked, fall.
#   docs/walking/generated.sh family "1 2 3"
#   docs/walking/generated.sh random "1" 20 1      # 20 robots, generator seed 1
# EXTRA (TOML) is appended to every scenario, e.g. EXTRA=$'[gait]\nwidth_gain = 0.03'.
set -euo pipefail
bin=${POINTFOOT:-./target/release/pointfoot}
what=${1:-family}; seeds=${2:-1}; n=${3:-20}; gen_seed=${4:-1}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
if [[ $what == family ]]; then
  for m in 1 5 20 60; do for l in 0.2 0.5 1.0; do for a in sea geared; do
    name="m$m-l$l-$a"
    "$bin" robot generate --out "$out" --name "$name" --mass "$m" --leg-length "$l" \
      --hip-width "$(python3 -c "print(0.311 * $l)")" --actuator "$a" >/dev/null
  done; done; done
else
  "$bin" robot generate --out "$out" --random "$n" --seed "$gen_seed" >/dev/null
fi
if [[ -n ${EXTRA:-} ]]; then
  for scenario in "$out"/*.walk.toml; do printf '\n%s\n' "$EXTRA" >> "$scenario"; done
fi
walked=0; total=0
for scenario in "$out"/*.walk.toml; do
  for s in $seeds; do
    line=$("$bin" walk "$scenario" --seed "$s" 2>/dev/null | python3 -c '
import json, sys
r = json.load(sys.stdin)
print(r["steps"], "fell" if r["fell"] else "ok", r.get("fall_reason") or "")')
    echo "$(basename "$scenario" .walk.toml) seed $s: $line"
    total=$((total + 1)); [[ $line == *" ok"* ]] && walked=$((walked + 1))
  done
done
echo "walked 200 steps: $walked of $total"
