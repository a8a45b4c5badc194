#!/usr/bin/env bash
# Regenerate every figure and summary of docs/experiments.md.
# Usage: bash docs/experiments/run.sh   (from the repository root)
set -euo pipefail
cargo build --release -p pointfoot
B=target/release/pointfoot
E=docs/experiments
F=$E/figures
mkdir -p "$F"

# (a) flat ground, 10 000 steps
$B pipwalk $E/a-flat.toml --plot $F/a-flat > $F/a-flat.json

# (a') the same walk with foot-placement noise
for ty in 0.17 0.2; do
  for n in 0.002 0.005 0.01; do
    for seed in 1 2 3; do
      $B pipwalk $E/a-flat-noise.toml --t-reversal 0.2,$ty --noise $n --seed $seed > $F/a-noise-ty$ty-n$n-s$seed.json
    done
  done
done
$B pipwalk $E/a-flat-noise.toml --plot $F/a-flat-noise > $F/a-flat-noise.json

# (b) t' sensitivity with the step-to-step map linearized at the start
for t in 0.10 0.14 0.16 0.165 0.17 0.20 0.25 0.30; do
  $B pipwalk $E/b-sensitivity.toml --t-reversal $t,$t --linearize > $F/b-t$t.json
done
$B pipwalk $E/b-sensitivity.toml --t-reversal 0.14,0.14 --plot $F/b-t0.14 > /dev/null
$B pipwalk $E/b-sensitivity.toml --t-reversal 0.25,0.25 --plot $F/b-t0.25 > /dev/null

# (c) coupled surfaces: decoupled bisection against newton and qp
for sc in c-waves c-waves-strong c-platform-diagonal; do
  for p in bisection newton qp; do
    $B pipwalk $E/$sc.toml --planner $p --plot $F/$sc-$p > $F/$sc-$p.json
  done
done

# (d) the paper's platform with a moving goal
$B pipwalk $E/d-platform.toml --plot $F/d-platform --trace $F/d-platform-trace.csv > $F/d-platform.json

# (e) an unreachable root: newton clamped against qp
for p in newton qp; do
  $B plan docs/examples/e-unreachable-$p.json --pretty > $F/e-unreachable-$p.json
done

python3 $E/tables.py
