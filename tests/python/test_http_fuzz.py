"""The HTTP API fuzzed from its own OpenAPI document with schemathesis, against
a server whose robot walks (issue 14, bad input).

Three runs against one `pointfoot serve` with an API token:

1. **Rejected, while walking.** Schema-violating requests on every route
   (schemathesis' negative mode). Each must be refused with a documented 4xx
   (`negative_data_rejection`), and together they change nothing: the
   plugins, gait parameters, goal and e-stop read the same afterwards, and
   the robot has kept walking with no fall.
2. **Accepted, while walking.** Schema-valid requests on the routes that do
   not stop a walk by design (every `GET`, the goal, the planner's `POST
   /plan`): no 5xx, every answer matches its schema, and the robot keeps
   walking.
3. **Accepted, the rest.** Schema-valid plugin swaps, gait parameters, modes,
   e-stops and pushes, which may legitimately stop the walk: no 5xx, every
   answer matches its schema, and the server still serves afterwards.

In every run the document must be honest: schemathesis' warnings fail it
(`validation_mismatch` when a route refuses most data its schema allows,
`missing_test_data` on repeated 404s, `low_valid_rate` below 20 %
accepted). The telemetry stream is left out: it never ends, and its one
parameter is checked in tests/e2e. Requests are counted by the server
itself (`pointfoot_http_requests_total`).

Everything is on 127.0.0.1. The fuzzer runs at a lower priority than the
server, and the loop's stale timeout is 50 ms, as in the e2e fault tests: on
this 2-core VM the fuzzer's own load and the VM's stalls would otherwise end
walks for reasons that are not the API's.

Run:  POINTFOOT_BIN=target/debug/pointfoot pytest tests/python/test_http_fuzz.py
      POINTFOOT_FUZZ_EXAMPLES=400 ...   the documented long run (examples per operation)
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from loopback import free_port

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("POINTFOOT_BIN", str(ROOT / "target" / "debug" / "pointfoot"))
TOKEN = "fuzz-token"
EXAMPLES = int(os.environ.get("POINTFOOT_FUZZ_EXAMPLES", "25"))
SEED = int(os.environ.get("POINTFOOT_FUZZ_SEED", "14"))
WALK_TIMEOUT_S = 60.0
ST = shutil.which("schemathesis", path=str(Path(sys.executable).parent)) or shutil.which("schemathesis")

if ST is None:
    pytest.skip("schemathesis is not installed (tests/requirements.txt)", allow_module_level=True)

# Routes whose valid requests stop or change a walk by design (run 3 only).
STATE_CHANGING = [
    "swap_plugin_surface",
    "swap_plugin_planner",
    "swap_plugin_controller",
    "put_params",
    "put_mode",
    "put_estop",
    "post_estop",
    "post_push",
]
# Every route is also under /api/v1/robots/{robot}/: the same rule there.
STATE_CHANGING += [op + "_of_robot" for op in STATE_CHANGING]

WARNINGS = ["missing_auth", "missing_test_data", "validation_mismatch", "low_valid_rate",
            "unused_openapi_auth", "method_not_allowed", "unresolvable_reference", "missing_deserializer"]
CONFIG = """
[warnings]
display = {warnings}
fail-on = true

[checks]
# Rules across fields (ordered [min, max] pairs, increasing waypoint times,
# joint limits of a posture) are in the descriptions, not in JSON Schema, so a
# few valid-looking requests are refused; `low_valid_rate` bounds how many.
positive_data_acceptance.enabled = false
# A body over the size limit is refused with 413.
negative_data_rejection.expected-statuses = [400, 401, 403, 404, 405, 406, 409, 413, 415, 422, 428, 429]
# The API's one DELETE clears a robot's goal, a value at a fixed path, and GET
# then answers `null` by design; schemathesis reads `/robots/{{robot}}/goal` as a
# resource of that robot that should be gone.
use_after_free.enabled = false
"""



@dataclass
class Server:
    proc: subprocess.Popen[bytes]
    http: str
    log: Path

    def log_tail(self, n: int = 40) -> str:
        return "\n".join(self.log.read_text(errors="replace").splitlines()[-n:])


def call(server: Server, method: str, path: str, body: Any = None) -> tuple[int, Any]:
    """One request (5 s time-out): (status, JSON body, or the text for non-JSON)."""
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(server.http + path, data=data, method=method)
    if data is not None:
        req.add_header("Content-Type", "application/json")
    if method != "GET":
        req.add_header("Authorization", f"Bearer {TOKEN}")
    try:
        with urllib.request.urlopen(req, timeout=5.0) as r:
            text = r.read().decode()
            status = r.status
    except urllib.error.HTTPError as e:
        text, status = e.read().decode(), e.code
    try:
        return status, json.loads(text) if text else None
    except json.JSONDecodeError:
        return status, text


def get(server: Server, path: str) -> Any:
    status, body = call(server, "GET", path)
    assert status == 200, f"GET {path}: {status} {body}"
    return body


def metric(server: Server, name: str) -> float:
    text = get(server, "/metrics")
    m = re.search(rf"^{name} (\S+)$", text, re.M)
    assert m, f"/metrics lacks {name}"
    return float(m.group(1))


def snapshot(server: Server) -> dict[str, Any]:
    """What a request could change: the plugins, the gait, the goal, the e-stop."""
    return {
        "plugins": {s["slot"]: s["active"] for s in get(server, "/api/v1/plugins")},
        "params": get(server, "/api/v1/params"),
        "goal": get(server, "/api/v1/goal"),
        "estop": get(server, "/api/v1/estop"),
    }


@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    if not Path(BIN).exists():
        pytest.fail(f"{BIN} not found: build it with `cargo build -p pointfoot` (or set POINTFOOT_BIN)")
    with tempfile.TemporaryDirectory() as tmp:
        port, zport = free_port(), free_port()
        config = Path(tmp) / "server.toml"
        config.write_text("[control]\nplan_deadline = 0.25\nstale_timeout = 0.05\n")
        log = Path(tmp) / "server.log"
        args = [BIN, "serve", "--config", str(config), "--http", f"127.0.0.1:{port}",
                "--zenoh-listen", f"tcp/127.0.0.1:{zport}", "--api-token", TOKEN]
        env = {k: v for k, v in os.environ.items() if k != "POINTFOOT_API_TOKEN"}
        with open(log, "wb") as out:
            proc = subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT, env=env)
        s = Server(proc, f"http://127.0.0.1:{port}", log)
        try:
            deadline = time.monotonic() + 30.0
            while True:
                if proc.poll() is not None:
                    pytest.fail(f"pointfoot serve exited with {proc.returncode}:\n{s.log_tail()}")
                try:
                    get(s, "/api/v1/status")
                    break
                except (OSError, AssertionError):
                    if time.monotonic() > deadline:
                        pytest.fail(f"no /api/v1/status within 30 s:\n{s.log_tail()}")
                    time.sleep(0.2)
            yield s
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(10.0)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(5.0)


def wait_for(what: str, ok: Any, timeout: float, server: Server) -> None:
    deadline = time.monotonic() + timeout
    while not ok():
        if time.monotonic() > deadline:
            pytest.fail(f"{what} within {timeout} s:\n{server.log_tail()}")
        time.sleep(0.2)


# The routes again under /api/v1/robots/{robot}/: the same handlers, fuzzed
# once by `test_the_per_robot_routes_keep_the_same_rules`, not in every run.
PER_ROBOT = "^/api/v1/robots/"


def fuzz(
    server: Server,
    tmp: Path,
    name: str,
    args: list[str],
    warnings: list[str] = WARNINGS,
    examples: int = EXAMPLES,
    per_robot: bool = False,
) -> int:
    """One schemathesis run; fails the test on any failure or warning. Returns the requests served.
    `per_robot`: the per-robot copies of the routes only, else all but them."""
    config = tmp / "schemathesis.toml"
    config.write_text(CONFIG.format(warnings=json.dumps(warnings)))
    before = metric(server, "pointfoot_http_requests_total")
    cmd = [ST, "--config-file", str(config), "run", f"{server.http}/openapi.json", "--url", server.http,
           "-H", f"Authorization: Bearer {TOKEN}", "--exclude-path", "/api/v1/telemetry",
           "--exclude-path", "/api/v1/robots/{robot}/telemetry",
           "--max-examples", str(examples), "--seed", str(SEED), "--workers", "1",
           "--request-timeout", "10", "--no-color",
           "--include-path-regex" if per_robot else "--exclude-path-regex", PER_ROBOT, *args]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=1200,
                         preexec_fn=lambda: os.nice(10), cwd=tmp)
    served = int(metric(server, "pointfoot_http_requests_total") - before)
    out = run.stdout + run.stderr
    print(f"--- {name}: {served} requests ---\n{out[-3000:]}")
    assert run.returncode == 0, f"{name}: schemathesis failed (exit {run.returncode}):\n{out[-12000:]}"
    assert server.proc.poll() is None, f"{name}: the server died:\n{server.log_tail()}"
    return served


def walking(server: Server) -> dict[str, Any]:
    return get(server, "/api/v1/status")


def test_schema_violating_requests_are_refused_and_change_nothing_while_walking(
    server: Server, tmp_path: Path
) -> None:
    # Refused (409) until the start-up has the robot hanging still in its harness.
    started = lambda: call(server, "PUT", "/api/v1/mode", {"mode": "start"})[0] == 200  # noqa: E731
    wait_for("`mode start` accepted", started, 20.0, server)
    wait_for("the walk's first steps", lambda: walking(server)["steps"] >= 3, WALK_TIMEOUT_S, server)
    before = snapshot(server)
    steps, falls = walking(server)["steps"], metric(server, "pointfoot_falls_total")
    # DELETE /goal has no body or query to make invalid: schemathesis sends it
    # once with a stray content type, which is a valid request that clears the
    # goal, and otherwise only without its token (401, no missing auth). Its
    # refusal without the token is checked in runs 2 and 3 (`ignored_auth`).
    no_auth = [w for w in WARNINGS if w != "missing_auth"]
    args = ["--mode", "negative", "--exclude-operation-id", "delete_goal",
            "--exclude-operation-id", "delete_goal_of_robot"]
    served = fuzz(server, tmp_path, "rejected", args, no_auth)
    assert served >= 500, served
    after = snapshot(server)
    changed = {k: (before[k], after[k]) for k in before if before[k] != after[k]}
    assert not changed, f"a refused request changed the server's state: {changed}"
    s = walking(server)
    assert s["walking"], f"the walk ended: {s['phase']}\n{server.log_tail()}"
    assert s["steps"] > steps and metric(server, "pointfoot_falls_total") == falls


def test_valid_requests_that_keep_a_walk_are_served_while_walking(server: Server, tmp_path: Path) -> None:
    s = walking(server)
    assert s["walking"], s["phase"]
    steps, falls = s["steps"], metric(server, "pointfoot_falls_total")
    args = ["--mode", "positive", *[a for op in STATE_CHANGING for a in ("--exclude-operation-id", op)]]
    # Few routes here take data (goal, plan, terrain): more examples each.
    served = fuzz(server, tmp_path, "accepted while walking", args, examples=8 * EXAMPLES)
    assert served >= 500, served
    s = walking(server)
    assert s["walking"], f"the walk ended: {s['phase']}\n{server.log_tail()}"
    assert s["steps"] > steps and metric(server, "pointfoot_falls_total") == falls


def test_the_per_robot_routes_keep_the_same_rules(server: Server, tmp_path: Path) -> None:
    """`/api/v1/robots/{robot}/...`: invalid requests refused, valid ones served
    while walking (the state-changing ones left to the runs above)."""
    wait_for("the walk", lambda: walking(server)["walking"], WALK_TIMEOUT_S, server)
    keep = [a for op in STATE_CHANGING for a in ("--exclude-operation-id", op)]
    no_auth = [w for w in WARNINGS if w != "missing_auth"]
    fuzz(server, tmp_path, "per robot, rejected", ["--mode", "negative", "--exclude-operation-id",
         "delete_goal_of_robot", *keep], no_auth, examples=5, per_robot=True)
    fuzz(server, tmp_path, "per robot, accepted", ["--mode", "positive", *keep], examples=5, per_robot=True)
    s = walking(server)
    assert s["walking"], f"the walk ended: {s['phase']}\n{server.log_tail()}"


def test_valid_state_changing_requests_are_served(server: Server, tmp_path: Path) -> None:
    args = ["--mode", "positive", *[a for op in STATE_CHANGING for a in ("--include-operation-id", op)]]
    fuzz(server, tmp_path, "accepted, state-changing", args)
    assert get(server, "/api/v1/status")["uptime_s"] > 0
