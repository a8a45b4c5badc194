"""Side-by-side timing of the `wbic` controller's contact-force QPs: the
same QPs, dumped from a walk by `control/examples/qp_dump.rs`, solved by
Clarabel and by the dense active-set solver in Rust (the dump carries their
times), by Clarabel's Python package
with the same settings, and by `quadprog` (a dense Goldfarb-Idnani
active-set solver). Prints a markdown table of per-solve times and the
largest disagreement of each solution with Rust's.

Usage:
    cargo run --release -p pointfoot-control --example qp_dump -- /tmp/qps.jsonl 2000 40
    python bench/qp/compare.py /tmp/qps.jsonl [--repeats 20]

Needs numpy, scipy, clarabel and quadprog (PyPI).
"""

import argparse
import json
import statistics
import sys
import time

import clarabel
import numpy as np
import quadprog
from scipy import sparse


def load(path):
    out = []
    with open(path) as f:
        for line in f:
            d = json.loads(line)
            out.append(
                {
                    "P": np.array(d["P"], dtype=float),
                    "q": np.array(d["q"], dtype=float),
                    "A": np.array(d["A"], dtype=float),
                    "b": np.array(d["b"], dtype=float),
                    "meq": int(d["equalities"]),
                    "x": np.array(d["x"], dtype=float),
                    "phase": d["phase"],
                    "rust_ns": d["rust_ns"],
                    "rust_as_ns": d["rust_active_set_ns"],
                }
            )
    return out


def clarabel_settings():
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.presolve_enable = False
    s.equilibrate_enable = False
    s.max_iter = 50
    s.tol_gap_abs = 1e-10
    s.tol_gap_rel = 1e-10
    return s


def solve_clarabel(qp, repeats):
    P = sparse.csc_matrix(np.triu(qp["P"]))
    A = sparse.csc_matrix(qp["A"])
    cones = [clarabel.ZeroConeT(qp["meq"]), clarabel.NonnegativeConeT(len(qp["b"]) - qp["meq"])]
    times = []
    x = None
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        solver = clarabel.DefaultSolver(P, qp["q"], A, qp["b"], cones, clarabel_settings())
        sol = solver.solve()
        times.append(time.perf_counter_ns() - t0)
        x = np.array(sol.x)
    return statistics.median(times), x


def solve_quadprog(qp, repeats):
    # quadprog: min ½ xᵀGx − aᵀx  s.t.  Cᵀx ≥ b, the first meq as equalities.
    G = qp["P"]
    a = -qp["q"]
    C = -qp["A"].T.copy()
    b = -qp["b"]
    C[:, : qp["meq"]] *= -1.0
    b[: qp["meq"]] *= -1.0
    times = []
    x = None
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        x = quadprog.solve_qp(G, a, C, b, qp["meq"])[0]
        times.append(time.perf_counter_ns() - t0)
    return statistics.median(times), x


def quantiles(v):
    v = sorted(v)
    return v[len(v) // 2], v[min(len(v) - 1, int(0.99 * len(v)))]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dump")
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    qps = load(args.dump)
    rust, rust_as, py_cl, qpg, ratio = [], [], [], [], []
    err_cl, err_qp, active = 0.0, 0.0, 0
    for qp in qps:
        t_cl, x_cl = solve_clarabel(qp, args.repeats)
        t_qp, x_qp = solve_quadprog(qp, args.repeats)
        rust.append(qp["rust_ns"])
        rust_as.append(qp["rust_as_ns"])
        py_cl.append(t_cl)
        qpg.append(t_qp)
        ratio.append(t_cl / t_qp)
        err_cl = max(err_cl, float(np.max(np.abs(x_cl - qp["x"]))))
        err_qp = max(err_qp, float(np.max(np.abs(x_qp - qp["x"]))))
        slack = qp["b"][qp["meq"] :] - qp["A"][qp["meq"] :] @ x_qp
        active += int(np.any(slack < 1e-7))
    print(f"{len(qps)} QPs ({active} with an active inequality), {args.repeats} solves each\n")
    print("| solver | median µs | p99 µs |")
    print("|---|---:|---:|")
    rows = [
        ("Clarabel, Rust (data update and solve)", rust),
        ("dense active set, Rust (`wbic/active_set.rs`)", rust_as),
        ("Clarabel, Python", py_cl),
        ("quadprog, Python", qpg),
    ]
    for name, v in rows:
        m, p = quantiles(v)
        print(f"| {name} | {m / 1e3:.1f} | {p / 1e3:.1f} |")
    m, p = quantiles(ratio)
    print(f"\nper-solve ratio Clarabel (Python) / quadprog: median {m:.1f}, p99 {p:.1f}")
    m, p = quantiles([r / q for r, q in zip(rust, qpg)])
    print(f"per-solve ratio Clarabel (Rust) / quadprog (Python): median {m:.1f}, p99 {p:.1f}")
    m, p = quantiles([r / a for r, a in zip(rust, rust_as)])
    print(f"per-solve ratio Clarabel (Rust) / active set (Rust): median {m:.1f}, p99 {p:.1f}")
    print(f"largest |x − x_walk| (scaled units; x_walk from the controller's solver): Clarabel Python {err_cl:.2e}, quadprog {err_qp:.2e}")


if __name__ == "__main__":
    sys.exit(main())
