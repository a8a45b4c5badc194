#!/usr/bin/env python3
"""What recording costs the real-time loop: `pointfoot serve` walking on its
embedded bridge, alternately without and with `--record`, the same number
of seconds each, in one session (so both see the same machine). Prints the
loop's tick compute and deadline misses per run, and the log's frames,
drops and size. See bench/README.md, "Run logs".

    python3 bench/record/overhead.py [--bin target/release/pointfoot] [--seconds 30] [--rounds 2]

Only 127.0.0.1 is used; every wait is bounded.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def call(url: str, method: str = "GET", body: dict | None = None) -> dict:
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(url, data=data, method=method, headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=5) as r:
        return json.load(r)


def wait(what: str, check, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if check():
                return
        except OSError:
            pass
        time.sleep(0.2)
    raise TimeoutError(what)


def run(binary: str, seconds: float, record: Path | None) -> dict:
    http, zenoh = free_port(), free_port()
    args = [binary, "serve", "--http", f"127.0.0.1:{http}", "--zenoh-listen", f"tcp/127.0.0.1:{zenoh}"]
    if record:
        args += ["--record", str(record)]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{http}"
    try:
        # Held at its posture (start-up, then the harness still): `start` is refused before.
        wait("the posture", lambda: (lambda s: s["mode"] == "active" and s["robot"]["time"] > 2.5)(
            call(url + "/api/v1/status")), 30)
        call(url + "/api/v1/mode", "PUT", {"mode": "start"})
        wait("walking", lambda: call(url + "/api/v1/status")["walking"], 60)
        before = call(url + "/api/v1/status")
        time.sleep(seconds)
        after = call(url + "/api/v1/status")
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
    t = after["ticks"]
    return {
        "record": record is not None,
        "steps": after["steps"] - before["steps"],
        "fell": after.get("fall") is not None,
        "compute_p50_us": t["compute_p50_us"],
        "compute_p99_us": t["compute_p99_us"],
        "compute_max_us": t["compute_max_us"],
        "ticks": t["ticks"] - before["ticks"]["ticks"],
        "deadline_misses": t["deadline_misses"] - before["ticks"]["deadline_misses"],
        "recording": after.get("recording"),
        "log_bytes": record.stat().st_size if record else 0,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default=str(ROOT / "target" / "release" / "pointfoot"))
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="record-overhead-") as tmp:
        for k in range(a.rounds):
            for rec in (False, True):
                log = Path(tmp) / f"run{k}.mcap" if rec else None
                r = run(a.bin, a.seconds, log)
                rows.append(r)
                print(json.dumps(r), flush=True)
    print(f"{'record':>6} {'steps':>5} {'p50 µs':>7} {'p99 µs':>7} {'max µs':>8} {'misses':>6} {'frames':>7} {'dropped':>7} {'log MB':>7}")
    for r in rows:
        rec = r["recording"] or {}
        mb = r["log_bytes"] / 1e6
        print(
            f"{'yes' if r['record'] else 'no':>6} {r['steps']:>5} {r['compute_p50_us']:>7.1f} {r['compute_p99_us']:>7.1f} "
            f"{r['compute_max_us']:>8.1f} {r['deadline_misses']:>6} {rec.get('frames', 0):>7} {rec.get('dropped', 0):>7} {mb:>7.1f}"
        )


if __name__ == "__main__":
    main()
