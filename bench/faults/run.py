#!/usr/bin/env python3
"""Faults and load while walking, long versions (docs/reliability.md).

The server and the bridge run as separate release processes on loopback,
real time, Hume walking on flat ground. Standard library only.

    python3 bench/faults/run.py lossy  [--steps 500] [--repeat N]  # 5 % loss + 2 ms stalls, both ways
    python3 bench/faults/run.py perfect [--steps 500] [--repeat N] # the same walk on a perfect link
    python3 bench/faults/run.py sweep  [--seconds 60]     # heavier faults: where it stops walking
    python3 bench/faults/run.py bridge-kill [--trials 20] # safe-mode latency after the bridge dies
    python3 bench/faults/run.py load [--seconds 60] [--clients 200] [--streams 50] [--stalled 10]
        # HTTP clients and SSE streams (some never read) against an embedded walking robot
    python3 bench/faults/run.py soak [--seconds 3600] [--every 5] [--seed 1] [--embedded]
        # random swaps, goals, gait changes and pushes while walking; falls caught and restarted

`--stale-timeout S` sets the server's control.stale_timeout (default 10 ms).
Each prints one JSON line per run and a table at the end.
"""

import argparse
import json
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.environ.get("POINTFOOT_BIN", os.path.join(ROOT, "target", "release", "pointfoot"))
ROBOT = os.path.join(ROOT, "deploy", "robots", "hume", "hume.toml")
PACER = os.path.join(os.path.dirname(BIN), "examples", "pacer")
HTTP_LOAD = os.path.join(os.path.dirname(BIN), "examples", "http_load")
# control.stale_timeout of the server, s (None: its default, 10 ms).
STALE_TIMEOUT = None


class Pacer:
    """The machine's own misses in the same window: an empty paced 1 kHz loop
    (server/examples/pacer.rs), if it is built."""

    def __init__(self, seconds):
        self.p = None
        if os.path.exists(PACER):
            self.p = subprocess.Popen([PACER, "--seconds", str(int(seconds))],
                                      stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)

    def result(self, full):
        """Its figures if the run lasted its whole window, else none (it is stopped)."""
        if not self.p:
            return {}
        if not full:
            self.p.kill()
            self.p.wait()
            return {"pacer_misses": None, "pacer_stalled_ms": None}
        try:
            out, _ = self.p.communicate(timeout=60)
            r = json.loads(out.strip().splitlines()[-1])["pacer"]
        except (subprocess.TimeoutExpired, IndexError, ValueError, KeyError):
            # The run's own figures matter more than the baseline's.
            self.p.kill()
            return {"pacer_misses": None, "pacer_stalled_ms": None}
        return {"pacer_misses": r["deadline_misses"], "pacer_stalled_ms": r["stalled_ms"]}


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def get(port, path):
    with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=10) as r:
        body = r.read().decode()
    return json.loads(body) if path != "/metrics" else body


def put(port, path, body, method="PUT"):
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(
        f"http://127.0.0.1:{port}{path}", data=data, method=method,
        headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=10) as r:
        text = r.read().decode()
    return json.loads(text) if text else None


def wait(port, what, cond, within):
    t0 = time.time()
    last = None
    while time.time() - t0 < within:
        try:
            last = get(port, "/api/v1/status")
            if cond(last):
                return last
        except OSError:
            pass
        time.sleep(0.05)
    raise RuntimeError(f"waited {within} s for {what}; last {json.dumps(last)[:400]}")


def faults_toml(loss, spike_p, spike_ms, seed=1):
    side = f"drop = {loss}\nspike_probability = {spike_p}\nspike_ms = {spike_ms}\n"
    return f"[faults.link]\nseed = {seed}\n[faults.link.state]\n{side}[faults.link.command]\n{side}"


class Pair:
    """`pointfoot serve` (external bridge, real time) and `pointfoot bridge`;
    with `embedded`, the server alone with its embedded bridge."""

    def __init__(self, tmp, bridge_toml="", embedded=False):
        self.tmp = tmp
        self.http, self.zenoh = free_port(), free_port()
        cfg = os.path.join(tmp, "server.toml")
        with open(cfg, "w") as f:
            if not embedded:
                f.write('[bridge]\nmode = "external"\ntiming = "real_time"\n')
            if STALE_TIMEOUT:
                f.write(f"[control]\nstale_timeout = {STALE_TIMEOUT}\n")
        self.server = subprocess.Popen(
            [BIN, "serve", "--config", cfg, "--http", f"127.0.0.1:{self.http}",
             "--zenoh-listen", f"tcp/127.0.0.1:{self.zenoh}"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.bridge_toml = bridge_toml
        self.bridge = None
        wait(self.http, "the server", lambda s: True, 20)
        if not embedded:
            self.start_bridge()

    def start_bridge(self):
        cfg = os.path.join(self.tmp, "bridge.toml")
        with open(cfg, "w") as f:
            f.write(f'robot = "{ROBOT}"\n{self.bridge_toml}\n[timing]\nmode = "real_time"\n'
                    f'[network]\nlisten = []\nconnect = ["tcp/127.0.0.1:{self.zenoh}"]\n')
        self.bridge = subprocess.Popen(
            [BIN, "bridge", "--config", cfg, "--run-for", "3600"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def start_walking(self):
        wait(self.http, "the posture", lambda s: s["mode"] == "active" and s["phase"] == "held"
             and s["robot"]["time"] > 2.5, 60)
        put(self.http, "/api/v1/mode", {"mode": "start"})
        return wait(self.http, "walking", lambda s: s["steps"] >= 2 or s.get("fall"), 60)

    def close(self):
        for p in (self.bridge, self.server):
            if p and p.poll() is None:
                p.send_signal(signal.SIGKILL)
                p.wait()


def metric(text, name):
    for line in text.splitlines():
        if line.startswith(name + " "):
            return float(line.split()[-1])
    return None


def faults_of(text):
    out = {}
    for d in ("state", "command"):
        for k in ("drop", "duplicate", "reorder", "delay", "spike"):
            v = metric(text, f'pointfoot_bridge_link_faults_total{{direction="{d}",fault="{k}"}}')
            out[f"{d}_{k}"] = int(v or 0)
    out["commands_stale"] = int(metric(text, 'pointfoot_bridge_commands_total{outcome="stale"}') or 0)
    out["states_lost"] = int(metric(text, "pointfoot_link_states_lost_total") or 0)
    return out


def walk(loss, spike_p, spike_ms, seconds=None, steps=None):
    """One walk on a faulty link: until `steps`, `seconds` of walking, a fall or safe mode."""
    with tempfile.TemporaryDirectory() as tmp:
        pair = Pair(tmp, faults_toml(loss, spike_p, spike_ms))
        try:
            try:
                s0 = pair.start_walking()
            except RuntimeError as e:
                s = get(pair.http, "/api/v1/status")
                return {"loss": loss, "spike_probability": spike_p, "spike_ms": spike_ms,
                        "steps": 0, "walking_s": 0, "fell": bool(s.get("fall")),
                        "safe_entries": s["safe_entries"], "safe_reason": s.get("safe_reason"),
                        "safe_after_fresh_ms": s.get("safe_entry_after_fresh_ms"),
                        "ended_in": f"never walked: {s['mode']}/{s['phase']}",
                        "deadline_misses": s["ticks"]["deadline_misses"], "pacer_misses": None,
                        "pacer_stalled_ms": None, **faults_of(get(pair.http, "/metrics")),
                        "error": str(e)[:200]}
            # The pacer covers the walk's window (for a step count, its first 80 %).
            window = seconds or min(600, steps / 2.8)
            pacer = Pacer(window)
            safe0, t0 = s0["safe_entries"], time.time()
            ticks0 = s0["ticks"]
            while True:
                s = get(pair.http, "/api/v1/status")
                done = (steps and s["steps"] >= steps) or (seconds and time.time() - t0 > seconds)
                if done or s.get("fall") or s["safe_entries"] > safe0 or not s["walking"]:
                    break
                time.sleep(0.2)
            full = not (s.get("fall") or s["safe_entries"] > safe0 or not s["walking"])
            machine = pacer.result(full and time.time() - t0 >= window - 1)
            time.sleep(1.5)  # one more report of the bridge's counts
            end = get(pair.http, "/api/v1/status")
            m = get(pair.http, "/metrics")
            return {
                "loss": loss, "spike_probability": spike_p, "spike_ms": spike_ms,
                "steps": s["steps"], "walking_s": round(time.time() - t0, 1),
                "fell": bool(s.get("fall")), "safe_entries": end["safe_entries"] - safe0,
                "safe_reason": s.get("safe_reason") or end.get("safe_reason"),
                "safe_after_fresh_ms": end.get("safe_entry_after_fresh_ms"),
                "ended_in": end["mode"] + "/" + end["phase"],
                "deadline_misses": end["ticks"]["deadline_misses"] - ticks0["deadline_misses"],
                "jitter_p99_us": end["ticks"]["jitter_p99_us"],
                "planner_fallbacks": end["planner_fallbacks"],
                **machine,
                **faults_of(m),
            }
        finally:
            pair.close()


def bridge_kill(trials):
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        pair = Pair(tmp)
        try:
            for k in range(trials):
                s = pair.start_walking()
                wait(pair.http, "a lift", lambda s: s["phase"] == "lift" and s["steps"] >= 3, 60)
                entries = get(pair.http, "/api/v1/status")["safe_entries"]
                pair.bridge.send_signal(signal.SIGKILL)
                pair.bridge.wait()
                safe = wait(pair.http, "safe mode",
                            lambda s: s["mode"] == "safe" and s["safe_entries"] > entries, 10)
                pair.start_bridge()
                held = wait(pair.http, "held again", lambda s: s["mode"] == "active"
                            and s["bridge"]["alive"] and s["phase"] == "held", 60)
                row = {"trial": k, "safe_after_fresh_ms": safe["safe_entry_after_fresh_ms"],
                       "reason": safe.get("safe_reason"), "back_to": held["phase"],
                       "walking_after": held["walking"]}
                print(json.dumps(row), flush=True)
                rows.append(row)
        finally:
            pair.close()
    lat = sorted(r["safe_after_fresh_ms"] for r in rows)
    p99 = lat[min(len(lat) - 1, int(round(0.99 * (len(lat) - 1))))]
    print(f"\n{trials} trials: safe mode after the last fresh sample, ms: "
          f"min {lat[0]:.2f}, median {lat[len(lat) // 2]:.2f}, p99 {p99:.2f}, max {lat[-1]:.2f}; "
          f"every trial back to held: {all(r['back_to'] == 'held' and not r['walking_after'] for r in rows)}")


def rss_kib(pid):
    with open(f"/proc/{pid}/status") as f:
        return int(next(line for line in f if line.startswith("VmRSS:")).split()[1])


def load(clients, streams, stalled, seconds):
    """`clients` keep-alive status pollers and `streams` telemetry streams (the
    first `stalled` never read) for `seconds` against `pointfoot serve` with its
    embedded robot walking in real time; the server's RSS every second."""
    if not os.path.exists(HTTP_LOAD):
        sys.exit(f"{HTTP_LOAD} is missing: cargo build --release -p pointfoot --example http_load")
    with tempfile.TemporaryDirectory() as tmp:
        port, zport = free_port(), free_port()
        cfg = os.path.join(tmp, "server.toml")
        with open(cfg, "w") as f:
            if STALE_TIMEOUT:
                f.write(f"[control]\nstale_timeout = {STALE_TIMEOUT}\n")
        server = subprocess.Popen(
            [BIN, "serve", "--config", cfg, "--http", f"127.0.0.1:{port}",
             "--zenoh-listen", f"tcp/127.0.0.1:{zport}"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            wait(port, "the posture", lambda s: s["mode"] == "active" and s["phase"] == "held"
                 and s["robot"]["time"] > 2.5, 60)
            put(port, "/api/v1/mode", {"mode": "start"})
            s0 = wait(port, "walking", lambda s: s["steps"] >= 3 or s.get("fall"), 60)
            falls0 = metric(get(port, "/metrics"), "pointfoot_falls_total")
            pacer = Pacer(seconds)
            gen = subprocess.Popen(
                [HTTP_LOAD, "--addr", f"127.0.0.1:{port}", "--clients", str(clients), "--sse", str(streams),
                 "--stalled", str(stalled), "--seconds", str(seconds), "--threads", "1"],
                stdout=subprocess.PIPE, text=True)
            time.sleep(2)
            rss = []
            while gen.poll() is None:
                rss.append(rss_kib(server.pid))
                time.sleep(1)
            gl = json.loads(gen.stdout.read().strip().splitlines()[-1])["http_load"]
            machine = pacer.result(True)
            s1 = get(port, "/api/v1/status")
            falls = metric(get(port, "/metrics"), "pointfoot_falls_total") - falls0
        finally:
            if server.poll() is None:
                server.send_signal(signal.SIGKILL)
                server.wait()
    misses = s1["ticks"]["deadline_misses"] - s0["ticks"]["deadline_misses"]
    row = {"clients": clients, "streams": streams, "stalled": stalled, "seconds": round(gl["seconds"], 1),
           "requests": gl["requests"], "rps": round(gl["rps"]), "errors": gl["errors"], "non_200": gl["non_200"],
           "p50_us": round(gl["p50_us"]), "p99_us": round(gl["p99_us"]), "max_us": round(gl["max_us"]),
           "sse_events": gl["sse"]["events"], "sse_min_events": gl["sse"]["min_events"],
           "sse_errors": gl["sse"]["errors"], "steps": s1["steps"] - s0["steps"], "falls": falls,
           "walking": s1["walking"], "deadline_misses": misses, **machine,
           "rss_kib_first": rss[0], "rss_kib_last": rss[-1], "rss_kib_max": max(rss)}
    print(json.dumps(row), flush=True)
    print(f"\n{clients} HTTP clients + {streams} SSE streams ({stalled} never read), {row['seconds']} s: "
          f"{row['requests']} requests ({row['rps']} req/s, p99 {row['p99_us']} µs), errors {row['errors']}, "
          f"non-200 {row['non_200']}; reading streams got ≥ {row['sse_min_events']} events each; "
          f"{row['steps']} steps, {falls:.0f} falls, walking {s1['walking']}; deadline misses {misses} "
          f"(empty paced loop beside it: {machine.get('pacer_misses')}); server RSS {rss[0]} → {rss[-1]} KiB "
          f"(max {max(rss)})")


def soak(seconds, every, seed, embedded=False):
    """`seconds` of walking, server and bridge as separate processes (real
    time, loopback), with a random action every `every` s: a planner or
    controller swap, a goal (a point near the start, a slow velocity from
    where the robot is, none),
    a gait change, a push of 1.5 N·s. A fall is caught (`hold`) and walking
    restarted. The processes' memory at the start, the end and its peak.
    `embedded`: the server alone, its bridge in process."""
    import random
    rng = random.Random(seed)
    actions = {k: 0 for k in ("planner", "controller", "goal", "params", "push")}
    refused = []
    falls, restarts = [], 0
    with tempfile.TemporaryDirectory() as tmp:
        pair = Pair(tmp, embedded=embedded)
        rss_of = lambda p: rss_kib(p.pid) if p else 0
        try:
            s0 = pair.start_walking()
            m0 = get(pair.http, "/metrics")
            params0 = get(pair.http, "/api/v1/params")
            pacer = Pacer(seconds)
            rss = {"server": [rss_kib(pair.server.pid)], "bridge": [rss_of(pair.bridge)]}
            t0 = time.time()
            next_action = t0 + every
            while time.time() - t0 < seconds:
                s = get(pair.http, "/api/v1/status")
                if s.get("fall") and (not falls or falls[-1]["time"] != s["fall"]["time"]):
                    falls.append({"time": s["fall"]["time"], "reason": s["fall"]["reason"],
                                  "steps": s["steps"], "after_s": round(time.time() - t0, 1)})
                try:
                    if s["phase"] == "fallen":
                        put(pair.http, "/api/v1/mode", {"mode": "hold"})
                    elif s["phase"] == "held" and s["mode"] == "active" and time.time() - t0 > 1.0:
                        # Caught and held (a fall, or safe mode ended in hold): once the
                        # rig has raised it (6 s at most from the rope), walk again.
                        time.sleep(8.0)
                        put(pair.http, "/api/v1/mode", {"mode": "start"})
                        restarts += 1
                        time.sleep(1.0)
                except urllib.error.HTTPError as e:
                    refused.append(f"mode ({s['mode']}/{s['phase']}): {e.code} {e.read().decode()[:120]}")
                if time.time() >= next_action and s["walking"]:
                    next_action += every
                    what = rng.choice(list(actions))
                    try:
                        if what == "planner":
                            put(pair.http, "/api/v1/plugins/planner", {"kind": rng.choice(["bisection", "newton", "qp"])})
                        elif what == "controller":
                            put(pair.http, "/api/v1/plugins/controller", {"kind": rng.choice(["wbosc", "wbic"])})
                        elif what == "goal":
                            u = rng.random()
                            if u < 0.6:
                                put(pair.http, "/api/v1/goal", {"point": [rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)]})
                            elif u < 0.8:
                                # A goal moving slowly away from where the robot is now.
                                com = s["robot"]["com"]
                                put(pair.http, "/api/v1/goal", {"point": [com[0], com[1]],
                                                                "velocity": [rng.uniform(-0.1, 0.1), rng.uniform(-0.05, 0.05)]})
                            else:
                                put(pair.http, "/api/v1/goal", None, method="DELETE")
                        elif what == "params":
                            p = dict(params0)
                            p["t_reversal"] = rng.choice([[0.24, 0.25], [0.23, 0.24], [0.25, 0.26]])
                            put(pair.http, "/api/v1/params", p)
                        else:
                            a = rng.uniform(0, 6.283185)
                            put(pair.http, "/api/v1/push", {"force": [15 * math.cos(a), 15 * math.sin(a), 0.0],
                                                            "duration": 0.1}, method="POST")
                        actions[what] += 1
                    except urllib.error.HTTPError as e:
                        refused.append(f"{what}: {e.code} {e.read().decode()[:120]}")
                if int(time.time() - t0) % 10 == 0:
                    rss["server"].append(rss_kib(pair.server.pid))
                    rss["bridge"].append(rss_of(pair.bridge))
                time.sleep(0.25)
            machine = pacer.result(True)
            s1 = get(pair.http, "/api/v1/status")
            m1 = get(pair.http, "/metrics")
            rss["server"].append(rss_kib(pair.server.pid))
            rss["bridge"].append(rss_of(pair.bridge))
        finally:
            pair.close()
    count = lambda m, name: (metric(m, name) or 0)
    row = {"seconds": seconds, "bridge": "embedded" if embedded else "external", "actions": actions, "refused": refused, "steps": s1["steps"] - s0["steps"],
           "falls": falls, "restarts": restarts, "safe_entries": s1["safe_entries"] - s0["safe_entries"],
           "deadline_misses": s1["ticks"]["deadline_misses"] - s0["ticks"]["deadline_misses"],
           "swap_max_us": s1["ticks"].get("swap_max_us"),
           "planner_fallbacks": s1["planner_fallbacks"] - s0["planner_fallbacks"],
           "controller_fallbacks": count(m1, "pointfoot_controller_fallbacks_total") - count(m0, "pointfoot_controller_fallbacks_total"),
           **machine,
           "server_rss_kib": [rss["server"][0], rss["server"][-1], max(rss["server"])],
           "bridge_rss_kib": [rss["bridge"][0], rss["bridge"][-1], max(rss["bridge"])],
           "walking_at_end": s1["walking"]}
    print(json.dumps(row), flush=True)
    print(f"\nsoak {seconds:.0f} s: {sum(actions.values())} actions {actions}, {len(refused)} refused; "
          f"{row['steps']} steps, {len(falls)} falls, {restarts} restarts, {row['safe_entries']} safe entries; "
          f"deadline misses {row['deadline_misses']} (empty paced loop: {machine.get('pacer_misses')}); "
          f"planner fallbacks {row['planner_fallbacks']}, controller fallbacks {row['controller_fallbacks']:.0f}; "
          f"server RSS {row['server_rss_kib'][0]} → {row['server_rss_kib'][1]} KiB (max {row['server_rss_kib'][2]}), "
          f"bridge {row['bridge_rss_kib'][0]} → {row['bridge_rss_kib'][1]} KiB")


def table(rows):
    cols = ["loss", "spike_probability", "spike_ms", "steps", "walking_s", "fell", "safe_entries",
            "safe_reason", "safe_after_fresh_ms", "ended_in", "deadline_misses",
            "pacer_misses", "pacer_stalled_ms", "state_drop", "command_drop", "state_spike",
            "commands_stale", "states_lost"]
    print("\n| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join(str(r[c]) for c in cols) + " |")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=["lossy", "perfect", "sweep", "bridge-kill", "load", "soak"])
    ap.add_argument("--every", type=float, default=5.0, help="soak: seconds between actions")
    ap.add_argument("--seed", type=int, default=1, help="soak: seed of the actions")
    ap.add_argument("--embedded", action="store_true", help="soak: the server's embedded bridge, one process")
    ap.add_argument("--clients", type=int, default=200)
    ap.add_argument("--streams", type=int, default=50)
    ap.add_argument("--stalled", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--stale-timeout", type=float, help="the server's control.stale_timeout, s")
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--seconds", type=float, default=60)
    ap.add_argument("--trials", type=int, default=20)
    a = ap.parse_args()
    global STALE_TIMEOUT
    STALE_TIMEOUT = a.stale_timeout
    if not os.path.exists(BIN):
        sys.exit(f"{BIN} is missing: cargo build --release --bin pointfoot")
    if a.what == "bridge-kill":
        bridge_kill(a.trials)
        return
    if a.what == "soak":
        soak(a.seconds, a.every, a.seed, a.embedded)
        return
    if a.what == "load":
        load(a.clients, a.streams, a.stalled, a.seconds)
        return
    if a.what == "lossy":
        runs = [(0.05, 0.01, 2.0, None, a.steps)] * a.repeat
    elif a.what == "perfect":
        runs = [(0.0, 0.0, 0.0, None, a.steps)] * a.repeat
    else:
        runs = [(loss, 0.01, 2.0, a.seconds, None) for loss in (0.1, 0.2, 0.3, 0.5)]
        runs += [(0.05, 0.01, ms, a.seconds, None) for ms in (5.0, 10.0, 20.0, 50.0)]
    rows = []
    for loss, p, ms, secs, steps in runs:
        r = walk(loss, p, ms, seconds=secs, steps=steps)
        print(json.dumps(r), flush=True)
        rows.append(r)
    table(rows)


if __name__ == "__main__":
    main()
