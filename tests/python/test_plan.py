"""`pointfoot plan` against an independent scipy integration (issue 3,
acceptance: "matches the LIPM closed form on flat ground and an independent
integration on the other surfaces").

Run: POINTFOOT_BIN=target/debug/pointfoot pytest tests/python
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import fsolve

sys.path.insert(0, str(Path(__file__).parent))
from pip_reference import G, integrate, reversal_velocities, surface  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("POINTFOOT_BIN", str(ROOT / "target" / "debug" / "pointfoot"))


def plan(request, *args):
    out = subprocess.run([BIN, "plan", "-", *args], input=json.dumps(request), capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def base_request(surface_spec, planner="newton", **extra):
    req = {
        "surface": surface_spec,
        "planner": {"kind": planner, "params": {}},
        "state": {"x": 0.02, "xd": 0.35, "y": -0.04, "yd": 0.18},
        "stance": [0.0, -0.1, 0.0],
        "time_to_switch": 0.12,
        "t_reversal": [0.2, 0.17],
        "swing_side": "left",
        "limits": {"step_x": [-0.8, 0.8], "step_y": [0.0, 0.8]},
    }
    req.update(extra)
    return req


def lipm_closed_form(req, z0, ground=0.0):
    s, p = req["state"], req["stance"]
    w0 = math.sqrt(G / (z0 - p[2]))
    t = req["time_to_switch"]

    def axis(x0, v0, px, w, tt):
        c, sh = math.cosh(w * tt), math.sinh(w * tt)
        return px + (x0 - px) * c + v0 / w * sh, w * (x0 - px) * sh + v0 * c

    xs, xds = axis(s["x"], s["xd"], p[0], w0, t)
    ys, yds = axis(s["y"], s["yd"], p[1], w0, t)
    w = math.sqrt(G / (z0 - ground))
    tx, ty = req["t_reversal"]
    return [xs + xds / (w * math.tanh(w * tx)), ys + yds / (w * math.tanh(w * ty))], [xs, xds, ys, yds]


@pytest.mark.parametrize("planner", ["lipm", "bisection", "newton", "qp"])
@pytest.mark.parametrize("z0,stance_z", [(0.85, 0.0), (0.9, 0.04)])
def test_flat_matches_lipm_closed_form(planner, z0, stance_z):
    req = base_request({"kind": "flat", "params": {"z0": z0}}, planner)
    req["stance"][2] = stance_z
    foot, switch = lipm_closed_form(req, z0)
    out = plan(req)
    assert out["converged"]
    assert abs(out["footstep"][0] - foot[0]) < 1e-6
    assert abs(out["footstep"][1] - foot[1]) < 1e-6
    got = out["switch_state"]
    assert np.allclose([got["x"], got["xd"], got["y"], got["yd"]], switch, atol=1e-8)


SURFACES = [
    # (spec, tolerance on the reversal velocity in m/s under the scipy integration)
    ({"kind": "plane", "params": {"z0": 0.85, "slope_x": 0.12, "slope_y": -0.07}}, 1e-6),
    ({"kind": "waves", "params": {"z0": 0.85, "amplitude": 0.04, "kx": 3.0, "ky": 2.5, "phase_x": 0.4, "phase_y": 1.1}}, 1e-6),
    ({"kind": "waves", "params": {"z0": 0.8, "amplitude": 0.06, "kx": -4.5, "ky": 1.5, "phase_x": 2.0, "phase_y": -0.5}}, 1e-6),
    # C1 surfaces: the Hessian jumps at piece boundaries, fixed-step RK4 loses order there.
    ({"kind": "platform", "params": {"z0": 0.85, "rise": 0.07, "direction": [1.0, 0.6], "start": 0.0, "ramp": 0.3, "top": 0.4}}, 1e-4),
    ({"kind": "platform", "params": {"z0": 0.85, "rise": -0.05, "direction": [0.0, 1.0], "start": -0.2, "ramp": 0.2, "top": 0.1}}, 1e-4),
]


@pytest.mark.parametrize("planner", ["newton", "qp"])
@pytest.mark.parametrize("spec,tol", SURFACES)
def test_non_flat_matches_independent_integration(planner, spec, tol):
    req = base_request(spec, planner)
    out = plan(req)
    assert out["converged"], out
    surf = surface(spec)
    s = req["state"]
    switch = integrate(surf, req["stance"], [s["x"], s["xd"], s["y"], s["yd"]], req["time_to_switch"])
    got = out["switch_state"]
    assert np.allclose([got["x"], got["xd"], got["y"], got["yd"]], switch, atol=max(tol, 1e-7))
    foot = out["footstep"]
    assert foot[2] == 0.0  # default terrain: flat at 0
    v = reversal_velocities(surf, foot, switch, req["t_reversal"])
    assert np.max(np.abs(v)) < tol, v
    # The root of the scipy residual is the same footstep (smooth surfaces: 1e-6 m).
    root = fsolve(lambda p: reversal_velocities(surf, [p[0], p[1], 0.0], switch, req["t_reversal"]), foot[:2], xtol=1e-10)
    assert np.max(np.abs(root - np.array(foot[:2]))) < max(tol, 1e-6)


def test_non_flat_terrain_sets_footstep_height():
    spec = {"kind": "waves", "params": {"amplitude": 0.03}}
    terrain = {"kind": "plane", "params": {"z0": 0.01, "slope_x": 0.05, "slope_y": 0.02}}
    req = base_request(spec, "newton", terrain=terrain)
    out = plan(req)
    foot = out["footstep"]
    assert abs(foot[2] - (0.01 + 0.05 * foot[0] + 0.02 * foot[1])) < 1e-12
    surf = surface(spec)
    s = req["state"]
    switch = integrate(surf, req["stance"], [s["x"], s["xd"], s["y"], s["yd"]], req["time_to_switch"])
    v = reversal_velocities(surf, foot, switch, req["t_reversal"])
    assert np.max(np.abs(v)) < 1e-6, v


def test_trajectory_before_and_after_switch():
    req = base_request({"kind": "waves", "params": {}})
    out = plan(req, "--trajectory")
    tr = out["trajectory"]
    last = tr["before"][-1]
    assert abs(last["t"] - req["time_to_switch"]) < 1e-12
    assert abs(last["x"] - out["switch_state"]["x"]) < 1e-12
    assert abs(tr["after"][-1]["t"] - max(req["t_reversal"])) < 1e-12


@pytest.mark.parametrize(
    "mutation,field",
    [
        ({"surface": {"kind": "hills"}}, "surface"),
        ({"surface": {"kind": "waves", "params": {"amplitud": 1}}}, "amplitud"),
        ({"planner": {"kind": "newton", "params": {"dt": 0}}}, "dt"),
        ({"swing_side": "middle"}, "swing_side"),
        ({"time_to_switch": -1}, "time_to_switch"),
        ({"t_reversal": [0.2]}, "t_reversal"),
        ({"limits": {"step_x": [0.5, -0.5], "step_y": [0, 1]}}, "limits.step_x"),
        ({"extra": 1}, "extra"),
    ],
)
def test_bad_requests_fail_with_named_field(mutation, field):
    req = base_request({"kind": "flat", "params": {}})
    req.update(mutation)
    out = subprocess.run([BIN, "plan", "-"], input=json.dumps(req), capture_output=True, text=True)
    assert out.returncode != 0
    assert field in out.stderr, out.stderr
    assert "panicked" not in out.stderr
