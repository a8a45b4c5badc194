"""The Python client (clients/python) against a live `pointfoot serve` (issue 6,
items 2-4), over both transports, and the Python remote planner example
plugged into the server's planner slot.

Every server, client and planner here talks over 127.0.0.1 only: the server
is started with `--http 127.0.0.1:<port> --zenoh-listen tcp/127.0.0.1:<port>`
(its Zenoh session has multicast scouting and gossip off), and every Zenoh
session of the tests connects to that endpoint with scouting off. Every
wait is bounded.

Run: POINTFOOT_BIN=target/debug/pointfoot pytest tests/python/test_client.py
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import queue
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from loopback import free_port
import zenoh
from pointfoot_client import (
    Client,
    Conflict,
    ConnectionFailed,
    Fall,
    Footstep,
    GaitParams,
    HttpClient,
    InvalidField,
    ModeView,
    NotFound,
    PointfootError,
    PointfootTimeout,
    Status,
    Unauthorized,
    ZenohClient,
)

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("POINTFOOT_BIN", str(ROOT / "target" / "debug" / "pointfoot"))
REMOTE_PLANNER = ROOT / "clients" / "python" / "examples" / "remote_planner.py"
G = 9.81

# The server's plan deadline in these tests. The default 20 ms is meant for a
# release build; a debug server on a loaded CI machine plus a Python planner
# can miss it now and then, which would make "the reply came from the remote"
# flaky. The fallback path is tested by killing the planner, not by lateness.
PLAN_DEADLINE_S = 0.25



@dataclass
class Server:
    """A running `pointfoot serve` and how to reach it."""

    proc: subprocess.Popen[bytes]
    http: str
    zenoh: str
    log: Path
    token: str | None

    def log_tail(self, n: int = 40) -> str:
        return "\n".join(self.log.read_text(errors="replace").splitlines()[-n:])


def start_server(tmp: Path, token: str | None = None, extra: tuple[str, ...] = ()) -> Server:
    """Starts a server on free loopback ports; waits up to 20 s for /api/v1/status."""
    if not Path(BIN).exists():
        pytest.fail(f"{BIN} not found: build it with `cargo build -p pointfoot` (or set POINTFOOT_BIN)")
    http_port, zenoh_port = free_port(), free_port()
    config = tmp / "server.toml"
    config.write_text(f"[control]\nplan_deadline = {PLAN_DEADLINE_S}\n")
    log = tmp / "server.log"
    env = {k: v for k, v in os.environ.items() if k != "POINTFOOT_API_TOKEN"}
    args = [
        BIN,
        "serve",
        "--config",
        str(config),
        "--http",
        f"127.0.0.1:{http_port}",
        "--zenoh-listen",
        f"tcp/127.0.0.1:{zenoh_port}",
    ]
    if token is not None:
        args += ["--api-token", token]
    args += extra
    with log.open("wb") as out:
        proc = subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT, env=env)
    server = Server(proc, f"http://127.0.0.1:{http_port}", f"tcp/127.0.0.1:{zenoh_port}", log, token)
    deadline = time.monotonic() + 20.0
    while True:
        if proc.poll() is not None:
            pytest.fail(f"pointfoot serve exited with {proc.returncode}:\n{server.log_tail()}")
        try:
            with urllib.request.urlopen(server.http + "/api/v1/status", timeout=1.0) as r:
                if r.status == 200:
                    return server
        except (urllib.error.URLError, OSError):
            pass
        if time.monotonic() > deadline:
            stop_server(server)
            pytest.fail(f"pointfoot serve did not answer /api/v1/status within 20 s:\n{server.log_tail()}")
        time.sleep(0.1)


def stop_server(server: Server) -> None:
    """SIGTERM, then SIGKILL after 10 s: a test run never leaves a server behind."""
    if server.proc.poll() is None:
        server.proc.send_signal(signal.SIGTERM)
        try:
            server.proc.wait(10.0)
        except subprocess.TimeoutExpired:
            server.proc.kill()
            server.proc.wait(5.0)


@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    with tempfile.TemporaryDirectory(prefix="pointfoot-client-") as tmp:
        s = start_server(Path(tmp))
        try:
            yield s
        finally:
            stop_server(s)


@pytest.fixture(scope="module", params=["http", "zenoh"])
def client(request: pytest.FixtureRequest, server: Server) -> Iterator[Client]:
    """Each test below runs once per transport against the same server."""
    c: Client
    if request.param == "http":
        c = HttpClient(server.http, timeout=5.0)
    else:
        c = ZenohClient(server.zenoh, robot="hume", timeout=5.0)
    with c:
        yield c


@pytest.fixture()
def lipm_planner(client: Client) -> Iterator[None]:
    """The `lipm` planner and no goal for a test, the start-up planner restored afterwards."""
    before = client.plugin("planner").active
    client.clear_goal()
    client.set_plugin("planner", "lipm")
    yield
    client.set_plugin("planner", before.kind, params=before.params)


PLAN_REQUEST: dict[str, Any] = {
    "state": {"x": 0.02, "xd": 0.35, "y": -0.04, "yd": 0.18},
    "stance": [0.0, -0.1, 0.0],
    "time_to_switch": 0.12,
    "t_reversal": [0.2, 0.17],
    "swing_side": "left",
    "limits": {"step_x": [-0.5, 0.5], "step_y": [0.08, 0.5]},
}


def lipm_footstep(req: dict[str, Any], z0: float = 0.85, ground: float = 0.0) -> tuple[float, float]:
    """The LIPM closed form (BRIEF §2 step 3), independent of the server's code."""
    s, p = req["state"], req["stance"]
    w0 = math.sqrt(G / (z0 - p[2]))
    t = req["time_to_switch"]

    def axis(x0: float, v0: float, px: float) -> tuple[float, float]:
        c, sh = math.cosh(w0 * t), math.sinh(w0 * t)
        return px + (x0 - px) * c + v0 / w0 * sh, w0 * (x0 - px) * sh + v0 * c

    xs, xds = axis(s["x"], s["xd"], p[0])
    ys, yds = axis(s["y"], s["yd"], p[1])
    w = math.sqrt(G / (z0 - ground))
    tx, ty = req["t_reversal"]
    return xs + xds / (w * math.tanh(w * tx)), ys + yds / (w * math.tanh(w * ty))


# --- reads ------------------------------------------------------------------------


def test_status(client: Client) -> None:
    s = client.status()
    assert isinstance(s, Status)
    assert s.mode in ("starting", "active", "safe")
    # Held in the harness; the default controller (wbosc) can walk, and nothing here starts it.
    assert s.phase == "held" and s.walking is False and s.can_walk is True
    assert s.stance in ("left", "right") and s.steps == 0
    assert s.fall is None and s.footsteps == [] and s.landing_target is None
    assert s.robot["name"] == "hume"
    assert set(s.plugins) == {"surface", "planner", "controller"}
    assert s.plugins["surface"].kind == "flat"
    assert s.ticks["ticks"] >= 0 and s.planner_fallbacks >= 0
    assert s.bridge["kind"] == "embedded"
    assert s.raw["robot"]["name"] == "hume"  # the whole body stays reachable


def test_plugins_and_one_slot(client: Client) -> None:
    slots = client.plugins()
    assert [v.slot for v in slots] == ["surface", "planner", "controller"]
    planner = client.plugin("planner")
    assert planner.slot == "planner"
    assert {"lipm", "bisection", "newton", "qp"} <= set(planner.names())
    assert planner.raw["active"]["kind"] == planner.active.kind
    with pytest.raises(NotFound) as e:
        client.plugin("legs")
    assert e.value.status == 404 and e.value.field == "slot" and "legs" in e.value.detail


def test_status_walk_members(client: Client) -> None:
    """A fall, touchdowns and a landing target, in the shapes of api.rs, become typed members."""
    body = dict(client.status().raw)
    body["fall"] = {"time": 12.5, "reason": "tilt", "com": [0.1, 0.0, 0.62], "tilt": 0.55}
    body["footsteps"] = [
        {
            "step": 7,
            "time": 11.9,
            "side": "left",
            "target": [0.2, 0.15, 0.0],
            "position": [0.21, 0.14, 0.0],
            "contact": True,
        }
    ]
    body["landing_target"] = [0.4, -0.1, 0.0]
    s = Status.from_json(body)
    assert s.fall == Fall(time=12.5, reason="tilt", com=(0.1, 0.0, 0.62), tilt=0.55)
    assert s.footsteps == [Footstep(7, 11.9, "left", (0.2, 0.15, 0.0), (0.21, 0.14, 0.0), True)]
    assert s.landing_target == (0.4, -0.1, 0.0)


def test_metrics(client: Client) -> None:
    text = client.metrics()
    for name in (
        "pointfoot_ticks_total",
        "pointfoot_planner_fallbacks_total",
        "pointfoot_steps_total",
        "pointfoot_falls_total",
        "pointfoot_walking",
        "pointfoot_walk_events_total",
        "pointfoot_walk_events_dropped_total",
    ):
        assert f"\n{name} " in text, name
    assert "\npointfoot_walking 0\n" in text


HELD = ModeView(phase="held", walking=False, can_walk=True, raw={})


def test_mode_reads_and_changes_that_keep_the_robot_held(client: Client) -> None:
    m = client.mode()
    assert m == HELD and m.raw == {"phase": "held", "walking": False, "can_walk": True}
    # `stop` steps in place where the robot is: while held that is no change.
    assert client.set_mode("stop") == HELD
    # `hold` catches the robot in the harness: it is already there.
    assert client.set_mode("hold") == HELD
    for bad in ("run", "START", True, None):
        with pytest.raises(ValueError):
            client.set_mode(bad)  # type: ignore[arg-type]
    assert client.mode() == HELD


def test_start_is_refused_with_the_estop_engaged(client: Client) -> None:
    assert client.estop(True) is True
    try:
        with pytest.raises(Conflict) as e:
            client.set_mode("start")
        assert e.value.status == 409 and e.value.field == "mode"
        assert "e-stop" in e.value.detail
    finally:
        assert client.estop(False) is False
    assert client.mode() == HELD


def test_start_is_refused_with_a_posture_controller(client: Client) -> None:
    before = client.plugin("controller").active
    assert before.kind == "wbosc"
    try:
        client.set_plugin("controller", "joint_impedance")
        assert client.mode() == ModeView(phase="held", walking=False, can_walk=False, raw={})
        assert client.status().can_walk is False
        with pytest.raises(Conflict) as e:
            client.set_mode("start")
        assert e.value.field == "mode" and "cannot balance" in e.value.detail
    finally:
        client.set_plugin("controller", before.kind, params=before.params)
    assert client.mode() == HELD


# --- plugin swaps -----------------------------------------------------------------


def test_set_plugin_both_parameter_forms(client: Client) -> None:
    before = client.plugin("planner").active
    try:
        r = client.set_plugin("planner", "lipm", min_width=0.05)
        assert r.result == "applied" and r.slot == "planner"
        assert r.active.kind == "lipm" and r.active.params["min_width"] == 0.05
        assert client.status().plugins["planner"].kind == "lipm"
        r = client.set_plugin("planner", "newton", params={"tolerance": 1e-9})
        assert r.active.kind == "newton" and r.active.params["tolerance"] == 1e-9
        with pytest.raises(TypeError):
            client.set_plugin("planner", "newton", params={"tolerance": 1e-9}, max_step=0.1)
    finally:
        client.set_plugin("planner", before.kind, params=before.params)


def test_unknown_plugin_is_not_found(client: Client) -> None:
    before = client.plugin("planner").active
    with pytest.raises(NotFound) as e:
        client.set_plugin("planner", "astar")
    assert e.value.field == "kind" and "astar" in e.value.detail
    assert client.plugin("planner").active == before  # a bad request never changes state


def test_bad_parameter_is_invalid_field(client: Client) -> None:
    before = client.plugin("planner").active
    with pytest.raises(InvalidField) as e:
        client.set_plugin("planner", "newton", tolerance=0)
    assert e.value.status == 422 and e.value.field == "params.tolerance"
    assert "tolerance" in e.value.detail
    assert client.plugin("planner").active == before


# --- goal, params, e-stop -----------------------------------------------------------


def test_goal_point_velocity_waypoints_clear(client: Client) -> None:
    client.clear_goal()
    assert client.goal() is None
    client.clear_goal()  # clearing twice is not an error
    g = client.set_goal(1.5, -0.25)
    assert g.point == (1.5, -0.25) and g.velocity is None and g.waypoints is None
    assert client.goal() == g
    g = client.set_goal(1.0, 0.0, velocity=[0.1, -0.05])
    assert client.goal() == g and g.velocity == (0.1, -0.05)
    status_goal = client.status().goal
    assert status_goal is not None and status_goal.point == (1.0, 0.0)
    g = client.set_goal(waypoints=[(0.0, 0.0, 0.0), {"t": 2.0, "point": [1.0, 1.0]}])
    assert g.point is None and g.waypoints is not None
    assert [(w.t, w.point) for w in g.waypoints] == [
        (0.0, (0.0, 0.0)),
        (2.0, (1.0, 1.0)),
    ]
    assert client.goal() == g
    client.clear_goal()
    assert client.goal() is None


def test_bad_goal_is_invalid_field(client: Client) -> None:
    client.clear_goal()
    with pytest.raises(InvalidField) as e:
        client.set_goal(1.0, 0.0, velocity=[3.0, 0.0])  # over ±2 m/s
    assert e.value.field == "velocity[0]"
    with pytest.raises(InvalidField) as e:
        client.set_goal(waypoints=[(1.0, 0.0, 0.0), (1.0, 1.0, 0.0)])  # times not increasing
    assert e.value.field == "waypoints[1].t"
    assert client.goal() is None
    with pytest.raises(ValueError):
        client.set_goal(1.0)  # no y: refused before any traffic


def test_params_partial_update_and_invalid(client: Client) -> None:
    before = client.params()
    assert isinstance(before, GaitParams)
    # Every typed member is in the server's body (members this client does not know yet stay in raw).
    assert {f.name for f in dataclasses.fields(GaitParams) if f.name != "raw"} <= set(before.raw)
    assert before.step_time() == pytest.approx(
        2 * before.raw["transition"] + before.raw["dual_support"] + before.raw["lift"] + before.raw["land"]
    )
    try:
        after = client.set_params(lift_height=0.07)
        assert after.lift_height == 0.07
        # Only that member changed: the client merges over the current set.
        assert after.raw == {**before.raw, "lift_height": 0.07}
        assert client.params() == after
        after = client.set_params(params={"t_reversal": [0.21, 0.19], "step_y": [0.12, 0.5]})
        assert after.t_reversal == (0.21, 0.19) and after.step_y == (0.12, 0.5)
        assert after.lift_height == 0.07
        with pytest.raises(InvalidField) as e:
            client.set_params(lift=9.0)
        assert e.value.field == "lift" and "lift" in e.value.detail
        with pytest.raises(InvalidField) as e:
            client.set_params(step_x=[0.3, -0.3])  # min over max
        assert e.value.field == "step_x"
        with pytest.raises(InvalidField) as e:
            client.set_params(swing_height=0.07)  # not a gait parameter
        assert e.value.error == "unknown_field" and e.value.field == "swing_height"
        assert client.params() == after
    finally:
        client.set_params(params=before.raw)
    assert client.params() == before


def test_estop_engage_and_release(client: Client) -> None:
    assert client.estop() is False
    try:
        assert client.estop(True) is True
        assert client.estop() is True
        assert client.status().estop is True
    finally:
        assert client.estop(False) is False
    assert client.estop() is False


def test_a_push_reaches_the_robot_and_a_bad_one_names_its_field(client: Client) -> None:
    def pushes() -> float:
        lines = [ln for ln in client.metrics().splitlines() if ln.startswith("pointfoot_pushes_total ")]
        return float(lines[0].split()[1])

    before = pushes()
    sent = client.push([20.0, 0.0, 0.0], 0.05)
    assert sent == {"force": [20.0, 0.0, 0.0], "duration": 0.05, "body": "torso", "point": [0.0, 0.0, 0.0]}
    assert pushes() == before + 1
    for kwargs, field in (({"duration": 0.0}, "duration"), ({"body": "wing"}, "body")):
        with pytest.raises(InvalidField) as e:
            client.push([1.0, 0.0, 0.0], **kwargs)  # type: ignore[arg-type]
        assert e.value.field == field


# --- planning ---------------------------------------------------------------------


@pytest.mark.usefixtures("lipm_planner")
def test_plan_with_lipm_matches_closed_form(client: Client) -> None:
    out = client.plan(PLAN_REQUEST)
    assert out.source == "planner" and out.planner == "lipm" and out.reason is None
    assert out.converged
    x, y = lipm_footstep(PLAN_REQUEST)
    # Same closed form in two languages: agreement to rounding, stated as 1e-12 m.
    assert abs(out.footstep[0] - x) < 1e-12 and abs(out.footstep[1] - y) < 1e-12
    assert out.footstep[2] == 0.0
    assert out.plan["switch_state"].keys() == {"x", "xd", "y", "yd"}


def test_plan_bad_request_is_invalid_field(client: Client) -> None:
    with pytest.raises(InvalidField) as e:
        client.plan({**PLAN_REQUEST, "time_to_switch": -1.0})
    assert e.value.field == "time_to_switch"
    with pytest.raises(InvalidField) as e:
        client.plan({**PLAN_REQUEST, "swing_side": "middle"})
    assert e.value.field == "swing_side"


# --- status streams ---------------------------------------------------------------


def test_zenoh_status_subscription(server: Server) -> None:
    got: list[Status] = []
    three = threading.Event()

    def on_status(s: Status) -> None:
        got.append(s)
        if len(got) >= 3:
            three.set()

    with ZenohClient(server.zenoh, timeout=5.0) as z:
        sub = z.subscribe_status(on_status)
        try:
            # Published at 10 Hz: three in 2 s leaves room for the subscription to propagate.
            assert three.wait(2.0), f"only {len(got)} statuses in 2 s"
        finally:
            sub.close()
        assert sub.closed
        n = len(got)
        time.sleep(0.3)
        assert len(got) == n, "callbacks after close()"
    assert all(s.robot["name"] == "hume" for s in got)
    assert [s.uptime_s for s in got] == sorted(s.uptime_s for s in got)


def test_http_status_stream(server: Server) -> None:
    c = HttpClient(server.http, timeout=5.0)
    t0 = time.monotonic()
    stream = c.stream_status(rate_hz=20.0)
    got = []
    try:
        for s in stream:
            got.append(s)
            if len(got) == 5:
                break
    finally:
        stream.close()
    # 5 events at 20 Hz take ~0.2 s; 3 s is the bound for a loaded machine.
    assert time.monotonic() - t0 < 3.0
    assert all(isinstance(s, Status) for s in got)
    assert got[-1].uptime_s > got[0].uptime_s
    with pytest.raises(InvalidField) as e:
        next(c.stream_status(rate_hz=500.0))
    assert e.value.field == "rate_hz"


# --- no server ----------------------------------------------------------------------


def test_several_robots_each_by_name_over_both_transports(tmp_path: Path) -> None:
    """`serve --robots left,right`: each robot has its own state, reached by
    name over HTTP and by namespace over Zenoh; the default routes are the
    first robot's; an unknown name is NotFound naming it."""
    s = start_server(tmp_path, extra=("--robots", "left,right"))
    try:
        with HttpClient(s.http) as default:
            robots = default.robots()
            assert [(r["name"], r["namespace"]) for r in robots] == [("left", "left"), ("right", "right")]
            with HttpClient(s.http, robot="left") as left, HttpClient(s.http, robot="right") as right:
                right.estop(True)
                right.set_goal(1.0, 0.5)
                assert right.estop() is True and left.estop() is False and default.estop() is False
                assert left.goal() is None and right.goal() is not None
                assert [r["estop"] for r in default.robots()] == [False, True]
                with ZenohClient(s.zenoh, robot="right", timeout=5.0) as zr:
                    assert zr.estop() is True
                    assert zr.robots() == ["left", "right"]
                    zr.estop(False)
                assert right.estop() is False
        with HttpClient(s.http, robot="nobody") as nobody:
            with pytest.raises(NotFound) as e:
                nobody.status()
            assert "nobody" in str(e.value) and e.value.field == "robot"
        with pytest.raises(ValueError):
            HttpClient(s.http, robot="a/b")
    finally:
        stop_server(s)


def test_no_server_fails_fast_and_clearly() -> None:
    port = free_port()  # nothing listens there
    with pytest.raises(ConnectionFailed):
        HttpClient(f"http://127.0.0.1:{port}", timeout=1.0).status()
    t0 = time.monotonic()
    with pytest.raises(PointfootTimeout) as e:
        ZenohClient(f"tcp/127.0.0.1:{port}", timeout=1.0)
    assert time.monotonic() - t0 < 5.0
    assert isinstance(e.value, TimeoutError) and isinstance(e.value, PointfootError)


# --- authentication -----------------------------------------------------------------

TOKEN = "s3cret-token"


@pytest.fixture(scope="class")
def token_server() -> Iterator[Server]:
    """A second server, with an API token; class scope so it runs only beside its own tests."""
    with tempfile.TemporaryDirectory(prefix="pointfoot-client-token-") as tmp:
        s = start_server(Path(tmp), token=TOKEN)
        try:
            yield s
        finally:
            stop_server(s)


class TestToken:
    """A server with an API token: reads are open, mutations need the token."""

    @staticmethod
    def make(kind: str, server: Server, token: str | None) -> Client:
        if kind == "http":
            return HttpClient(server.http, token=token, timeout=5.0)
        return ZenohClient(server.zenoh, token=token, timeout=5.0)

    @pytest.mark.parametrize("kind", ["http", "zenoh"])
    def test_mutations_need_the_token(self, kind: str, token_server: Server) -> None:
        with self.make(kind, token_server, None) as anon:
            assert anon.status().mode in (
                "starting",
                "active",
                "safe",
            )  # reads need no token
            assert anon.goal() is None
            with pytest.raises(Unauthorized) as e:
                anon.set_goal(1.0, 0.0)
            assert e.value.status == 401 and "token" in e.value.detail
            with pytest.raises(Unauthorized):
                anon.set_plugin("planner", "lipm")
            with pytest.raises(Unauthorized):
                anon.clear_goal()
            assert anon.goal() is None and anon.plugin("planner").active.kind == "newton"
        with (
            self.make(kind, token_server, "wrong") as wrong,
            pytest.raises(Unauthorized),
        ):
            wrong.set_goal(1.0, 0.0)
        with self.make(kind, token_server, TOKEN) as authed:
            assert authed.set_goal(1.0, 0.0).point == (1.0, 0.0)
            assert authed.goal() is not None
            authed.clear_goal()
            assert authed.goal() is None


# --- the Python remote planner ---------------------------------------------------------


class RemotePlanner:
    """remote_planner.py as a subprocess, with its output lines read off a thread
    (so a full pipe never blocks it and every wait here has a timeout)."""

    def __init__(self, key: str, connect: str, listen: str | None = None) -> None:
        self.key = key
        extra = ["--listen", listen] if listen else []
        self.proc = subprocess.Popen(
            [sys.executable, str(REMOTE_PLANNER), "--key", key, "--connect", connect, "--verbose", *extra],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.stdout: queue.Queue[str] = queue.Queue()
        self.stderr: queue.Queue[str] = queue.Queue()
        for stream, q in (
            (self.proc.stdout, self.stdout),
            (self.proc.stderr, self.stderr),
        ):
            threading.Thread(target=self._pump, args=(stream, q), daemon=True).start()

    @staticmethod
    def _pump(stream: Any, q: queue.Queue[str]) -> None:
        for line in stream:
            q.put(line.rstrip("\n"))

    def wait_ready(self, timeout: float) -> None:
        try:
            line = self.stderr.get(timeout=timeout)
        except queue.Empty:
            pytest.fail(f"remote_planner.py printed nothing within {timeout} s (rc {self.proc.poll()})")
        assert "serving" in line and self.key in line, line

    def lines(self) -> list[str]:
        out = []
        while True:
            try:
                out.append(self.stdout.get_nowait())
            except queue.Empty:
                return out

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(10.0)


def test_remote_planner_then_fallback_when_killed(server: Server) -> None:
    key = f"hume/planner/pytest-{os.getpid()}"
    c = HttpClient(server.http, timeout=5.0)
    before = c.plugin("planner").active
    c.clear_goal()
    planner = RemotePlanner(key, server.zenoh)
    try:
        planner.wait_ready(15.0)
        try:
            r = c.set_plugin("planner", "remote", key=key, timeout=PLAN_DEADLINE_S)
        except NotFound as e:
            pytest.fail(f"the server has no `remote` planner plugin: {e}")
        assert r.active.kind == "remote" and r.active.params["key"] == key
        assert c.status().plugins["planner"].kind == "remote"
        # The server learns of the planner's queryable asynchronously: plan until it
        # answers (each miss before that is a counted fallback), at most 10 s.
        deadline = time.monotonic() + 10.0
        while True:
            remote = c.plan(PLAN_REQUEST)
            if remote.source == "planner" or time.monotonic() > deadline:
                break
            time.sleep(0.1)
        assert remote.source == "planner", f"never answered by the remote planner: {remote.raw}"
        assert remote.planner == "remote" and remote.converged
        # The robot is controlled meanwhile, and the status shows the remote's plan.
        st = c.status()
        assert st.mode == "active", st.raw
        assert st.last_plan is not None and st.last_plan.source == "planner", st.raw
        assert st.last_plan.planner == "remote" and st.last_plan.footstep == remote.footstep
        # The remote's lines: one per plan it answered (--verbose).
        time.sleep(0.2)
        assert any(key in line and "converged=True" in line for line in planner.lines())

        # The same request through the server's own closed form: flat ground, so the
        # two agree to rounding (stated: 1e-9 m).
        c.set_plugin("planner", "lipm")
        own = c.plan(PLAN_REQUEST)
        assert own.source == "planner" and own.planner == "lipm"
        for a, b in zip(remote.footstep, own.footstep):
            assert abs(a - b) < 1e-9, (remote.footstep, own.footstep)

        # Kill the planner: the next plan is the fallback, and it is counted.
        c.set_plugin("planner", "remote", key=key, timeout=PLAN_DEADLINE_S)
        planner.kill()
        fallbacks = c.status().planner_fallbacks
        t0 = time.monotonic()
        dead = c.plan(PLAN_REQUEST)
        # Bounded by the deadline (plus a debug server's overhead), never a hang.
        assert time.monotonic() - t0 < PLAN_DEADLINE_S + 2.0
        assert dead.source == "fallback" and dead.reason, dead.raw
        st = c.status()
        assert st.planner_fallbacks == fallbacks + 1
        assert st.last_plan is not None and st.last_plan.source == "fallback", st.raw
        assert st.last_plan.reason and st.mode == "active", st.raw
        # The fallback is the LIPM closed form at the CoM height: still a sane step.
        assert all(math.isfinite(v) for v in dead.footstep)
    finally:
        planner.kill()
        c.set_plugin("planner", before.kind, params=before.params)


def cli_plan(request: dict[str, Any]) -> dict[str, Any]:
    """`pointfoot plan` on one request (the server's planners, in-process)."""
    out = subprocess.run(
        [BIN, "plan", "-"], input=json.dumps(request), capture_output=True, text=True, timeout=60, check=False
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.mark.parametrize(
    "surface,planner,tol",
    [
        # Same closed form: rounding only.
        ({"kind": "flat", "params": {"z0": 0.85}}, "lipm", 1e-9),
        # Same RK4, and the same root to the solvers' 1e-8 m/s tolerance (smooth surfaces).
        ({"kind": "waves", "params": {"amplitude": 0.04, "kx": 3.0, "ky": 2.5}}, "newton", 1e-7),
        ({"kind": "plane", "params": {"slope_x": 0.12, "slope_y": -0.07}}, "newton", 1e-7),
    ],
)
def test_remote_planner_protocol_directly(server: Server, surface: dict[str, Any], planner: str, tol: float) -> None:
    """The planner's side of docs/remote-planner.md, queried straight (no server plugin
    involved): the reply members, reply_err on errors, and agreement with `pointfoot plan`."""
    port = free_port()
    key = f"hume/planner/direct-{os.getpid()}"
    rp = RemotePlanner(key, server.zenoh, listen=f"tcp/127.0.0.1:{port}")
    cfg = zenoh.Config.from_json5(
        json.dumps(
            {
                "mode": "peer",
                "connect": {"endpoints": [f"tcp/127.0.0.1:{port}"]},
                "listen": {"endpoints": []},
                "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
            }
        )
    )
    session = None
    try:
        rp.wait_ready(15.0)
        session = zenoh.open(cfg)
        request = {**PLAN_REQUEST, "surface": surface, "terrain": {"kind": "flat", "params": {"z0": 0.0}}}

        def ask(payload: bytes) -> tuple[str, dict[str, Any]]:
            # The planner's queryable propagates asynchronously: a query that got no
            # reply at all is retried, for at most 10 s.
            assert session is not None
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline:
                for reply in session.get(key, payload=payload, timeout=5.0):
                    if reply.ok is not None:
                        return "ok", json.loads(reply.ok.payload.to_bytes())
                    if reply.err is not None:
                        return "err", json.loads(reply.err.payload.to_bytes())
                time.sleep(0.1)
            pytest.fail(f"no reply from {key} within 10 s")

        kind, got = ask(json.dumps(request).encode())
        assert kind == "ok", got
        want = cli_plan({**request, "planner": {"kind": planner, "params": {}}})
        assert got["converged"] is True and want["converged"] is True
        assert len(got["footstep"]) == 3 and len(got["residual"]) == 2 and isinstance(got["iterations"], int)
        for a, b in zip(got["footstep"], want["footstep"]):
            assert abs(a - b) < tol, (got["footstep"], want["footstep"])
        assert max(abs(v) for v in got["residual"]) <= 1e-8
        # Errors are reply_err {error, detail}.
        kind, err = ask(json.dumps({**request, "surface": {"kind": "grid", "params": {}}}).encode())
        assert kind == "err" and err["error"] == "unsupported_surface" and "grid" in err["detail"]
        kind, err = ask(b"not json")
        assert kind == "err" and err["error"] == "bad_request"
    finally:
        if session is not None:
            session.close()
        rp.kill()
