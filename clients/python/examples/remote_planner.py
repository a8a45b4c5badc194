#!/usr/bin/env python3
"""A remote footstep planner for Pointfoot, served over Zenoh (docs/remote-planner.md).

It implements the constant-time-to-velocity-reversal rule (BRIEF §2, paper
§III): predict the CoM state at the foot switch, then place the swing foot
so that the CoM velocity reverses t'x and t'y seconds after the switch.

- On a flat CoM surface over flat terrain it uses the LIPM closed form, the
  same arithmetic as the server's `lipm` planner (so the two agree to
  rounding, ~1e-15 m).
- On the other surfaces (`plane`, `waves`, `platform`) it integrates the
  prismatic inverted pendulum with the same fixed-step RK4 as the server
  and solves F(p) = [xd(t'x), yd(t'y)] = 0 with a damped Newton iteration
  (central-difference Jacobian, backtracking), starting from the LIPM guess.

Then, like the server's planners: goal bias p <- p + sat(kappa (goal - c)),
clamped to the reachable box from `limits` and `--min-width`.

Run it next to a server and point the server's planner slot at it:

    python clients/python/examples/remote_planner.py --key hume/planner/ctvr
    curl -X PUT localhost:8080/api/v1/plugins/planner -H 'content-type: application/json' \\
      -d '{"kind": "remote", "params": {"key": "hume/planner/ctvr"}}'

Only the Python standard library and eclipse-zenoh are needed: a planning
call is a few hundred small floating-point operations per RK4 step, where
plain floats are faster than numpy's per-call overhead.

Queries are handed from the Zenoh callback to a worker thread through a
queue, never answered inside the callback: a Newton solve in Python takes
milliseconds, and Zenoh's callback threads (which hold the GIL) must not be
held that long.
"""

from __future__ import annotations

import argparse
import json
import math
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import zenoh

G = 9.81
MIN_DENOMINATOR = 1e-6  # m: smallest leg denominator accepted (plugins/src/pip.rs)

# (h, hx, hy, hxx, hxy, hyy) at (x, y)
Surface = Callable[[float, float], tuple[float, float, float, float, float, float]]


class PlanRefused(Exception):
    """A request this planner cannot answer; becomes a reply_err `{error, detail}`."""

    def __init__(self, error: str, detail: str) -> None:
        super().__init__(f"{error}: {detail}")
        self.error = error
        self.detail = detail


class Infeasible(Exception):
    """The PIP's leg denominator is not positive (BRIEF §1): the step is infeasible."""


# --- surfaces (docs/plan-request.md) ----------------------------------------------


def make_surface(spec: dict[str, Any]) -> tuple[Surface, float | None]:
    """The height function of a `{kind, params}` spec and its constant height when flat.

    Defaults are the server's. Unknown kinds (`grid`) are refused rather than
    approximated: a wrong surface would give a confidently wrong footstep.
    """
    if not isinstance(spec, dict) or "kind" not in spec:
        raise PlanRefused("bad_request", f"a surface is {{kind, params}}, got {spec!r}")
    kind = spec["kind"]
    p = spec.get("params") or {}
    if kind == "flat":
        z0 = float(p.get("z0", 0.85))
        return (lambda x, y: (z0, 0.0, 0.0, 0.0, 0.0, 0.0)), z0
    if kind == "plane":
        z0, a, b = float(p.get("z0", 0.85)), float(p.get("slope_x", 0.0)), float(p.get("slope_y", 0.0))
        return (lambda x, y: (z0 + a * x + b * y, a, b, 0.0, 0.0, 0.0)), None
    if kind == "waves":
        z0, amp = float(p.get("z0", 0.85)), float(p.get("amplitude", 0.03))
        kx, ky = float(p.get("kx", 3.0)), float(p.get("ky", 3.0))
        fx, fy = float(p.get("phase_x", 0.0)), float(p.get("phase_y", 1.0))

        def waves(x: float, y: float) -> tuple[float, float, float, float, float, float]:
            sa, ca = math.sin(kx * x + fx), math.cos(kx * x + fx)
            sb, cb = math.sin(ky * y + fy), math.cos(ky * y + fy)
            return (
                z0 + amp * sa * sb,
                amp * kx * ca * sb,
                amp * ky * sa * cb,
                -amp * kx * kx * sa * sb,
                amp * kx * ky * ca * cb,
                -amp * ky * ky * sa * sb,
            )

        return waves, None
    if kind == "platform":
        z0, rise = float(p.get("z0", 0.85)), float(p.get("rise", 0.07))
        d = [float(v) for v in p.get("direction", [1.0, 0.0])]
        n = math.hypot(d[0], d[1])
        if n == 0:
            raise PlanRefused("invalid_field", "platform direction must be non-zero")
        dx, dy = d[0] / n, d[1] / n
        start, ramp, top = float(p.get("start", 0.5)), float(p.get("ramp", 0.3)), float(p.get("top", 0.6))
        k = math.pi / ramp

        def profile(s: float) -> tuple[float, float, float]:
            if s <= start or s >= start + 2 * ramp + top:
                return 0.0, 0.0, 0.0
            if s < start + ramp:
                u = k * (s - start)
                return rise * (1 - math.cos(u)) / 2, rise * k * math.sin(u) / 2, rise * k * k * math.cos(u) / 2
            if s <= start + ramp + top:
                return rise, 0.0, 0.0
            u = k * (s - start - ramp - top)
            return rise * (1 + math.cos(u)) / 2, -rise * k * math.sin(u) / 2, -rise * k * k * math.cos(u) / 2

        def platform(x: float, y: float) -> tuple[float, float, float, float, float, float]:
            f, f1, f2 = profile(dx * x + dy * y)
            return z0 + f, f1 * dx, f1 * dy, f2 * dx * dx, f2 * dx * dy, f2 * dy * dy

        return platform, None
    raise PlanRefused("unsupported_surface", f"this planner has no `{kind}` surface (flat, plane, waves, platform)")


# --- the PIP with fixed-step RK4 (plugins/src/pip.rs) -----------------------------

State = tuple[float, float, float, float]  # x, xd, y, yd


def _deriv(surf: Surface, foot: tuple[float, float, float], s: State) -> State:
    x, xd, y, yd = s
    h, hx, hy, hxx, hxy, hyy = surf(x, y)
    den = h - foot[2] - hx * (x - foot[0]) - hy * (y - foot[1])
    if not den >= MIN_DENOMINATOR:  # also rejects NaN
        raise Infeasible(f"leg denominator {den:.3e} m")
    lam = (G + hxx * xd * xd + 2 * hxy * xd * yd + hyy * yd * yd) / den
    return xd, lam * (x - foot[0]), yd, lam * (y - foot[1])


def integrate(surf: Surface, foot: tuple[float, float, float], s: State, duration: float, dt: float) -> State:
    """Equal RK4 steps no longer than `dt` that end exactly at `duration` (as the server does)."""
    if duration <= 0:
        return s
    n = max(1, math.ceil(duration / dt - 1e-9))
    h = duration / n
    for _ in range(n):
        k1 = _deriv(surf, foot, s)
        k2 = _deriv(surf, foot, tuple(a + 0.5 * h * b for a, b in zip(s, k1)))  # type: ignore[arg-type]
        k3 = _deriv(surf, foot, tuple(a + 0.5 * h * b for a, b in zip(s, k2)))  # type: ignore[arg-type]
        k4 = _deriv(surf, foot, tuple(a + h * b for a, b in zip(s, k3)))  # type: ignore[arg-type]
        s = tuple(a + h * (b1 + 2 * b2 + 2 * b3 + b4) / 6.0 for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4))  # type: ignore[assignment]
        if not all(math.isfinite(v) for v in s):
            raise Infeasible("the state left the finite numbers")
    return s


def reversal_velocities(
    surf: Surface, foot: tuple[float, float, float], switch: State, t_rev: tuple[float, float], dt: float
) -> tuple[float, float]:
    """F(p) = [xd(t'x), yd(t'y)] after the switch: one integration split at the earlier time."""
    tx, ty = t_rev
    first, second = (tx, ty) if tx <= ty else (ty, tx)
    a = integrate(surf, foot, switch, first, dt)
    b = integrate(surf, foot, a, second - first, dt)
    return (a[1], b[3]) if tx <= ty else (b[1], a[3])


# --- the planner -------------------------------------------------------------------


@dataclass(frozen=True)
class Options:
    """The planner parameters a request does not carry (the server planners' `CommonParams`)."""

    dt: float = 0.005
    tolerance: float = 1e-8
    max_iterations: int = 50
    min_width: float = 0.0
    goal_gain: float = -0.2
    goal_saturation: tuple[float, float] = (0.08, 0.02)
    fd_step: float = 1e-6
    max_step: float = 0.5
    max_backtracks: int = 20
    step_x: tuple[float, float] = (-1.0, 1.0)
    step_y: tuple[float, float] = (0.0, 1.0)


def _lipm_axis(x0: float, v0: float, p: float, w: float, t: float) -> tuple[float, float]:
    c, s = math.cosh(w * t), math.sinh(w * t)
    return p + (x0 - p) * c + v0 / w * s, w * (x0 - p) * s + v0 * c


def _number(req: dict[str, Any], key: str) -> float:
    try:
        v = float(req[key])
    except (KeyError, TypeError, ValueError) as e:
        raise PlanRefused("invalid_field", f"`{key}` must be a number") from e
    if not math.isfinite(v):
        raise PlanRefused("invalid_field", f"`{key}` must be finite")
    return v


def _vec(v: Any, n: int, key: str) -> list[float]:
    if not isinstance(v, list) or len(v) != n:
        raise PlanRefused("invalid_field", f"`{key}` must be an array of {n} numbers")
    out = [float(a) for a in v]
    if not all(math.isfinite(a) for a in out):
        raise PlanRefused("invalid_field", f"`{key}` must be finite")
    return out


def plan(req: dict[str, Any], opt: Options) -> dict[str, Any]:
    """One footstep for a `pointfoot plan` request without `planner` (docs/remote-planner.md)."""
    if not isinstance(req, dict):
        raise PlanRefused("bad_request", "the request must be a JSON object")
    surf, z0 = make_surface(req.get("surface", {"kind": "flat", "params": {}}))
    terrain, ground = make_surface(req.get("terrain") or {"kind": "flat", "params": {"z0": 0.0}})
    st = req.get("state")
    if not isinstance(st, dict):
        raise PlanRefused("invalid_field", "`state` must be {x, xd, y, yd}")
    s0: State = (_number(st, "x"), _number(st, "xd"), _number(st, "y"), _number(st, "yd"))
    stance = _vec(req.get("stance"), 3, "stance")
    t_sw = _number(req, "time_to_switch")
    if not 0.0 <= t_sw <= 10.0:
        raise PlanRefused("invalid_field", f"`time_to_switch` {t_sw} is outside [0, 10] s")
    tr = req.get("t_reversal")
    tv = _vec(tr, 2, "t_reversal") if tr is not None else [0.2, 0.2]
    t_rev: tuple[float, float] = (tv[0], tv[1])
    if not all(0 < t <= 5 for t in t_rev):
        raise PlanRefused("invalid_field", f"`t_reversal` {t_rev} is outside (0, 5] s")
    side = req.get("swing_side")
    if side not in ("left", "right"):
        raise PlanRefused("invalid_field", "`swing_side` must be `left` or `right`")
    limits = req.get("limits") or {"step_x": list(opt.step_x), "step_y": list(opt.step_y)}
    lx, ly = _vec(limits.get("step_x"), 2, "limits.step_x"), _vec(limits.get("step_y"), 2, "limits.step_y")
    goal = req.get("goal")
    goal_p = _vec(goal, 2, "goal") if goal is not None else None

    # The reachable box, as the server's Problem::from_switch_state builds it.
    sign = 1.0 if side == "left" else -1.0
    lat_lo = max(ly[0], opt.min_width)
    lat_hi = max(ly[1], lat_lo)
    ys = (stance[1] + sign * lat_lo, stance[1] + sign * lat_hi)
    bx = (stance[0] + lx[0], stance[0] + lx[1])
    by = (min(ys), max(ys))

    def foot(p: tuple[float, float]) -> tuple[float, float, float]:
        return p[0], p[1], terrain(p[0], p[1])[0]

    failure: str | None = None
    iterations = 0
    if z0 is not None and ground is not None:
        # LIPM closed form, the server's `lipm` arithmetic step for step.
        dz0 = z0 - stance[2]
        if not dz0 > MIN_DENOMINATOR:
            raise PlanRefused("infeasible", f"the CoM is not above the stance foot (z0 - pz = {dz0} m)")
        w0 = math.sqrt(G / dz0)
        xs, xds = _lipm_axis(s0[0], s0[1], stance[0], w0, t_sw)
        ysw, yds = _lipm_axis(s0[2], s0[3], stance[1], w0, t_sw)
        switch: State = (xs, xds, ysw, yds)
        dz1 = z0 - ground
        if dz1 > MIN_DENOMINATOR:
            w = math.sqrt(G / dz1)
            root = (xs + xds / (w * math.tanh(w * t_rev[0])), ysw + yds / (w * math.tanh(w * t_rev[1])))

            def residual(p: tuple[float, float]) -> tuple[float, float]:
                return _lipm_axis(xs, xds, p[0], w, t_rev[0])[1], _lipm_axis(ysw, yds, p[1], w, t_rev[1])[1]
        else:
            root, failure = (xs, ysw), "infeasible_surface"

            def residual(p: tuple[float, float]) -> tuple[float, float]:
                raise Infeasible("the CoM is not above the terrain")
    else:
        try:
            switch = integrate(surf, (stance[0], stance[1], stance[2]), s0, t_sw, opt.dt)
        except Infeasible as e:
            raise PlanRefused("infeasible", f"cannot predict the switching state: {e}") from e

        def residual(p: tuple[float, float]) -> tuple[float, float]:
            return reversal_velocities(surf, foot(p), switch, t_rev, opt.dt)  # type: ignore[arg-type]

        root, iterations, failure = newton(residual, lipm_guess(surf, terrain, switch, t_rev), opt)

    # Goal bias, clamping and the residual at the answer (Problem::finish_with).
    offset = (0.0, 0.0)
    if goal_p is not None:
        sx, sy = opt.goal_saturation
        offset = (
            min(max(opt.goal_gain * (goal_p[0] - switch[0]), -sx), sx),
            min(max(opt.goal_gain * (goal_p[1] - switch[2]), -sy), sy),
        )
    wanted = (root[0] + offset[0], root[1] + offset[1])
    p = (min(max(wanted[0], bx[0]), bx[1]), min(max(wanted[1], by[0]), by[1]))
    if (abs(p[0] - wanted[0]) > 1e-12 or abs(p[1] - wanted[1]) > 1e-12) and failure is None:
        failure = "unreachable"
    out: dict[str, Any] = {"footstep": list(foot(p))}
    try:
        out["residual"] = list(residual(p))
    except Infeasible:
        failure = "infeasible_surface"  # no residual member: it is optional, and null is not a number
    out.update(
        {
            "converged": failure is None,
            "iterations": iterations,
            "failure": failure,
            "switch_state": {"x": switch[0], "xd": switch[1], "y": switch[2], "yd": switch[3]},
            "goal_offset": list(offset),
            "t_reversal": list(t_rev),
        }
    )
    return out


def lipm_guess(surf: Surface, terrain: Surface, s: State, t_rev: tuple[float, float]) -> tuple[float, float]:
    """The LIPM root with omega from the height above the guessed foot (fixed point, as the server)."""
    p = (s[0], s[2])
    for _ in range(12):
        dz = surf(p[0], p[1])[0] - terrain(p[0], p[1])[0]
        if not dz > MIN_DENOMINATOR:
            return s[0], s[2]
        w = math.sqrt(G / dz)
        nxt = (s[0] + s[1] / (w * math.tanh(w * t_rev[0])), s[2] + s[3] / (w * math.tanh(w * t_rev[1])))
        if not (math.isfinite(nxt[0]) and math.isfinite(nxt[1])):
            break
        change = max(abs(nxt[0] - p[0]), abs(nxt[1] - p[1]))
        p = nxt
        if change < 1e-13:
            break
    return p


def newton(
    residual: Callable[[tuple[float, float]], tuple[float, float]], start: tuple[float, float], opt: Options
) -> tuple[tuple[float, float], int, str | None]:
    """Damped Newton on F with a central-difference Jacobian and backtracking: (root, iterations, failure)."""
    p = start
    try:
        r = residual(p)
    except Infeasible:
        return p, 0, "infeasible_surface"
    h = opt.fd_step
    for it in range(opt.max_iterations + 1):
        if max(abs(r[0]), abs(r[1])) <= opt.tolerance:
            return p, it, None
        if it == opt.max_iterations:
            break
        try:
            fxp, fxm = residual((p[0] + h, p[1])), residual((p[0] - h, p[1]))
            fyp, fym = residual((p[0], p[1] + h)), residual((p[0], p[1] - h))
        except Infeasible:
            return p, it, "infeasible_surface"
        j00, j01 = (fxp[0] - fxm[0]) / (2 * h), (fyp[0] - fym[0]) / (2 * h)
        j10, j11 = (fxp[1] - fxm[1]) / (2 * h), (fyp[1] - fym[1]) / (2 * h)
        det = j00 * j11 - j01 * j10
        if not abs(det) > 1e-14:
            return p, it, "not_converged"
        d = (-(j11 * r[0] - j01 * r[1]) / det, -(-j10 * r[0] + j00 * r[1]) / det)
        big = max(abs(d[0]), abs(d[1]))
        if big > opt.max_step:
            d = (d[0] * opt.max_step / big, d[1] * opt.max_step / big)
        norm = math.hypot(r[0], r[1])
        alpha = 1.0
        for _ in range(opt.max_backtracks + 1):
            trial = (p[0] + alpha * d[0], p[1] + alpha * d[1])
            try:
                rt = residual(trial)
            except Infeasible:
                rt = None
            if rt is not None and math.hypot(rt[0], rt[1]) < (1 - 1e-4 * alpha) * norm:
                p, r = trial, rt
                break
            alpha *= 0.5
        else:
            return p, it + 1, "not_converged"
    return p, opt.max_iterations, "not_converged"


# --- the Zenoh side ----------------------------------------------------------------


def session_config(connect: list[str], listen: list[str]) -> zenoh.Config:
    """A peer that reaches the server through explicit endpoints only: no scouting, no gossip."""
    return zenoh.Config.from_json5(
        json.dumps(
            {
                "mode": "peer",
                "connect": {"endpoints": connect},
                "listen": {"endpoints": listen},
                "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
            }
        )
    )


def answer(query: zenoh.Query, key: str, opt: Options, verbose: bool) -> None:
    """Plans for one query and replies; `with query` finalizes it at once, so the
    server's get completes now rather than when Python collects the object."""
    with query:
        t0 = time.perf_counter()
        try:
            if query.payload is None:
                raise PlanRefused("bad_request", "the query needs a plan request as its JSON payload")
            try:
                req = json.loads(query.payload.to_bytes())
            except ValueError as e:
                raise PlanRefused("bad_request", f"malformed JSON: {e}") from e
            out = plan(req, opt)
        except PlanRefused as e:
            query.reply_err(
                json.dumps({"error": e.error, "detail": e.detail}), encoding=zenoh.Encoding.APPLICATION_JSON
            )
            if verbose:
                print(f"{key}: refused: {e.error}: {e.detail}", flush=True)
            return
        out["solve_time_us"] = (time.perf_counter() - t0) * 1e6
        query.reply(key, json.dumps(out), encoding=zenoh.Encoding.APPLICATION_JSON)
        if verbose:
            f = out["footstep"]
            print(
                f"{key}: footstep [{f[0]:.6f}, {f[1]:.6f}, {f[2]:.6f}] converged={out['converged']} "
                f"iterations={out['iterations']} {out['solve_time_us']:.0f} us",
                flush=True,
            )


def serve(pending: queue.Queue[zenoh.Query], key: str, opt: Options, verbose: bool, stop: threading.Event) -> None:
    """The worker: takes queries off the queue one at a time until `stop`."""
    while not stop.is_set():
        try:
            query = pending.get(timeout=0.1)
        except queue.Empty:
            continue
        try:
            answer(query, key, opt, verbose)
        except zenoh.ZError as e:  # a reply that could not be sent (the server went away)
            print(f"{key}: reply failed: {e}", file=sys.stderr, flush=True)


def enqueue(pending: queue.Queue[zenoh.Query]) -> Callable[[zenoh.Query], None]:
    """The Zenoh callback: hands the query to the worker and returns at once.

    A full queue means the planner is far behind the server's deadlines;
    refusing at once lets the server fall back now instead of timing out.
    """

    def on_query(query: zenoh.Query) -> None:
        try:
            pending.put_nowait(query)
        except queue.Full:
            with query:
                query.reply_err(json.dumps({"error": "busy", "detail": "planner queue full"}))

    return on_query


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--key", required=True, help="key expression to serve (no wildcards), e.g. hume/planner/ctvr")
    ap.add_argument(
        "--connect",
        action="append",
        help="Zenoh endpoint of the server (repeatable; default tcp/127.0.0.1:7447)",
    )
    ap.add_argument("--listen", action="append", default=[], help="endpoint to listen on as well (default: none)")
    ap.add_argument("--verbose", action="store_true", help="print one line per plan")
    d = Options()
    ap.add_argument("--min-width", type=float, default=d.min_width, help="no-overlap lateral distance (m)")
    ap.add_argument("--goal-gain", type=float, default=d.goal_gain, help="kappa of the goal bias (<= 0)")
    ap.add_argument("--goal-saturation", type=float, nargs=2, default=d.goal_saturation, metavar=("X", "Y"), help="goal offset limit on x and y (m)")
    ap.add_argument("--dt", type=float, default=d.dt, help="RK4 step (s)")
    ap.add_argument("--tolerance", type=float, default=d.tolerance, help="residual tolerance (m/s)")
    ap.add_argument("--max-iterations", type=int, default=d.max_iterations, help="Newton iterations")
    args = ap.parse_args(argv)
    if any(c in args.key for c in "*$?#"):
        ap.error("--key must be a plain key, without wildcards")
    if not (0 < args.dt <= 0.05 and 0 < args.tolerance <= 1 and args.max_iterations >= 1):
        ap.error("--dt in (0, 0.05], --tolerance in (0, 1], --max-iterations >= 1")
    opt = Options(
        dt=args.dt,
        tolerance=args.tolerance,
        max_iterations=args.max_iterations,
        min_width=args.min_width,
        goal_gain=args.goal_gain,
        goal_saturation=tuple(args.goal_saturation),
    )
    connect = args.connect or ["tcp/127.0.0.1:7447"]

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    session = zenoh.open(session_config(connect, args.listen))
    # A callback that only enqueues, and a Python worker: the main thread can
    # then undeclare and close while the worker waits (a thread blocked inside
    # a Zenoh channel's recv() holds the queryable and cannot be stopped).
    pending: queue.Queue[zenoh.Query] = queue.Queue(maxsize=64)
    queryable = session.declare_queryable(args.key, enqueue(pending), complete=True)
    worker = threading.Thread(target=serve, args=(pending, args.key, opt, args.verbose, stop))
    worker.start()
    print(f"remote_planner: serving {args.key} via {', '.join(connect)}", file=sys.stderr, flush=True)
    try:
        while not stop.wait(0.5):
            pass
    finally:
        stop.set()
        queryable.undeclare()
        worker.join(5.0)
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
