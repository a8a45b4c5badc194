"""Cross-check `pointfoot dynamics` against Pinocchio (PyPI `pin`).

For each URDF: random states (q, v, a, tau), every output of `pointfoot
dynamics` compared with Pinocchio's. The error of an output is
max|ours - pin| / max(|pin|_inf, 1): relative for outputs of size ≥ 1,
absolute below. It must be ≤ 1e-9 everywhere.

Usage: pinocchio_check.py --bin target/debug/pointfoot [--states 200] [--urdf FILE ...] [--random N]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import pinocchio as pin

sys.path.insert(0, os.path.dirname(__file__))
from urdf_gen import random_urdf  # noqa: E402

TOL = 1e-9
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def describe(binary, urdf):
    out = subprocess.run([binary, "dynamics", "--urdf", urdf, "--describe"], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def ours_to_pin_q(model, desc, q):
    """Our q (one angle per continuous joint) → Pinocchio's (cos, sin)."""
    out = np.zeros(model.nq)
    for j in desc["joints"]:
        jid = model.getJointId(j["name"])
        iq = model.idx_qs[jid]
        ours = q[j["idx_q"]: j["idx_q"] + j["nq"]]
        if model.nqs[jid] == 2 and j["nq"] == 1:
            out[iq: iq + 2] = [np.cos(ours[0]), np.sin(ours[0])]
        else:
            out[iq: iq + model.nqs[jid]] = ours
    return out


def random_states(model, desc, rng, n):
    states = []
    for _ in range(n):
        q = np.zeros(desc["nq"])
        for j in desc["joints"]:
            i = j["idx_q"]
            if j["type"] == "free_flyer":
                q[i: i + 3] = rng.uniform(-1, 1, 3)
                quat = rng.normal(size=4)
                q[i + 3: i + 7] = quat / np.linalg.norm(quat)
            else:
                q[i] = rng.uniform(-np.pi, np.pi)
        states.append({
            "q": q.tolist(),
            "v": rng.uniform(-2, 2, desc["nv"]).tolist(),
            "a": rng.uniform(-5, 5, desc["nv"]).tolist(),
            "tau": rng.uniform(-20, 20, desc["nv"]).tolist(),
        })
    return states


def err(ours, ref):
    ours, ref = np.asarray(ours, float), np.asarray(ref, float)
    assert ours.shape == ref.shape, (ours.shape, ref.shape)
    return float(np.max(np.abs(ours - ref)) / max(np.max(np.abs(ref)), 1.0))


def check(binary, urdf_path, n_states, seed):
    model = pin.buildModelFromUrdf(urdf_path, pin.JointModelFreeFlyer())
    data = model.createData()
    desc = describe(binary, urdf_path)
    # Same joint order as Pinocchio's loader.
    assert desc["joint_names"] == list(model.names)[1:], (desc["joint_names"], list(model.names))
    assert desc["nv"] == model.nv
    assert abs(desc["total_mass"] - sum(i.mass for i in model.inertias)) <= 1e-12 * desc["total_mass"]
    frames = [f.name for f in model.frames if f.name != "universe"]
    rng = np.random.default_rng(seed)
    states = random_states(model, desc, rng, n_states)
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as fh:
        json.dump(states, fh)
        states_path = fh.name
    out = subprocess.run(
        [binary, "dynamics", "--urdf", urdf_path, "--frames", ",".join(frames), "--states", states_path],
        check=True, capture_output=True, text=True)
    os.unlink(states_path)
    lines = out.stdout.strip().splitlines()
    assert len(lines) == n_states
    worst = {}

    def record(key, e):
        worst[key] = max(worst.get(key, 0.0), e)

    for state, line in zip(states, lines):
        r = json.loads(line)
        q = ours_to_pin_q(model, desc, np.array(state["q"]))
        v, a, tau = (np.array(state[k]) for k in ("v", "a", "tau"))
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        record("mass_matrix", err(r["mass_matrix"], M))
        record("nonlinear_effects", err(r["nonlinear_effects"], pin.nonLinearEffects(model, data, q, v)))
        record("gravity", err(r["gravity"], pin.computeGeneralizedGravity(model, data, q)))
        record("rnea", err(r["rnea"], pin.rnea(model, data, q, v, a)))
        record("aba", err(r["aba"], pin.aba(model, data, q, v, tau)))
        record("com", err(r["com"], pin.centerOfMass(model, data, q, v)))
        record("com_velocity", err(r["com_velocity"], data.vcom[0]))
        record("com_jacobian", err(r["com_jacobian"], pin.jacobianCenterOfMass(model, data, q)))
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for name in frames:
            fid = model.getFrameId(name)
            got = r["frames"][name]
            record("frame.position", err(got["position"], data.oMf[fid].translation))
            record("frame.rotation", err(got["rotation"], data.oMf[fid].rotation))
            record("frame.jacobian", err(got["jacobian"], pin.getFrameJacobian(model, data, fid, LWA)))
            record("frame.velocity", err(got["velocity"], pin.getFrameVelocity(model, data, fid, LWA).vector))
            record("frame.acceleration_bias",
                   err(got["acceleration_bias"], pin.getFrameClassicalAcceleration(model, data, fid, LWA).vector))
    return worst


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--bin", default=os.environ.get("POINTFOOT_BIN", "target/debug/pointfoot"))
    ap.add_argument("--urdf", action="append", default=[])
    ap.add_argument("--random", type=int, default=0, help="also check N generated random trees")
    ap.add_argument("--states", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    urdfs = list(args.urdf)
    tmp = tempfile.mkdtemp()
    for k in range(args.random):
        path = os.path.join(tmp, f"random_tree_{k}.urdf")
        with open(path, "w") as fh:
            fh.write(random_urdf(1000 + k, n_links=8 + k % 8))
        urdfs.append(path)
    failed = False
    for k, urdf in enumerate(urdfs):
        worst = check(args.bin, urdf, args.states, args.seed + k)
        bad = {key: e for key, e in worst.items() if not e <= TOL}
        status = "FAIL" if bad else "ok"
        failed |= bool(bad)
        print(f"{status} {os.path.basename(urdf)} ({args.states} states): worst " +
              ", ".join(f"{key} {e:.1e}" for key, e in sorted(worst.items())))
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
