#!/usr/bin/env python3
"""Fleet scale benchmark: simulated Hume robots walking in lockstep on a
thread, controller and embedded physics included, as the number of robots
one thread ticks in turn grows (bench/README.md, "Fleet").

    python3 bench/fleet/run.py [--robots 1,2,4,8,16,32,64] [--jobs 1]
        [--duration 20] [--bin target/release/pointfoot]

Each row is one `pointfoot fleet bench/fleet/flat.toml` with N robots
(seeds 1..N) spread over --jobs threads, each thread ticking its robots in
turn, a control period each per round. Per core = per thread: run it with
--jobs at most the machine's cores.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default="1,2,4,8,16,32,64")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--duration", type=float, default=20.0, help="robot time walked, s")
    ap.add_argument("--bin", default="target/release/pointfoot")
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in [int(x) for x in a.robots.split(",")]:
            jobs = min(a.jobs, n)
            report = os.path.join(tmp, f"report-{n}.json")
            cmd = [
                a.bin, "fleet", os.path.join(HERE, "flat.toml"),
                "--jobs", str(jobs), "--batch", str(math.ceil(n / jobs)),
                "--seeds", f"1..{n}", "--set", f"duration={a.duration}", "--report", report,
            ]
            out = subprocess.run(cmd, check=True, capture_output=True, text=True)
            runs = [json.loads(line) for line in out.stdout.splitlines() if line.strip()]
            falls = sum(1 for r in runs if r.get("summary", {}).get("fell"))
            errors = sum(1 for r in runs if "error" in r)
            r = json.load(open(report))
            ticks = r["robot_s"] * 1000.0
            us_per_tick = r["wall_s"] * jobs * 1e6 / ticks
            rows.append(dict(
                robots=n, threads=jobs, wall_s=r["wall_s"], robot_s=r["robot_s"], steps=r["steps"],
                us_per_robot_tick=us_per_tick, robots_per_core=r["real_time_per_thread"],
                steps_per_s_per_core=r["steps"] / (r["wall_s"] * jobs), falls=falls, errors=errors,
            ))
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    base = rows[0]["us_per_robot_tick"]
    print("| robots | threads | wall (s) | robot time (s) | µs per robot-tick | cost per robot vs 1 | robots per core at real time | steps/s per core | falls |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['robots']} | {r['threads']} | {r['wall_s']:.1f} | {r['robot_s']:.0f} | {r['us_per_robot_tick']:.1f} | "
              f"{r['us_per_robot_tick'] / base:.2f} | {r['robots_per_core']:.1f} | {r['steps_per_s_per_core']:.0f} | {r['falls']} |")


if __name__ == "__main__":
    main()
