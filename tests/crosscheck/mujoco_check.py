"""Cross-check `pointfoot simulate` against MuJoCo (PyPI `mujoco`) on the
passive free-floating robot: no ground, zero torques, random initial
velocities, 0.5 s at dt = 1e-4.

The URDF is converted to MJCF here (free joint on the root, hinge/slide
joints, inertials copied, no geoms, contacts, armature, damping or limits),
so both simulators integrate exactly the same multibody. Two comparisons:

* RK4 against MuJoCo's RK4: both fourth order, so the trajectories must agree
  to TOL_RK4 (1e-6 in positions and angles, 1e-5 in velocities). The
  residual is the two schemes' different treatment of the free-joint
  rotation inside the stages (ours: SE(3) exponential of the body twist;
  MuJoCo: quaternion and world-frame position separately), O(dt^4).
* Semi-implicit Euler against MuJoCo's Euler (also semi-implicit): both
  first order but with different base updates (SE(3) exponential vs
  separate position/quaternion), so they differ by O(dt) ≈ 1e-4 · |ω||v| · T;
  each is ~2.5e-4 (positions) / ~5e-4 (velocities) from the RK4 reference
  (printed), so TOL_EULER is 1e-3 and 5e-3: about four times each scheme's
  own first-order error.

Usage: mujoco_check.py [--bin target/debug/pointfoot] [--urdf FILE ...] [--trials 3]
Exits non-zero on failure.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
TOL_RK4 = (1e-6, 1e-5)
TOL_EULER = (1e-3, 5e-3)


def rpy_to_quat(rpy):
    r, p, y = rpy
    cr, sr = math.cos(r / 2), math.sin(r / 2)
    cp, sp = math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


def floats(s, n, default=0.0):
    return [float(x) for x in s.split()] if s else [default] * n


def origin(el):
    o = el.find("origin") if el is not None else None
    if o is None:
        return [0.0] * 3, [0.0] * 3
    return floats(o.get("xyz"), 3), floats(o.get("rpy"), 3)


def urdf_to_mjcf(urdf_path, dt, integrator, feet=None, foot_radius=0.0, actuated=None):
    """MJCF of a URDF. With `feet`, those links get spheres and a ground plane
    with contacts; with `actuated` ({joint: target}), position servos (kp 300, kv 8)."""
    feet = feet or []
    tree = ET.parse(urdf_path).getroot()
    links = {l.get("name"): l for l in tree.findall("link")}
    joints = tree.findall("joint")
    children = {}
    child_links = set()
    for j in joints:
        children.setdefault(j.find("parent").get("link"), []).append(j)
        child_links.add(j.find("child").get("link"))
    root = next(n for n in links if n not in child_links)

    def inertial(link):
        i = link.find("inertial")
        if i is None:
            return ""
        xyz, rpy = origin(i)
        m = float(i.find("mass").get("value"))
        t = i.find("inertia")
        g = lambda k: float(t.get(k, "0"))
        if m <= 0:
            return ""
        w, x, y, z = rpy_to_quat(rpy)
        R = quat_xyzw_to_R([x, y, z, w])
        I = np.array([[g("ixx"), g("ixy"), g("ixz")], [g("ixy"), g("iyy"), g("iyz")], [g("ixz"), g("iyz"), g("izz")]])
        I = R @ I @ R.T  # MJCF takes either a frame or a full tensor, not both
        return (f'<inertial pos="{xyz[0]} {xyz[1]} {xyz[2]}" mass="{m}" '
                f'fullinertia="{float(I[0,0])!r} {float(I[1,1])!r} {float(I[2,2])!r} {float(I[0,1])!r} {float(I[0,2])!r} {float(I[1,2])!r}"/>')

    def body(name, joint_xml, pos, quat):
        parts = [f'<body name="{name}" pos="{pos[0]} {pos[1]} {pos[2]}" quat="{quat[0]} {quat[1]} {quat[2]} {quat[3]}">',
                 joint_xml, inertial(links[name])]
        for j in children.get(name, []):
            child = j.find("child").get("link")
            xyz, rpy = origin(j)
            kind = j.get("type")
            axis = floats(j.find("axis").get("xyz") if j.find("axis") is not None else None, 3, 0.0)
            if j.find("axis") is None:
                axis = [1.0, 0.0, 0.0]
            jn = j.get("name")
            if kind in ("revolute", "continuous"):
                jx = f'<joint name="{jn}" type="hinge" axis="{axis[0]} {axis[1]} {axis[2]}" limited="false"/>'
            elif kind == "prismatic":
                jx = f'<joint name="{jn}" type="slide" axis="{axis[0]} {axis[1]} {axis[2]}" limited="false"/>'
            else:
                jx = ""
            if child in feet:
                parts.append(f'<body name="{child}" pos="{xyz[0]} {xyz[1]} {xyz[2]}"><geom type="sphere" size="{max(foot_radius, 1e-3)}" mass="0"/></body>')
                continue
            if not jx and links[child].find("inertial") is None and child not in children:
                continue  # massless fixed leaf (a frame): nothing to simulate
            parts.append(body(child, jx, xyz, rpy_to_quat(rpy)))
        parts.append("</body>")
        return "\n".join(parts)

    servos = ""
    if actuated:
        servos = "<actuator>" + "".join(f'<position joint="{j}" kp="300" kv="8"/>' for j in actuated) + "</actuator>"
    return f"""<mujoco model="check">
  <compiler angle="radian" inertiafromgeom="false" autolimits="false"/>
  <option timestep="{dt}" gravity="0 0 -9.81" integrator="{integrator}">
    {'' if feet else '<flag contact="disable" constraint="disable" energy="enable"/>'}
  </option>
  <default><joint armature="0" damping="0" frictionloss="0"/></default>
  <worldbody>
    {'<geom type="plane" size="5 5 0.1"/>' if feet else ''}
    {body(root, '<freejoint name="root"/>', [0, 0, 0], [1, 0, 0, 0])}
  </worldbody>
  {servos}
</mujoco>"""


def describe(binary, urdf):
    out = subprocess.run([binary, "dynamics", "--urdf", urdf, "--describe"], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def quat_xyzw_to_R(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def rotation_angle(qa, qb):
    """Angle of the rotation between two xyzw quaternions."""
    # atan2 form: acos(|qa·qb|) loses half the digits near zero.
    xa, ya, za, wa = qa
    xb, yb, zb, wb = qb
    w = wa * wb + xa * xb + ya * yb + za * zb
    vec = np.array([wa * xb - xa * wb - ya * zb + za * yb,
                    wa * yb - ya * wb - za * xb + xa * zb,
                    wa * zb - za * wb - xa * yb + ya * xb])
    return 2.0 * math.atan2(float(np.linalg.norm(vec)), abs(w))


def run_ours(binary, urdf, q, v, duration, dt, integrator, rate):
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump({"q": q.tolist(), "v": v.tolist()}, f)
        path = f.name
    try:
        out = subprocess.run([binary, "simulate", "--urdf", urdf, "--initial", path, "--duration", str(duration),
                              "--dt", str(dt), "--no-ground", "--ideal-actuators", "--rate", str(rate),
                              "--integrator", integrator], check=True, capture_output=True, text=True)
    finally:
        os.unlink(path)
    return [json.loads(line) for line in out.stdout.splitlines()]


def run_mujoco(mjcf, desc, q, v, duration, dt, rate):
    m = mujoco.MjModel.from_xml_string(mjcf)
    d = mujoco.MjData(m)
    d.qpos[:3] = q[:3]
    d.qpos[3:7] = [q[6], q[3], q[4], q[5]]
    R = quat_xyzw_to_R(q[3:7])
    d.qvel[:3] = R @ v[:3]
    d.qvel[3:6] = v[3:6]
    joints = [j for j in desc["joints"] if j["type"] != "free_flyer"]
    for j in joints:
        mj = m.joint(j["name"])
        d.qpos[mj.qposadr[0]] = q[j["idx_q"]]
        d.qvel[mj.dofadr[0]] = v[j["idx_v"]]
    every = int(round(1.0 / rate / dt))
    steps = int(round(duration / dt))
    out = []

    def record():
        qq = np.zeros(desc["nq"])
        vv = np.zeros(desc["nv"])
        qq[:3] = d.qpos[:3]
        qq[3:7] = [d.qpos[4], d.qpos[5], d.qpos[6], d.qpos[3]]
        Rt = quat_xyzw_to_R(qq[3:7]).T
        vv[:3] = Rt @ d.qvel[:3]
        vv[3:6] = d.qvel[3:6]
        for j in joints:
            mj = m.joint(j["name"])
            qq[j["idx_q"]] = d.qpos[mj.qposadr[0]]
            vv[j["idx_v"]] = d.qvel[mj.dofadr[0]]
        out.append({"t": d.time, "q": qq, "v": vv})

    record()
    for k in range(1, steps + 1):
        mujoco.mj_step(m, d)
        if k % every == 0 or k == steps:
            record()
    return out


def compare(a, b):
    """Largest position/angle and velocity differences over the trajectories."""
    dq = dv = 0.0
    for x, y in zip(a, b):
        qa, qb = np.asarray(x["q"]), np.asarray(y["q"])
        pos = np.concatenate([qa[:3] - qb[:3], qa[7:] - qb[7:]])
        dq = max(dq, float(np.max(np.abs(pos))), rotation_angle(qa[3:7], qb[3:7]))
        dv = max(dv, float(np.max(np.abs(np.asarray(x["v"]) - np.asarray(y["v"])))))
    return dq, dv


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default=os.environ.get("POINTFOOT_BIN", os.path.join(ROOT, "target", "debug", "pointfoot")))
    ap.add_argument("--urdf", nargs="*", default=[os.path.join(ROOT, "deploy", "robots", "hume", "hume.urdf")])
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--duration", type=float, default=0.5)
    ap.add_argument("--dt", type=float, default=1e-4)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    failures = 0
    rate = 100.0
    for urdf in args.urdf:
        desc = describe(args.bin, urdf)
        for trial in range(args.trials):
            q = np.zeros(desc["nq"])
            q[2] = 1.0
            quat = rng.normal(size=4)
            q[3:7] = quat / np.linalg.norm(quat)
            q[7:] = rng.uniform(-0.5, 0.5, desc["nq"] - 7)
            v = rng.uniform(-1.0, 1.0, desc["nv"])
            ours_rk4 = run_ours(args.bin, urdf, q, v, args.duration, args.dt, "rk4", rate)
            ours_eul = run_ours(args.bin, urdf, q, v, args.duration, args.dt, "semi-implicit-euler", rate)
            mj_rk4 = run_mujoco(urdf_to_mjcf(urdf, args.dt, "RK4"), desc, q, v, args.duration, args.dt, rate)
            mj_eul = run_mujoco(urdf_to_mjcf(urdf, args.dt, "Euler"), desc, q, v, args.duration, args.dt, rate)
            checks = [
                ("rk4 vs mujoco RK4", compare(ours_rk4, mj_rk4), TOL_RK4),
                ("euler vs mujoco Euler", compare(ours_eul, mj_eul), TOL_EULER),
            ]
            ref = {"ours euler vs rk4": compare(ours_eul, ours_rk4), "mujoco euler vs rk4": compare(mj_eul, mj_rk4)}
            for name, (dq, dv), (tq, tv) in checks:
                ok = dq <= tq and dv <= tv
                failures += not ok
                print(f"{os.path.basename(urdf)} trial {trial} {name:24}: max |Δq| {dq:.3e} (tol {tq:g}), "
                      f"max |Δv| {dv:.3e} (tol {tv:g}) {'ok' if ok else 'FAIL'}")
            for name, (dq, dv) in ref.items():
                print(f"{os.path.basename(urdf)} trial {trial} {name:24}: max |Δq| {dq:.3e}, max |Δv| {dv:.3e} (first-order error, for reference)")
    if failures:
        print(f"{failures} comparison(s) failed", file=sys.stderr)
        sys.exit(1)
    print("mujoco cross-check passed")


if __name__ == "__main__":
    main()
