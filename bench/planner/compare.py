"""Side-by-side timing of the `newton` planner: `pointfoot plan --repeat`
(Rust) against a Python reference of the same algorithm (numpy RK4 +
central-difference Newton with a backtracking line search and the same
Jacobian reuse rule), on the same requests, in the same run. Prints a markdown table with the ratio.

Usage: POINTFOOT_BIN=target/release/pointfoot python bench/planner/compare.py [--rust-runs N] [--py-runs N]
Needs numpy and scipy only.
"""

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "python"))
from pip_reference import G, surface  # noqa: E402

BIN = os.environ.get("POINTFOOT_BIN", str(ROOT / "target" / "release" / "pointfoot"))

SURFACES = {
    "flat": {"kind": "flat", "params": {"z0": 0.85}},
    "plane": {"kind": "plane", "params": {"slope_x": 0.1, "slope_y": -0.05}},
    "platform": {"kind": "platform", "params": {"direction": [1.0, 0.0], "start": 0.0, "ramp": 0.3, "top": 0.6}},
    "waves": {"kind": "waves", "params": {"amplitude": 0.03, "kx": 3.0, "ky": 3.0, "phase_y": 1.0}},
}

DT, TOL, FD, MAX_STEP = 0.005, 1e-8, 1e-6, 0.5


def request(spec):
    return {
        "surface": spec,
        "planner": {"kind": "newton", "params": {"dt": DT, "tolerance": TOL}},
        "state": {"x": 0.02, "xd": 0.35, "y": -0.04, "yd": 0.18},
        "stance": [0.0, -0.1, 0.0],
        "time_to_switch": 0.12,
        "t_reversal": [0.2, 0.17],
        "swing_side": "left",
    }


# ---- Python reference: the same algorithm as plugins/src/planner/newton.rs ----


def deriv(surf, foot, s):
    h, hx, hy, hxx, hxy, hyy = surf(s[0], s[2])
    dx, dy = s[0] - foot[0], s[2] - foot[1]
    den = h - foot[2] - hx * dx - hy * dy
    if den <= 1e-6:
        raise ArithmeticError("infeasible")
    lam = (G + hxx * s[1] ** 2 + 2 * hxy * s[1] * s[3] + hyy * s[3] ** 2) / den
    return np.array([s[1], lam * dx, s[3], lam * dy])


def rk4(surf, foot, s, duration):
    if duration <= 0:
        return s
    n = max(1, math.ceil(duration / DT - 1e-9))
    h = duration / n
    for _ in range(n):
        k1 = deriv(surf, foot, s)
        k2 = deriv(surf, foot, s + 0.5 * h * k1)
        k3 = deriv(surf, foot, s + 0.5 * h * k2)
        k4 = deriv(surf, foot, s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


def residual(surf, switch, p, trev):
    foot = np.array([p[0], p[1], 0.0])
    tx, ty = trev
    first, second = min(tx, ty), max(tx, ty)
    a = rk4(surf, foot, switch, first)
    b = rk4(surf, foot, a, second - first)
    return np.array([a[1], b[3]]) if tx <= ty else np.array([b[1], a[3]])


def newton_plan(spec, req):
    surf = surface(spec)
    s = req["state"]
    now = np.array([s["x"], s["xd"], s["y"], s["yd"]])
    switch = rk4(surf, np.array(req["stance"], dtype=float), now, req["time_to_switch"])
    trev = req["t_reversal"]
    p = np.array([switch[0], switch[2]])
    for _ in range(12):
        w = math.sqrt(G / surf(p[0], p[1])[0])
        nxt = np.array([switch[0] + switch[1] / (w * math.tanh(w * trev[0])), switch[2] + switch[3] / (w * math.tanh(w * trev[1]))])
        change = np.max(np.abs(nxt - p))
        p = nxt
        if change < 1e-13:
            break
    r = residual(surf, switch, p, trev)
    it = 0
    reuse = None
    while np.max(np.abs(r)) > TOL and it < 50:
        fresh = reuse is None
        if fresh:
            J = np.empty((2, 2))
            for c in range(2):
                e = np.zeros(2)
                e[c] = FD
                J[:, c] = (residual(surf, switch, p + e, trev) - residual(surf, switch, p - e, trev)) / (2 * FD)
        else:
            J, reuse = reuse, None
        d = -np.linalg.solve(J, r)
        big = np.max(np.abs(d))
        if big > MAX_STEP:
            d *= MAX_STEP / big
        it += 1
        alpha, norm = 1.0, np.linalg.norm(r)
        accepted = None
        for halvings in range(21):
            rt = residual(surf, switch, p + alpha * d, trev)
            if np.linalg.norm(rt) < (1 - 1e-4 * alpha) * norm:
                p, r, accepted = p + alpha * d, rt, halvings
                break
            alpha *= 0.5
        if accepted is None:
            if fresh:
                break
            continue
        # Keep the Jacobian while Newton contracts fast (as newton.rs does).
        if accepted == 0 and np.linalg.norm(r) <= 0.1 * norm:
            reuse = J
    return p, it


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rust-runs", type=int, default=2000)
    ap.add_argument("--py-runs", type=int, default=20)
    args = ap.parse_args()
    rows = []
    for name, spec in SURFACES.items():
        req = request(spec)
        out = subprocess.run([BIN, "plan", "-", "--repeat", str(args.rust_runs)], input=json.dumps(req), capture_output=True, text=True)
        if out.returncode != 0:
            sys.exit(out.stderr)
        rust = json.loads(out.stdout)
        times = []
        for _ in range(args.py_runs):
            t = time.perf_counter()
            p, it = newton_plan(spec, req)
            times.append((time.perf_counter() - t) * 1e6)
        py_med = statistics.median(times)
        agree = max(abs(p[0] - rust["footstep"][0]), abs(p[1] - rust["footstep"][1]))
        tm = rust["timing"]
        rows.append((name, tm["median_us"], tm["p99_us"], py_med, py_med / tm["median_us"], rust["iterations"], it, agree))
    print(f"newton, dt = {DT} s, tolerance = {TOL} m/s; Rust {args.rust_runs} runs, Python {args.py_runs} runs\n")
    print("| surface | Rust median (µs) | Rust p99 (µs) | Python median (µs) | ratio | iterations Rust / Python | footstep difference (m) |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        print(f"| {r[0]} | {r[1]:.1f} | {r[2]:.1f} | {r[3]:.0f} | {r[4]:.0f}x | {r[5]} / {r[6]} | {r[7]:.1e} |")


if __name__ == "__main__":
    main()
