#!/usr/bin/env python3
"""Push survival at random points of a step (docs/walking.md, "Pushes").

For each direction (+x, -x, +y, -y) and impulse (N*s, over 0.1 s on the
base), 20 pushes at points of step 10 drawn uniformly over the step's
nominal time (seeded), each in its own 30-step walk in place (seed = trial
number). A push survives when the walk finishes without a fall.

    python3 docs/walking/push_sweep.py 1,1.5,2,3,4,5,6,8 [--jobs N] [--bin target/release/pointfoot]
        [--gait 'step_time_scale = [0.7, 1.3]'] [--directions +x,-y]

--gait adds lines to every walk's [gait] table, to compare options.
"""
import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

PHASES = [("dual_support", 0.02), ("support_to_lift", 0.03), ("lift", 0.15), ("land", 0.18), ("land_to_support", 0.03)]
DIRECTIONS = {"+x": (1, 0), "-x": (-1, 0), "+y": (0, 1), "-y": (0, -1)}
DURATION = 0.1


def random_points(n, seed=11):
    rng = random.Random(seed)
    total = sum(d for _, d in PHASES)
    points = []
    for _ in range(n):
        u, start = rng.random() * total, 0.0
        for phase, d in PHASES:
            if u < start + d:
                points.append((phase, (u - start) / d))
                break
            start += d
    return points


def progress(done: int, total: int, started: float) -> None:
    """A progress line with rate and ETA on a terminal; nothing otherwise."""
    if not sys.stderr.isatty():
        return
    rate = done / max(time.monotonic() - started, 1e-9)
    eta = (total - done) / rate if rate > 0 else float("inf")
    bar = "=" * (30 * done // total)
    print(f"\r[{bar:<30}] {done}/{total} walks ({rate:.2f}/s, ETA {eta:.0f} s)", end="", file=sys.stderr, flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("impulses", help="comma-separated impulses, N*s")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--bin", default="target/release/pointfoot")
    ap.add_argument("--gait", default="", help="TOML lines for [gait], ';'-separated")
    ap.add_argument("--directions", default=",".join(DIRECTIONS), help="comma-separated, of +x,-x,+y,-y")
    a = ap.parse_args()
    impulses = [float(x) for x in a.impulses.split(",")]
    directions = {d: DIRECTIONS[d] for d in a.directions.split(",")}
    gait = "[gait]\n" + "".join(line.strip() + "\n" for line in a.gait.split(";") if line.strip())
    points = random_points(20)
    tmp = tempfile.mkdtemp(prefix="push-sweep-")

    def run(job):
        name, (dx, dy), impulse, k, (phase, at) = job
        force = impulse / DURATION
        path = os.path.join(tmp, f"{name}_{impulse}_{k}.toml")
        with open(path, "w") as f:
            f.write(
                f'steps = 30\nseed = {k + 1}\n[goal]\npoint = [0.0, 0.0]\n[[push]]\nphase = "{phase}"\n'
                f"step = 10\nat = {at:.4f}\nforce = [{force * dx}, {force * dy}, 0.0]\nduration = {DURATION}\n"
                + gait
            )
        out = subprocess.run([a.bin, "walk", path], capture_output=True, text=True, check=True).stdout
        s = json.loads(out)
        return name, impulse, not s["fell"] and s["pushes"][0]["survived"]

    jobs = [(n, d, j, k, p) for n, d in directions.items() for j in impulses for k, p in enumerate(points)]
    results = []
    started = time.monotonic()
    with ThreadPoolExecutor(a.jobs) as ex:
        for r in ex.map(run, jobs):
            results.append(r)
            progress(len(results), len(jobs), started)
    if sys.stderr.isatty():
        print(file=sys.stderr)
    for name in directions:
        row = [f"{j}: {sum(1 for r in results if r[0] == name and r[1] == j and r[2])}/20" for j in impulses]
        print(name, "  ".join(row))


if __name__ == "__main__":
    main()
