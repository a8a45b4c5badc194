"""Run logs (`--record FILE.mcap`) read back with the `mcap` package from
PyPI, an MCAP reader independent of the one that wrote them:

- a recorded walk has every channel with its JSON schema, one message per
  tick on the per-tick channels (ticks numbered without a gap), one per
  touchdown on `/footsteps`, and its footsteps equal the walk's own
  `--trace` records;
- a server's log holds, at the robot time of each `/api/v1/status` read
  during the run, the CoM that status showed (exactly);
- the log of a server killed with SIGKILL reads up to its last flushed
  chunk.

Every server here listens on 127.0.0.1 only; every wait is bounded.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
import urllib.request
from pathlib import Path
from typing import Any

import pytest
from loopback import free_port
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.records import Message

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("POINTFOOT_BIN", str(ROOT / "target" / "debug" / "pointfoot"))

PER_TICK = ["/hardware/state", "/estimate", "/command"]
CHANNELS = {
    "/hardware/state": "pointfoot.HardwareState",
    "/estimate": "pointfoot.Estimate",
    "/command": "pointfoot.Command",
    "/truth": "pointfoot.Truth",
    "/tf": "foxglove.FrameTransforms",
    "/scene": "foxglove.SceneUpdate",
    "/phase": "pointfoot.Phase",
    "/plans": "pointfoot.Plan",
    "/footsteps": "pointfoot.Footstep",
    "/events": "pointfoot.Event",
}


def read_log(path: Path) -> tuple[dict[str, Any], dict[str, list[dict[str, Any]]]]:
    """Schemas by topic and the decoded messages by topic, in log order."""
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "a finished log has a summary"
        schemas = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        for c in summary.channels.values():
            assert c.message_encoding == "json", c
        messages: dict[str, list[dict[str, Any]]] = {t: [] for t in schemas}
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            messages[channel.topic].append(json.loads(message.data))
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert "pointfoot" in meta
    return schemas, messages


def test_a_recorded_walk_has_every_channel_and_one_message_per_tick(tmp_path: Path) -> None:
    log, trace = tmp_path / "walk.mcap", tmp_path / "steps.jsonl"
    out = subprocess.run(
        [BIN, "walk", str(ROOT / "docs" / "walking" / "flat.toml"), "--steps", "10", "--seed", "3",
         "--record", str(log), "--trace", str(trace), "--plot", str(tmp_path / "live")],
        capture_output=True, text=True, timeout=300, check=True,
    )
    summary = json.loads(out.stdout)
    # `pointfoot plot` draws the same figures from the log as the walk drew live, byte for byte.
    subprocess.run([BIN, "plot", str(log), "--out", str(tmp_path / "log")], check=True, timeout=120)
    figures = sorted(p.name for p in (tmp_path / "live").glob("*.png"))
    assert figures and figures == sorted(p.name for p in (tmp_path / "log").glob("*.png"))
    for name in figures:
        assert (tmp_path / "live" / name).read_bytes() == (tmp_path / "log" / name).read_bytes(), name
    schemas, messages = read_log(log)
    assert {t: s.name for t, s in schemas.items()} == CHANNELS
    for topic, schema in schemas.items():
        assert schema.encoding == "jsonschema"
        body = json.loads(schema.data)
        props = body["properties"]
        for m in messages[topic][:50]:
            assert set(m) <= set(props), (topic, set(m) - set(props))
    ticks = [m["tick"] for m in messages["/estimate"]]
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks))), "no tick is missing"
    for topic in PER_TICK + ["/truth"]:
        assert [m["tick"] for m in messages[topic]] == ticks, topic
    assert len(messages["/tf"]) == len([t for t in ticks if t % 10 == 0])
    assert len(messages["/footsteps"]) == summary["steps"] == 10
    # The same footsteps as the walk's own records, to the last bit.
    steps = [json.loads(line) for line in trace.read_text().splitlines()]
    assert [m["position"] for m in messages["/footsteps"]] == [s["landed_estimate"] for s in steps]
    assert [m["switch_time"] for m in messages["/footsteps"]] == [s["switch_time"] for s in steps]
    # Foxglove's 3-D panel draws the URDF from these frames.
    links = {t["child_frame_id"] for t in messages["/tf"][0]["transforms"]}
    assert links == {"torso", "r_abduction_link", "r_thigh", "r_shank", "r_foot",
                     "l_abduction_link", "l_thigh", "l_shank", "l_foot"}, links
    phases = [m["phase"] for m in messages["/phase"]]
    assert "lift" in phases and "land" in phases



def start_server(tmp: Path, log: Path) -> tuple[subprocess.Popen[bytes], str]:
    http_port, zenoh_port = free_port(), free_port()
    out = (tmp / "server.log").open("wb")
    proc = subprocess.Popen(
        [BIN, "serve", "--http", f"127.0.0.1:{http_port}", "--zenoh-listen", f"tcp/127.0.0.1:{zenoh_port}",
         "--record", str(log)],
        stdout=out, stderr=subprocess.STDOUT,
    )
    url = f"http://127.0.0.1:{http_port}"
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        assert proc.poll() is None, (tmp / "server.log").read_text()
        try:
            with urllib.request.urlopen(url + "/api/v1/status", timeout=1.0):
                return proc, url
        except OSError:
            time.sleep(0.1)
    proc.kill()
    pytest.fail("the server did not answer within 20 s")


def status(url: str) -> dict[str, Any]:
    with urllib.request.urlopen(url + "/api/v1/status", timeout=2.0) as r:
        return json.load(r)


def test_a_server_log_holds_what_its_status_showed(tmp_path: Path) -> None:
    log = tmp_path / "serve.mcap"
    proc, url = start_server(tmp_path, log)
    seen = []
    try:
        deadline = time.monotonic() + 10.0
        while len(seen) < 5 and time.monotonic() < deadline:
            s = status(url)
            if s["mode"] == "active":
                seen.append((s["robot"]["time"], s["robot"]["com"], s["recording"]["dropped"]))
            time.sleep(0.2)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)
    assert len(seen) == 5
    assert all(d == 0 for _, _, d in seen), "no frame dropped at the default queue size"
    _, messages = read_log(log)
    by_time = {m["time"]: m["com"] for m in messages["/estimate"]}
    for t, com, _ in seen:
        assert by_time[t] == com, (t, by_time.get(t), com)


def test_the_log_of_a_killed_server_reads_to_its_last_chunk(tmp_path: Path) -> None:
    log = tmp_path / "killed.mcap"
    proc, url = start_server(tmp_path, log)
    seen = 0.0
    try:
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline and seen < 3.0:
            seen = status(url)["robot"]["time"]
            time.sleep(0.1)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    assert seen >= 3.0
    count, last = 0, 0.0
    with log.open("rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Message):
                    count += 1
                    last = max(last, record.log_time * 1e-9)
        except Exception:  # noqa: BLE001 - a killed writer's file ends inside a record
            pass
    # Chunks reach the file every 0.25 s: what the status showed before the
    # kill is in the file, but for the last chunk or two.
    assert last >= seen - 0.6, (last, seen)
    assert count > 3 * 2000, count
