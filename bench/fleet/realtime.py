#!/usr/bin/env python3
"""Real-time fleet: N simulated Hume robots walking in real time on one
`pointfoot serve` (each with its embedded bridge, their loops sharing the
server's control threads), for a window of wall time, with the deadline
misses of each robot against the empty paced loop run beside them
(server/examples/pacer.rs) in the same window (bench/README.md, "Fleet").

    python3 bench/fleet/realtime.py [--robots 8] [--seconds 60] [--threads 0]
        [--bin target/release/pointfoot]

Everything is on 127.0.0.1 (free ports); the server is stopped at the end.
Prints a JSON line per robot and a Markdown table.
"""
import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def call(port, method, path, body=None):
    req = urllib.request.Request(f"http://127.0.0.1:{port}{path}", method=method,
                                 data=None if body is None else json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=10) as r:
        return json.loads(r.read() or b"null")


def wait(what, cond, within):
    t0 = time.time()
    while time.time() - t0 < within:
        v = cond()
        if v:
            return v
        time.sleep(0.1)
    sys.exit(f"waited {within} s for {what}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=60.0, help="wall time measured, s")
    ap.add_argument("--threads", type=int, default=0, help="control.threads (0: one per core)")
    ap.add_argument("--bin", default="target/release/pointfoot")
    a = ap.parse_args()
    pacer_bin = os.path.join(os.path.dirname(a.bin), "examples", "pacer")
    names = [f"r{i}" for i in range(1, a.robots + 1)]
    http, zenoh = free_port(), free_port()
    with tempfile.TemporaryDirectory() as tmp:
        cfg = os.path.join(tmp, "server.toml")
        with open(cfg, "w") as f:
            f.write(f"[control]\nthreads = {a.threads}\n")
        log = open(os.path.join(tmp, "server.log"), "w")
        server = subprocess.Popen(
            [a.bin, "serve", "--config", cfg, "--robots", ",".join(names),
             "--http", f"127.0.0.1:{http}", "--zenoh-listen", f"tcp/127.0.0.1:{zenoh}"],
            stdout=log, stderr=subprocess.STDOUT)
        try:
            def status(n):
                return call(http, "GET", f"/api/v1/robots/{n}/status")

            def up():
                try:
                    return call(http, "GET", "/api/v1/robots")
                except OSError:
                    return None
            wait("the server", up, 30)
            for n in names:
                wait(f"{n} held", lambda: (lambda s: s["phase"] == "held" and s["robot"]["time"] > 2.5)(status(n)), 60)
                call(http, "PUT", f"/api/v1/robots/{n}/mode", {"mode": "start"})
            for n in names:
                wait(f"{n} walking", lambda: status(n)["steps"] >= 4, 60)
            before = {n: status(n) for n in names}
            pacer = None
            if os.path.exists(pacer_bin):
                pacer = subprocess.Popen([pacer_bin, "--seconds", str(int(a.seconds))],
                                         stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
            time.sleep(a.seconds)
            after = {n: status(n) for n in names}
            machine = None
            if pacer:
                out, _ = pacer.communicate(timeout=60)
                machine = json.loads(out.strip().splitlines()[-1])["pacer"]
        finally:
            server.send_signal(signal.SIGINT)
            try:
                server.wait(15)
            except subprocess.TimeoutExpired:
                server.kill()
    rows = []
    for n in names:
        b, e = before[n], after[n]
        rows.append(dict(
            robot=n, ticks=e["ticks"]["ticks"] - b["ticks"]["ticks"],
            misses=e["ticks"]["deadline_misses"] - b["ticks"]["deadline_misses"],
            steps=e["steps"] - b["steps"], fell=e.get("fall") is not None or not e["walking"],
            compute_p99_us=e["ticks"]["compute_p99_us"], jitter_p99_us=e["ticks"]["jitter_p99_us"],
            jitter_max_us=e["ticks"]["jitter_max_us"], safe_entries=e["safe_entries"] - b["safe_entries"],
        ))
        print(json.dumps(rows[-1]), file=sys.stderr)
    print(json.dumps({"pacer": machine}), file=sys.stderr)
    print(f"{a.robots} robots, {a.seconds:.0f} s wall, control.threads = {a.threads}; "
          f"empty paced loop beside them: {machine['deadline_misses'] if machine else 'n/a'} misses "
          f"({machine['stalled_ms'] if machine else 'n/a'} ms stalled) of {machine['ticks'] if machine else 'n/a'} ticks")
    print()
    print("| robot | ticks | deadline misses | steps | fell | compute p99 (µs) | start jitter p99 / max (µs) | safe entries |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['robot']} | {r['ticks']} | {r['misses']} | {r['steps']} | {'yes' if r['fell'] else 'no'} | "
              f"{r['compute_p99_us']:.0f} | {r['jitter_p99_us']:.0f} / {r['jitter_max_us']:.0f} | {r['safe_entries']} |")


if __name__ == "__main__":
    main()
