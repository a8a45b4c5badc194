"""Print the tables of docs/experiments.md from docs/experiments/figures/*.json."""

import json
import math
from pathlib import Path

F = Path(__file__).parent / "figures"


def load(name):
    return json.loads((F / f"{name}.json").read_text())


a = load("a-flat")
print("(a)", json.dumps({k: a[k] for k in ["steps", "fell", "max_step_length", "max_step_width", "last_1000", "final_goal_distance", "unreachable_steps", "root_residual_abs", "planner_time_us"]}, indent=1))

print("\n(a') steps until the fall (10000 = no fall), seeds 1, 2, 3")
for ty in ["0.17", "0.2"]:
    for n in ["0.002", "0.005", "0.01"]:
        cells = []
        for seed in [1, 2, 3]:
            d = load(f"a-noise-ty{ty}-n{n}-s{seed}")
            cells.append(f"{d['steps']} ({d['fall_reason'].split(' exceeds')[0]})" if d["fell"] else "10000 (no fall)")
        print(f"| {ty} | {n} | " + "; ".join(cells) + " |")

print("\n(b)\n| t' (s) | steps | fell | max step length (m) | final step length / width (m) | clamped steps | measured v(k+1)/v(k) x, y | eigenvalues of the linearized map | closed form -sinh(w(T-t'))/sinh(wt') |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for t in ["0.10", "0.14", "0.16", "0.165", "0.17", "0.20", "0.25", "0.30"]:
    d = load(f"b-t{t}")
    sm = d["step_map"]
    ev = sorted(sm["eigenvalues"], key=lambda e: -abs(e[0]))
    ratio = ", ".join("%.4f" % r if r is not None else "-" for r in d["switch_velocity_ratio"])
    print(
        f"| {t} | {d['steps']} | {'yes' if d['fell'] else 'no'} | {d['max_step_length']:.3f} | {d['final_step_length']:.3f} / {d['final_step_width']:.3f} | {d['unreachable_steps']} | {ratio} | "
        + ", ".join("%.4f" % e[0] for e in ev[:2]) + ", " + ", ".join("%.1e" % abs(e[0]) for e in ev[2:])
        + " | " + ", ".join("%.4f" % v for v in sm["lipm_prediction"]) + " |"
    )

print("\n(c)\n| scenario | planner | steps | fell | reversal error p50 / p99 / max (m/s) | clamped steps | converged | final goal distance (m) | planner p50 / p99 (µs) |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for sc in ["c-waves", "c-waves-strong", "c-platform-diagonal"]:
    for p in ["bisection", "newton", "qp"]:
        d = load(f"{sc}-{p}")
        r = d["root_residual_abs"]
        t = d["planner_time_us"]
        print(f"| {sc} | {p} | {d['steps']} | {'yes' if d['fell'] else 'no'} | {r['p50']:.1e} / {r['p99']:.1e} / {r['max']:.1e} | {d['unreachable_steps']} | {d['converged_fraction']:.2f} | {d['final_goal_distance']:.2f} | {t['p50']:.0f} / {t['p99']:.0f} |")

d = load("d-platform")
print("\n(d)", json.dumps({k: d[k] for k in ["steps", "fell", "com_z", "max_step_length", "max_step_width", "final_com", "final_goal_distance", "root_residual_abs", "unreachable_steps"]}, indent=1))

print("\n(e)\n| planner | footstep (m) | residual x, y (m/s) | norm (m/s) | failure |")
print("| --- | --- | --- | --- | --- |")
for p in ["newton", "qp"]:
    d = load(f"e-unreachable-{p}")
    print(f"| {p} | {d['footstep'][0]:.5f}, {d['footstep'][1]:.5f} | {d['residual'][0]:.3e}, {d['residual'][1]:.6e} | {math.hypot(*d['residual']):.7f} | {d['failure']} |")
