"""Real-time factor of the bridge's physics + SEAs (no Zenoh) side by side
with MuJoCo's mj_step on the same robot, step and contact count, in one run.

Both: Hume (URDF), dt = 1e-4 s (10 kHz), two point feet on a ground plane,
joints held at the standing pose (ours: the SEA loop with joint PD; MuJoCo:
position servos inside mj_step), one thread.

Usage: bench.py [--seconds 10] [--example PATH]
  --example: the built `realtime_factor` example (default: cargo builds it in release).
"""

import argparse
import json
import os
import subprocess
import sys
import time

import mujoco
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "tests", "crosscheck"))
from mujoco_check import urdf_to_mjcf  # noqa: E402

URDF = os.path.join(ROOT, "deploy", "robots", "hume", "hume.urdf")
NOMINAL = {"r_abduction": 0.0, "r_hip": -0.436, "r_knee": 0.96, "l_abduction": 0.0, "l_hip": -0.436, "l_knee": 0.96}


def ours(seconds, example):
    if example is None:
        subprocess.run(["cargo", "build", "--release", "-q", "-p", "pointfoot-bridge", "--example", "realtime_factor"],
                       cwd=ROOT, check=True)
        example = os.path.join(ROOT, "target", "release", "examples", "realtime_factor")
    out = subprocess.run([example, str(seconds)], check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def theirs(seconds, dt=1e-4):
    m = mujoco.MjModel.from_xml_string(urdf_to_mjcf(URDF, dt, "Euler", feet=["r_foot", "l_foot"], foot_radius=0.025,
                                                    actuated=NOMINAL))
    d = mujoco.MjData(m)
    d.qpos[2] = 0.82
    for i, (j, q) in enumerate(NOMINAL.items()):
        d.qpos[m.joint(j).qposadr[0]] = q
        d.ctrl[i] = q
    steps = int(round(seconds / dt))
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    wall = time.perf_counter() - t0
    return {"steps": steps, "wall_s": wall, "us_per_step": wall / steps * 1e6, "realtime_factor": seconds / wall,
            "contacts_at_end": int(d.ncon)}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--example", default=None)
    args = ap.parse_args()
    a = ours(args.seconds, args.example)
    b = theirs(args.seconds)
    print(f"{'':28} {'pointfoot bridge':>18} {'MuJoCo mj_step':>16}")
    print(f"{'simulated time, s':28} {args.seconds:>18.1f} {args.seconds:>16.1f}")
    print(f"{'steps (dt = 1e-4 s)':28} {a['steps']:>18d} {b['steps']:>16d}")
    print(f"{'µs per step':28} {a['us_per_step']:>18.2f} {b['us_per_step']:>16.2f}")
    print(f"{'real-time factor':28} {a['realtime_factor']:>18.1f} {b['realtime_factor']:>16.1f}")
    print(f"{'speed vs MuJoCo':28} {b['us_per_step'] / a['us_per_step']:>17.2f}x {1.0:>15.2f}x")


if __name__ == "__main__":
    main()
