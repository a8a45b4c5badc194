"""The browser dashboard (server/assets/dashboard, served at `/`) against a
live `pointfoot serve`, driven in Debian's Chromium through Playwright.

It opens the page, sees the live status move (ticks, CoM), starts the walk
with the page's button and sees the steps count up, sets a goal by clicking
the top view, swaps the planner through the form generated from its JSON
schema (and sees the server's error next to a bad parameter), pushes the
robot, engages and releases the e-stop, survives a server restart (onto one
that wants an API token, which the page's token field supplies and keeps),
and saves screenshots: flat ground, and the paper's platform.

The tests run in order on one server and one browser page; each one starts
from where the one before left the robot. About 30 s with a debug build.

Everything is on 127.0.0.1: the server gets `--http 127.0.0.1:<port>
--zenoh-listen tcp/127.0.0.1:<port>` on free ports, and the browser only
loads that origin (the page has no external resources). Every wait is
bounded. Playwright drives the system Chromium (`/usr/bin/chromium`, or
POINTFOOT_CHROMIUM); `playwright install` is never needed. Without a
Chromium the module is skipped, unless POINTFOOT_REQUIRE_BROWSER is set (as
scripts/test.sh does), which makes it an error.

Run:  POINTFOOT_BIN=target/debug/pointfoot pytest tests/python/test_dashboard.py
      POINTFOOT_SCREENSHOTS=docs/figures/dashboard ...   also writes flat.png and platform.png there
      POINTFOOT_DASHBOARD_DIR=server/assets/dashboard ... serves the page from disk (no rebuild)
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import tempfile
import time
import urllib.error
import urllib.request
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from loopback import free_port

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("POINTFOOT_BIN", str(ROOT / "target" / "debug" / "pointfoot"))
CHROMIUM = os.environ.get("POINTFOOT_CHROMIUM", "/usr/bin/chromium")
SCREENSHOTS = os.environ.get("POINTFOOT_SCREENSHOTS")
DASHBOARD_DIR = os.environ.get("POINTFOOT_DASHBOARD_DIR")

if not Path(CHROMIUM).exists():
    if os.environ.get("POINTFOOT_REQUIRE_BROWSER"):
        raise RuntimeError(f"no Chromium at {CHROMIUM}: the test suite needs it (apt-get install chromium)")
    pytest.skip(
        f"no Chromium at {CHROMIUM} (apt-get install chromium, or set POINTFOOT_CHROMIUM)",
        allow_module_level=True,
    )
if os.environ.get("POINTFOOT_REQUIRE_BROWSER"):
    import playwright.sync_api as sync_api
else:
    sync_api = pytest.importorskip("playwright.sync_api", reason="the playwright package is not installed")

# A debug server on a loaded machine plans slowly; as in test_client.py.
PLAN_DEADLINE_S = 0.25
# The real-time robot is lowered from its harness, handed over and released
# before its first step: a few seconds, more on a slow debug build.
WALK_TIMEOUT_S = 60.0
VIEWPORT = {"width": 1600, "height": 1000}



@dataclass
class Server:
    proc: subprocess.Popen[bytes]
    http: str
    http_port: int
    zenoh_port: int
    log: Path
    config: Path
    token: str | None = None

    def log_tail(self, n: int = 40) -> str:
        return "\n".join(self.log.read_text(errors="replace").splitlines()[-n:])


def start_server(
    tmp: Path,
    http_port: int | None = None,
    zenoh_port: int | None = None,
    token: str | None = None,
    extra_config: str = "",
) -> Server:
    """`pointfoot serve` on loopback ports (with `token`: auth on; `extra_config`: more TOML);
    waits up to 30 s for the status."""
    if not Path(BIN).exists():
        pytest.fail(f"{BIN} not found: build it with `cargo build -p pointfoot` (or set POINTFOOT_BIN)")
    http_port = http_port or free_port()
    zenoh_port = zenoh_port or free_port()
    config = tmp / "server.toml"
    config.write_text(f"[control]\nplan_deadline = {PLAN_DEADLINE_S}\n{extra_config}")
    log = tmp / f"server-{http_port}-{time.monotonic_ns()}.log"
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
    if DASHBOARD_DIR:
        args += ["--dashboard-dir", str(Path(DASHBOARD_DIR).resolve())]
    if token is not None:
        args += ["--api-token", token]
    with log.open("wb") as out:
        proc = subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT, env=env)
    server = Server(proc, f"http://127.0.0.1:{http_port}", http_port, zenoh_port, log, config, token)
    deadline = time.monotonic() + 30.0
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
            pytest.fail(f"pointfoot serve did not answer within 30 s:\n{server.log_tail()}")
        time.sleep(0.1)


def stop_server(server: Server) -> None:
    """SIGTERM, then SIGKILL after 10 s."""
    if server.proc.poll() is None:
        server.proc.send_signal(signal.SIGTERM)
        try:
            server.proc.wait(10.0)
        except subprocess.TimeoutExpired:
            server.proc.kill()
            server.proc.wait(5.0)


def call(server: Server, method: str, path: str, body: Any = None) -> tuple[int, Any]:
    """One API request (5 s time-out): (status, JSON body or None)."""
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(server.http + path, data=data, method=method)
    if data is not None:
        req.add_header("Content-Type", "application/json")
    if server.token is not None and method != "GET":
        req.add_header("Authorization", f"Bearer {server.token}")
    try:
        with urllib.request.urlopen(req, timeout=5.0) as r:
            text = r.read()
            return r.status, json.loads(text) if text else None
    except urllib.error.HTTPError as e:
        text = e.read()
        return e.code, json.loads(text) if text else None


def status(server: Server) -> dict[str, Any]:
    code, s = call(server, "GET", "/api/v1/status")
    assert code == 200, s
    return s


def wait_for(what: str, cond: Callable[[], Any], timeout: float, every: float = 0.2) -> Any:
    """Polls `cond` until it is truthy (at most `timeout` s); its value."""
    deadline = time.monotonic() + timeout
    while True:
        v = cond()
        if v:
            return v
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(every)


def save_screenshot(page: Any, shots: Path, name: str) -> Path:
    out = shots / name
    page.screenshot(path=str(out), full_page=True)
    if SCREENSHOTS:
        Path(SCREENSHOTS).mkdir(parents=True, exist_ok=True)
        shutil.copyfile(out, Path(SCREENSHOTS) / name)
    return out


# --- fixtures ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tmp() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="pointfoot-dashboard-") as d:
        yield Path(d)


@pytest.fixture(scope="module")
def shots(tmp: Path) -> Path:
    d = tmp / "screenshots"
    d.mkdir()
    return d


@pytest.fixture(scope="module")
def server(tmp: Path) -> Iterator[Server]:
    s = start_server(tmp)
    holder = {"server": s}
    try:
        yield s
    finally:
        stop_server(holder["server"])


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"], timeout=30_000)
        try:
            yield b
        finally:
            b.close()


@dataclass
class Page:
    page: Any
    errors: list[str]
    requests: list[str]


@pytest.fixture(scope="module")
def page(browser: Any, server: Server) -> Iterator[Page]:
    context = browser.new_context(viewport=VIEWPORT)
    pg = context.new_page()
    pg.set_default_timeout(15_000)
    errors: list[str] = []
    requests: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    # Console errors of the page's own code; a refused request (the 4xx the tests provoke) is not one.
    pg.on(
        "console",
        lambda m: (
            errors.append(m.text)
            if m.type == "error" and not m.text.startswith("Failed to load resource")
            else None
        ),
    )
    pg.on("request", lambda r: requests.append(r.url))
    pg.goto(server.http + "/", wait_until="load")
    try:
        yield Page(pg, errors, requests)
    finally:
        context.close()


def text(page: Page, selector: str) -> str:
    return str(page.page.inner_text(selector)).strip()


def number(page: Page, selector: str) -> float:
    t = text(page, selector)
    try:
        return float(t.split()[0])
    except (ValueError, IndexError):
        return float("nan")


def page_wait(page: Page, what: str, js: str, timeout: float, arg: Any = None) -> None:
    try:
        page.page.wait_for_function(js, arg=arg, timeout=timeout * 1000, polling=100)
    except sync_api.TimeoutError as e:
        raise AssertionError(f"timed out after {timeout} s waiting for {what}") from e


# --- the tests, in order on one server and one page ---------------------------------------


def test_the_page_loads_from_the_server_and_streams_the_status(page: Page, server: Server) -> None:
    origin = server.http + "/"
    page_wait(page, "the live status", "document.getElementById('conn').textContent === 'live'", 15)
    tick0 = number(page, "#tick")
    page_wait(
        page, "the tick count to move", f"Number(document.getElementById('tick').textContent) > {tick0}", 5
    )
    assert number(page, "#tick") > tick0
    s = status(server)
    page_wait(
        page,
        "the server's mode on the page",
        "(a) => document.getElementById('mode').textContent.startsWith(a)",
        5,
        arg=status(server)["mode"],
    )
    assert text(page, "#phase") != "–"
    assert text(page, "#stance") in ("left", "right")
    for sel in ("#com-x", "#com-y", "#com-z"):
        assert text(page, sel) != "–", sel
    assert abs(number(page, "#com-z") - s["robot"]["com"][2]) < 0.2
    # The uPlot bundle and the page's own files came from the server, nothing from elsewhere.
    assert page.page.evaluate("typeof uPlot") == "function"
    foreign = [u for u in page.requests if not u.startswith(origin) and not u.startswith("data:")]
    assert not foreign, foreign
    assert not page.errors, page.errors


def test_the_plugin_forms_follow_the_schemas(page: Page, server: Server) -> None:
    code, slots = call(server, "GET", "/api/v1/plugins")
    assert code == 200
    for view in slots:
        slot = view["slot"]
        sel = f"#plugin-{slot}-kind"
        page.page.wait_for_selector(sel)
        options = page.page.eval_on_selector_all(f"{sel} option", "os => os.map(o => o.value)")
        assert options == [p["name"] for p in view["available"]], slot
        assert page.page.input_value(sel) == view["active"]["kind"]
        active = next(p for p in view["available"] if p["name"] == view["active"]["kind"])
        for name in active["params"].get("properties", {}):
            assert page.page.locator(f"#plugin-{slot}-{name}-row").count() == 1, (slot, name)


def test_start_walks_and_the_steps_count_up(page: Page, server: Server) -> None:
    com0 = [text(page, s) for s in ("#com-x", "#com-y", "#com-z")]
    page.page.click("#btn-start")
    page_wait(
        page, "the mode request to be accepted", "document.getElementById('mode-error').textContent === ''", 5
    )
    assert text(page, "#mode-error") == ""
    wait_for("the robot to walk", lambda: status(server)["walking"], WALK_TIMEOUT_S, 0.5)
    steps0 = number(page, "#steps")
    page_wait(
        page,
        "three more steps on the page",
        f"Number(document.getElementById('steps').textContent) >= {steps0 + 3}",
        30,
    )
    assert status(server)["steps"] >= steps0 + 3
    assert [text(page, s) for s in ("#com-x", "#com-y", "#com-z")] != com0
    assert not text(page, "#banner-fall").strip() or page.page.is_hidden("#banner-fall")


def test_a_click_on_the_top_view_sets_the_goal(page: Page, server: Server) -> None:
    box = page.page.locator("#topview").bounding_box()
    assert box is not None
    px, py = box["width"] * 0.5 + 60, box["height"] * 0.5 - 40
    want = page.page.evaluate(f"window.pointfoot.topToWorld({px}, {py})")
    before = call(server, "GET", "/api/v1/goal")[1]  # `start` set one: where the robot stood
    page.page.mouse.click(box["x"] + px, box["y"] + py)

    def goal() -> Any:
        code, g = call(server, "GET", "/api/v1/goal")
        return g if code == 200 and g.get("point") and g != before else None

    g = wait_for("the goal from the click", goal, 5)
    assert abs(g["point"][0] - want[0]) < 0.1 and abs(g["point"][1] - want[1]) < 0.1, (g, want)
    page_wait(
        page,
        "the goal on the page",
        "(a) => document.getElementById('goal-point').textContent.includes(a)",
        5,
        arg=f"{g['point'][0]:.2f}",
    )
    assert text(page, "#goal-error") == ""


def test_the_flat_screenshot(page: Page, server: Server, shots: Path) -> None:
    # A goal ahead and a few more steps, so the top view has a path and footsteps.
    s = status(server)
    com = s["robot"]["com"]
    assert call(server, "PUT", "/api/v1/goal", {"point": [com[0] + 0.6, com[1] + 0.3]})[0] == 200
    steps = s["steps"]
    wait_for("a few more steps", lambda: status(server)["steps"] >= steps + 12, 30, 0.5)
    page_wait(page, "a plan in the phase portraits", "!!(window.pointfoot.latest() || {}).last_plan", 5)
    out = save_screenshot(page.page, shots, "flat.png")
    assert out.stat().st_size > 20_000
    assert not page.errors, page.errors


def test_the_planner_swaps_through_its_form_and_shows_the_servers_errors(page: Page, server: Server) -> None:
    code, view = call(server, "GET", "/api/v1/plugins/planner")
    assert code == 200
    before = view["active"]["kind"]

    # A planner other than the active one, with a numeric parameter that has a lower bound.
    def bounded(p: dict[str, Any]) -> str | None:
        for name, s in p["params"].get("properties", {}).items():
            if s.get("type") == "number" and ("exclusiveMinimum" in s or "minimum" in s):
                return name
        return None

    other = next(p for p in view["available"] if p["name"] not in (before, "remote") and bounded(p))
    name = "tolerance" if "tolerance" in other["params"]["properties"] else bounded(other)
    assert name is not None
    s = other["params"]["properties"][name]
    bad = float(s.get("exclusiveMinimum", s.get("minimum"))) - 1.0
    # What the server says about it, asked directly (not applied: it is refused).
    code, err = call(server, "PUT", "/api/v1/plugins/planner", {"kind": other["name"], "params": {name: bad}})
    assert code == 422 and err["field"] == f"params.{name}", err

    page.page.select_option("#plugin-planner-kind", other["name"])
    page.page.fill(f"#plugin-planner-{name}", str(bad))
    page.page.click("#plugin-planner-apply")
    error = f"#plugin-planner-{name}-error"
    page_wait(
        page, "the error next to the field", f"document.querySelector('{error}').textContent.length > 0", 10
    )
    assert err["detail"] in text(page, error)
    assert call(server, "GET", "/api/v1/plugins/planner")[1]["active"]["kind"] == before

    good = s.get("default", 1e-3)
    page.page.fill(f"#plugin-planner-{name}", str(good))
    page.page.click("#plugin-planner-apply")
    page_wait(
        page,
        "the swap",
        "document.querySelector('#plugin-planner-result').textContent.startsWith('applied')",
        10,
    )
    assert text(page, error) == ""
    active = call(server, "GET", "/api/v1/plugins/planner")[1]["active"]
    assert active["kind"] == other["name"]
    assert abs(float(active["params"][name]) - float(good)) <= 1e-12 * max(1.0, abs(float(good)))
    page_wait(
        page,
        "the new planner in the form",
        "(a) => document.querySelector('#plugin-planner-active').textContent.endsWith(': ' + a)",
        10,
        arg=other["name"],
    )

    # And back, with the form prefilled from the active plugin's parameters.
    page.page.select_option("#plugin-planner-kind", before)
    page.page.click("#plugin-planner-apply")
    page_wait(
        page,
        "the swap back",
        "(a) => document.querySelector('#plugin-planner-active').textContent.endsWith(': ' + a)",
        10,
        arg=before,
    )
    assert call(server, "GET", "/api/v1/plugins/planner")[1]["active"]["kind"] == before


def test_push_buttons_push_the_robot(page: Page, server: Server) -> None:
    def pushes() -> float:
        with urllib.request.urlopen(server.http + "/metrics", timeout=5.0) as r:
            m = re.search(r"^pointfoot_pushes_total (\S+)$", r.read().decode(), re.M)
        return float(m.group(1)) if m else -1.0

    n0 = pushes()
    page.page.fill("#push-force", "15")
    page.page.fill("#push-duration", "-1")
    page.page.click("#btn-push-fwd")
    page_wait(
        page, "the push's error", "document.getElementById('push-error').textContent.includes('duration')", 5
    )
    page.page.fill("#push-duration", "0.1")
    page.page.click("#btn-push-left")
    wait_for("the push", lambda: pushes() >= n0 + 1, 5)
    page_wait(page, "the error to go", "document.getElementById('push-error').textContent === ''", 5)


def test_the_e_stop_button(page: Page, server: Server) -> None:
    assert page.page.is_hidden("#banner-estop")
    page.page.click("#btn-estop")
    wait_for("the e-stop", lambda: status(server)["estop"], 5)
    page_wait(page, "the e-stop banner", "!document.getElementById('banner-estop').hidden", 5)
    assert "E-STOP" in text(page, "#banner-estop")
    # A start is refused while it is engaged, with the server's reason on the page.
    page.page.click("#btn-start")
    page_wait(page, "the refusal", "document.getElementById('mode-error').textContent.includes('e-stop')", 5)
    page.page.click("#btn-estop-release")
    wait_for("the release", lambda: not status(server)["estop"], 5)
    page_wait(page, "the banner to go", "document.getElementById('banner-estop').hidden", 5)


def test_the_page_survives_a_server_restart(page: Page, server: Server, tmp: Path) -> None:
    # The planner slot left on another kind (through the form, which then shows it), so
    # that the reloaded form tells the new server (on its start-up planner) from the old.
    code, view = call(server, "GET", "/api/v1/plugins/planner")
    first = view["active"]["kind"]
    other = next(p["name"] for p in view["available"] if p["name"] not in (first, "remote"))
    page.page.select_option("#plugin-planner-kind", other)
    page.page.click("#plugin-planner-apply")
    page_wait(
        page,
        "the swap",
        "(a) => document.querySelector('#plugin-planner-active').textContent.endsWith(': ' + a)",
        10,
        arg=other,
    )
    old_ticks = status(server)["ticks"]["ticks"]
    stop_server(server)
    page_wait(page, "the disconnected banner", "!document.getElementById('banner-disconnected').hidden", 10)
    # The new server wants a token on its mutating routes.
    token = "dashboard-test-token"
    restarted = start_server(tmp, server.http_port, server.zenoh_port, token=token)
    server.proc = restarted.proc  # the module fixture stops this one
    server.log = restarted.log
    server.token = token
    page_wait(page, "the reconnection", "document.getElementById('banner-disconnected').hidden", 20)
    # The new server counts its ticks from zero (the numbers are redrawn a little after the banner).
    tick_js = "Number(document.getElementById('tick').textContent)"
    page_wait(page, "ticks from the new server", f"{tick_js} < {old_ticks}", 5)
    tick0 = number(page, "#tick")
    page_wait(page, "the new server's ticks to move", f"{tick_js} > {tick0}", 5)
    page_wait(
        page,
        "the plugin forms reloaded",
        "(a) => document.querySelector('#plugin-planner-active').textContent.endsWith(': ' + a)",
        10,
        arg=first,
    )


def test_the_token_field(page: Page, server: Server) -> None:
    assert server.token is not None
    page.page.fill("#token", "")
    page.page.click("#btn-goal-clear")
    page_wait(
        page, "the refusal", "document.getElementById('goal-error').textContent.includes('unauthorized')", 5
    )
    page.page.fill("#token", server.token)
    page.page.click("#btn-goal-clear")
    page_wait(
        page, "the request with the token", "document.getElementById('goal-error').textContent === ''", 5
    )
    assert call(server, "GET", "/api/v1/goal") == (200, None)
    # Kept in the browser: a reload has it.
    page.page.reload(wait_until="load")
    page_wait(page, "the live status", "document.getElementById('conn').textContent === 'live'", 15)
    assert page.page.input_value("#token") == server.token


PLATFORM = {"rise": 0.07, "direction": [1.0, 0.0], "start": 0.5, "ramp": 0.3, "top": 0.6}


def test_the_platform_screenshot(page: Page, server: Server, shots: Path, tmp: Path) -> None:
    """The paper's platform (docs/walking/platform.toml), the goal moving across it.

    The server's `[terrain]` makes the platform the world: the simulated
    ground, the height map and, raised by the CoM height, the CoM surface.
    """
    stop_server(server)  # one control loop on the machine at a time
    params = ", ".join(f"{k} = {json.dumps(v)}" for k, v in PLATFORM.items())
    s = start_server(tmp, extra_config=f'[terrain]\nkind = "platform"\nparams = {{ {params} }}\n')
    server.proc, server.log, server.http, server.token = s.proc, s.log, s.http, s.token
    page.page.goto(server.http + "/", wait_until="load")
    page_wait(page, "the live status", "document.getElementById('conn').textContent === 'live'", 15)
    assert call(server, "GET", "/api/v1/plugins/surface")[1]["active"]["kind"] == "platform"
    # Refused (409) until the start-up has the robot hanging still in its harness.
    wait_for("`mode start` accepted",
             lambda: call(server, "PUT", "/api/v1/mode", {"mode": "start"})[0] == 200, 20.0, 0.1)
    wait_for("the robot to walk", lambda: status(server)["walking"], WALK_TIMEOUT_S, 0.5)
    com = status(server)["robot"]["com"]
    goal = {"waypoints": [{"t": 0.0, "point": [com[0], com[1]]}, {"t": 8.0, "point": [com[0] + 1.6, com[1]]}]}
    assert call(server, "PUT", "/api/v1/goal", goal)[0] == 200
    wait_for(
        "the CoM onto the platform",
        lambda: status(server)["robot"]["com"][0] > 0.9 or status(server).get("fall"),
        40,
        0.5,
    )
    # The page follows a swap made by another client, and draws the surface's parameters.
    page_wait(
        page,
        "the surface form to show the platform",
        "(a) => document.querySelector('#plugin-surface-active').textContent.endsWith(': ' + a)",
        10,
        arg="platform",
    )
    page.page.click("#plugin-surface-details > summary")
    assert page.page.is_visible("#plugin-surface-rise")
    assert page.page.input_value("#plugin-surface-rise") == "0.07"
    page_wait(
        page,
        "the platform in the height map",
        "document.getElementById('terrain-range').textContent.includes('0.070')",
        10,
    )
    page_wait(page, "the page", "document.getElementById('banner-disconnected').hidden", 5)
    out = save_screenshot(page.page, shots, "platform.png")
    assert out.stat().st_size > 20_000


def test_the_robot_picker_drives_the_robot_it_names(browser: Any, tmp: Path) -> None:
    """A server with two robots: the page shows a picker; picking `b` reloads
    the page on `b`, whose e-stop the button then engages, and `a`'s stays off."""
    d = tmp / "fleet"
    d.mkdir()
    s = start_server(d, extra_config='[[robots]]\nname = "a"\n[[robots]]\nname = "b"\n')
    context = browser.new_context(viewport=VIEWPORT)
    try:
        pg = context.new_page()
        pg.set_default_timeout(15_000)
        page = Page(pg, [], [])
        pg.on("pageerror", lambda e: page.errors.append(str(e)))
        pg.goto(s.http + "/", wait_until="load")
        page_wait(page, "the picker", "!document.getElementById('robot-picker').hidden", 15)
        options = pg.eval_on_selector_all("#robot-picker option", "os => os.map(o => o.value)")
        assert options == ["a", "b"]
        assert pg.input_value("#robot-picker") == "a"
        with pg.expect_navigation():
            pg.select_option("#robot-picker", "b")
        assert pg.url.endswith("?robot=b"), pg.url
        page_wait(page, "the live status", "document.getElementById('conn').textContent === 'live'", 15)
        assert pg.input_value("#robot-picker") == "b"
        pg.click("#btn-estop")
        wait_for("b's e-stop", lambda: call(s, "GET", "/api/v1/robots/b/estop")[1]["engaged"], 5)
        page_wait(page, "the e-stop banner", "!document.getElementById('banner-estop').hidden", 5)
        assert call(s, "GET", "/api/v1/robots/a/estop")[1]["engaged"] is False
        pg.click("#btn-estop-release")
        wait_for("b's release", lambda: not call(s, "GET", "/api/v1/robots/b/estop")[1]["engaged"], 5)
        assert page.errors == []
    finally:
        context.close()
        stop_server(s)
