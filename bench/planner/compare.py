"""Side-by-side timing of the `newton` planner: `pointfoot plan --repeat`
(Rust) against a Python reference of the same algorithm (numpy RK4 +
central-difference Newton with a backtracking line search and the same
Jacobian reuse rule), on the same requests, in the same run. Prints a markdown table with the ratio.

Usage: POINTFOOT_BIN=target/release/pointfoot python bench/planner/compare.py [--rust-runs N] [--py-runs N] [--batched]
Needs numpy and scipy only.

`--batched` also times a second numpy variant that, like the Rust planner,
integrates F at the start and the four central-difference trajectories as
one (5, 4) array in lockstep (same footstep; a sensitivity figure for the
ratio, not the reference of the table).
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


# ---- Batched variant: trajectories as rows of one array, in lockstep ----


def surface_rows(spec):
    """The surface of `spec` evaluated on arrays of x and y (numpy ufuncs)."""
    kind, p = spec["kind"], spec.get("params") or {}
    z0 = p.get("z0", 0.85)
    if kind == "flat":
        return lambda x, y: (np.full_like(x, z0),) + (np.zeros_like(x),) * 5
    if kind == "plane":
        a, b = p.get("slope_x", 0.0), p.get("slope_y", 0.0)
        return lambda x, y: (z0 + a * x + b * y, np.full_like(x, a), np.full_like(x, b)) + (np.zeros_like(x),) * 3
    if kind == "waves":
        amp, kx, ky = p.get("amplitude", 0.03), p.get("kx", 3.0), p.get("ky", 3.0)
        fx, fy = p.get("phase_x", 0.0), p.get("phase_y", 1.0)

        def waves(x, y):
            sa, ca, sb, cb = np.sin(kx * x + fx), np.cos(kx * x + fx), np.sin(ky * y + fy), np.cos(ky * y + fy)
            return (z0 + amp * sa * sb, amp * kx * ca * sb, amp * ky * sa * cb,
                    -amp * kx * kx * sa * sb, amp * kx * ky * ca * cb, -amp * ky * ky * sa * sb)

        return waves
    if kind == "platform":
        rise = p.get("rise", 0.07)
        d = np.array(p.get("direction", [1.0, 0.0]), dtype=float)
        d = d / np.linalg.norm(d)
        start, ramp, top = p.get("start", 0.5), p.get("ramp", 0.3), p.get("top", 0.6)
        k = math.pi / ramp

        def platform(x, y):
            s = d[0] * x + d[1] * y
            up, on_top = s < start + ramp, s <= start + ramp + top
            u = np.where(up, k * (s - start), k * (s - start - ramp - top))
            sn, cs = np.sin(u), np.cos(u)
            sign = np.where(up, 1.0, -1.0)
            f = np.where(up, rise * (1 - cs) / 2, np.where(on_top, rise, rise * (1 + cs) / 2))
            f1 = np.where(on_top & ~up, 0.0, sign * rise * k * sn / 2)
            f2 = np.where(on_top & ~up, 0.0, sign * rise * k * k * cs / 2)
            outside = (s <= start) | (s >= start + 2 * ramp + top)
            f, f1, f2 = np.where(outside, 0.0, f), np.where(outside, 0.0, f1), np.where(outside, 0.0, f2)
            return z0 + f, f1 * d[0], f1 * d[1], f2 * d[0] ** 2, f2 * d[0] * d[1], f2 * d[1] ** 2

        return platform
    raise ValueError(kind)


def deriv_rows(surf, feet, s):
    h, hx, hy, hxx, hxy, hyy = surf(s[:, 0], s[:, 2])
    dx, dy = s[:, 0] - feet[:, 0], s[:, 2] - feet[:, 1]
    den = h - feet[:, 2] - hx * dx - hy * dy
    if np.any(den <= 1e-6):
        raise ArithmeticError("infeasible")
    lam = (G + hxx * s[:, 1] ** 2 + 2 * hxy * s[:, 1] * s[:, 3] + hyy * s[:, 3] ** 2) / den
    return np.stack([s[:, 1], lam * dx, s[:, 3], lam * dy], axis=1)


def rk4_rows(surf, feet, s, duration):
    if duration <= 0:
        return s
    n = max(1, math.ceil(duration / DT - 1e-9))
    h = duration / n
    for _ in range(n):
        k1 = deriv_rows(surf, feet, s)
        k2 = deriv_rows(surf, feet, s + 0.5 * h * k1)
        k3 = deriv_rows(surf, feet, s + 0.5 * h * k2)
        k4 = deriv_rows(surf, feet, s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


def residual_rows(surf, switch, points, trev):
    feet = np.column_stack([points, np.zeros(len(points))])
    tx, ty = trev
    first, second = min(tx, ty), max(tx, ty)
    a = rk4_rows(surf, feet, np.tile(switch, (len(points), 1)), first)
    b = rk4_rows(surf, feet, a, second - first)
    return np.column_stack([a[:, 1], b[:, 3]]) if tx <= ty else np.column_stack([b[:, 1], a[:, 3]])


def newton_plan_batched(spec, req):
    """newton_plan with F and the Jacobian at the start in one lockstep batch."""
    surf, rows = surface(spec), surface_rows(spec)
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
    stencil = np.array([[0, 0], [FD, 0], [-FD, 0], [0, FD], [0, -FD]])
    f = residual_rows(rows, switch, p + stencil, trev)
    r, first_j = f[0], np.column_stack([(f[1] - f[2]) / (2 * FD), (f[3] - f[4]) / (2 * FD)])
    it, reuse = 0, None
    while np.max(np.abs(r)) > TOL and it < 50:
        fresh = reuse is None
        if reuse is not None:
            J, reuse = reuse, None
        elif first_j is not None:
            J, first_j = first_j, None
        else:
            f = residual_rows(rows, switch, p + stencil[1:], trev)
            J = np.column_stack([(f[0] - f[1]) / (2 * FD), (f[2] - f[3]) / (2 * FD)])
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
        if accepted == 0 and np.linalg.norm(r) <= 0.1 * norm:
            reuse = J
    return p, it


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rust-runs", type=int, default=2000)
    ap.add_argument("--py-runs", type=int, default=20)
    ap.add_argument("--batched", action="store_true", help="also time the lockstep-batched numpy variant")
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
        extra = ""
        if args.batched:
            bt = []
            for _ in range(args.py_runs):
                t = time.perf_counter()
                pb, _ = newton_plan_batched(spec, req)
                bt.append((time.perf_counter() - t) * 1e6)
            bmed = statistics.median(bt)
            bagree = max(abs(pb[0] - rust["footstep"][0]), abs(pb[1] - rust["footstep"][1]))
            extra = f" {bmed:.0f} | {bmed / tm['median_us']:.0f}x | {bagree:.1e} |"
        rows.append((name, tm["median_us"], tm["p99_us"], py_med, py_med / tm["median_us"], rust["iterations"], it, agree, extra))
    print(f"newton, dt = {DT} s, tolerance = {TOL} m/s; Rust {args.rust_runs} runs, Python {args.py_runs} runs\n")
    head = "| surface | Rust median (µs) | Rust p99 (µs) | Python median (µs) | ratio | iterations Rust / Python | footstep difference (m) |"
    rule = "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"
    if args.batched:
        head += " batched numpy median (µs) | ratio | footstep difference (m) |"
        rule += " ---: | ---: | ---: |"
    print(head)
    print(rule)
    for r in rows:
        print(f"| {r[0]} | {r[1]:.1f} | {r[2]:.1f} | {r[3]:.0f} | {r[4]:.0f}x | {r[5]} / {r[6]} | {r[7]:.1e} |{r[8]}")


if __name__ == "__main__":
    main()
