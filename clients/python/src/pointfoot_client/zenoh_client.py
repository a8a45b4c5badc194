"""The Zenoh transport (docs/zenoh-api.md): queries on ``<ns>/ctl/server/<route>``.

Every configuration this module builds, or is given, has multicast scouting
and gossip forced off: the server is reached through the explicit endpoint
only, never discovered (and nothing here announces itself on the LAN).
"""

from __future__ import annotations

import json
import logging
import os
import queue
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any, TypeAlias, TypeVar

import zenoh

from ._base import Client, JsonBody
from .errors import ConnectionFailed, PointfootError, PointfootTimeout, error_from_body
from .types import Status

log = logging.getLogger(__name__)
_S = TypeVar("_S", bound="StatusSubscription")

ConfigLike: TypeAlias = "zenoh.Config | Mapping[str, Any] | str | os.PathLike[str]"


def zenoh_config(connect: str | list[str] = "tcp/127.0.0.1:7447", config: ConfigLike | None = None) -> zenoh.Config:
    """A peer configuration for a Pointfoot client, scouting off.

    Without ``config``: a peer that connects to ``connect`` (one endpoint or
    a list) and listens nowhere. With ``config``: a :class:`zenoh.Config`, a
    dict, JSON5 text, or a path to a JSON5 file, used as given (``connect``
    is then ignored) except that multicast scouting and gossip are forced
    off, whatever the file says.
    """
    if config is None:
        endpoints = [connect] if isinstance(connect, str) else list(connect)
        cfg = zenoh.Config.from_json5(
            json.dumps(
                {
                    "mode": "peer",
                    "connect": {"endpoints": endpoints},
                    "listen": {"endpoints": []},
                    "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
                }
            )
        )
    elif isinstance(config, zenoh.Config):
        cfg = config
    elif isinstance(config, Mapping):
        cfg = zenoh.Config.from_json5(json.dumps(dict(config)))
    elif isinstance(config, os.PathLike):
        cfg = zenoh.Config.from_file(os.fspath(config))
    else:
        cfg = zenoh.Config.from_json5(config)
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    return cfg


class StatusSubscription:
    """A live subscription to ``<ns>/data/server/status``; ``close()`` ends it.

    Zenoh runs subscriber callbacks on its own threads while holding the
    GIL, so a slow user callback there would stall the session. The Zenoh
    callback here only enqueues the raw bytes (a bounded
    queue: when the user falls behind, the oldest statuses are dropped and
    counted in ``dropped``); a worker thread decodes and calls the user.
    """

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        callback: Callable[[Status], None],
        capacity: int = 64,
    ) -> None:
        self.key = key
        self.received = 0
        self.dropped = 0
        self.errors = 0
        self._callback = callback
        self._queue: queue.Queue[bytes] = queue.Queue(maxsize=capacity)
        self._closed = threading.Event()
        self._subscriber = session.declare_subscriber(key, self._on_sample)
        self._thread = threading.Thread(target=self._run, name=f"pointfoot-status {key}", daemon=True)
        self._thread.start()

    def _on_sample(self, sample: zenoh.Sample) -> None:
        # On a Zenoh thread: no decoding, no user code, never block.
        data = sample.payload.to_bytes()
        while True:
            try:
                self._queue.put_nowait(data)
                return
            except queue.Full:
                try:
                    self._queue.get_nowait()
                    self.dropped += 1
                except queue.Empty:
                    pass

    def _run(self) -> None:
        while not self._closed.is_set():
            try:
                data = self._queue.get(timeout=0.1)
            except queue.Empty:
                continue
            try:
                status = Status.from_json(json.loads(data))
            except (ValueError, KeyError, TypeError) as e:
                self.errors += 1
                log.warning("undecodable status on %s: %s", self.key, e)
                continue
            self.received += 1
            try:
                self._callback(status)
            except Exception:  # the subscription outlives one bad callback call; the error is logged
                self.errors += 1
                log.exception("status callback raised")

    @property
    def closed(self) -> bool:
        return self._closed.is_set()

    def close(self, timeout: float = 2.0) -> None:
        """Undeclares the subscriber and stops the worker (waits at most ``timeout`` s for it)."""
        if self._closed.is_set():
            return
        self._closed.set()
        try:
            self._subscriber.undeclare()
        except zenoh.ZError as e:  # the session may already be closed
            log.debug("undeclaring %s: %s", self.key, e)
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def __enter__(self: _S) -> _S:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


class ZenohClient(Client):
    """The Pointfoot API over Zenoh queries (docs/zenoh-api.md).

    Args:
        connect: the server's Zenoh endpoint (its ``--zenoh-listen``).
        robot: the key namespace (``--robot``, default the robot's name).
        token: the API token, sent as the attachment ``Bearer <token>`` on
            mutating requests.
        timeout: seconds one query waits for its reply; also how long the
            constructor waits for the server to appear.
        config: a Zenoh configuration replacing the default peer one (see
            :func:`zenoh_config`; scouting is forced off either way).

    The constructor waits until the server's liveliness token
    ``<ns>/alive/server`` is visible, so the first request does not race the
    propagation of the server's declarations; it raises
    :class:`PointfootTimeout` when the server is not there within ``timeout``.
    """

    def __init__(
        self,
        connect: str | list[str] = "tcp/127.0.0.1:7447",
        robot: str = "hume",
        token: str | None = None,
        timeout: float = 5.0,
        config: ConfigLike | None = None,
    ) -> None:
        if timeout <= 0:
            raise ValueError(f"timeout must be positive, got {timeout}")
        if not robot or any(c in robot for c in "*$?#"):
            raise ValueError(f"robot namespace {robot!r} must be a plain key (no wildcards)")
        self.robot = robot
        self.token = token
        self.timeout = float(timeout)
        self.prefix = f"{robot}/ctl/server"
        self.status_key = f"{robot}/data/server/status"
        self.alive_key = f"{robot}/alive/server"
        try:
            self._session: zenoh.Session | None = zenoh.open(zenoh_config(connect, config))
        except zenoh.ZError as e:
            raise ConnectionFailed(f"opening a Zenoh session to {connect}: {e}") from e
        self._subscriptions: list[StatusSubscription] = []
        try:
            self._wait_for_server()
        except BaseException:
            self.close()
            raise

    @property
    def session(self) -> zenoh.Session:
        """The underlying Zenoh session (for keys this client does not wrap)."""
        if self._session is None:
            raise PointfootError(None, "closed", "this ZenohClient is closed")
        return self._session

    def _wait_for_server(self) -> None:
        deadline = time.monotonic() + self.timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise PointfootTimeout(f"no Pointfoot server on {self.alive_key} within {self.timeout} s")
            for reply in self.session.liveliness().get(self.alive_key, timeout=min(remaining, 0.5)):
                if reply.ok is not None:
                    return
            time.sleep(min(0.05, max(deadline - time.monotonic(), 0)))

    def robots(self, timeout: float = 1.0) -> list[str]:
        """The namespaces of every robot server reachable on this Zenoh
        network (each holds ``<ns>/alive/server``), whichever machine or
        server it is on, sorted."""
        found = set()
        for reply in self.session.liveliness().get("**/alive/server", timeout=timeout):
            if reply.ok is not None:
                key = str(reply.ok.key_expr)
                found.add(key[: -len("/alive/server")])
        return sorted(found)

    def alive(self, timeout: float = 0.5) -> bool:
        """Whether the server's liveliness token is visible now."""
        return any(r.ok is not None for r in self.session.liveliness().get(self.alive_key, timeout=timeout))

    def close(self) -> None:
        """Ends the subscriptions and closes the session (idempotent)."""
        for s in self._subscriptions:
            s.close()
        self._subscriptions.clear()
        if self._session is not None:
            session, self._session = self._session, None
            session.close()

    def _request(self, method: str, route: str, body: JsonBody = None, *, text: bool = False) -> Any:
        selector = f"{self.prefix}/{route}?method={method}"
        payload = json.dumps(body).encode() if body is not None else None
        attachment = f"Bearer {self.token}".encode() if self.token is not None and method != "GET" else None
        replies = self.session.get(
            selector,
            payload=payload,
            encoding=zenoh.Encoding.APPLICATION_JSON if payload is not None else None,
            attachment=attachment,
            timeout=self.timeout,
            # No consolidation: the first reply is delivered at once, not at the query's end.
            consolidation=zenoh.ConsolidationMode.NONE,
        )
        for reply in replies:
            ok = reply.ok
            if ok is not None:
                raw = ok.payload.to_bytes()
                if text:
                    return raw.decode("utf-8")
                try:
                    return json.loads(raw)
                except ValueError as e:
                    raise PointfootError(None, "bad_response", f"{selector}: not JSON: {raw[:200]!r}") from e
            err = reply.err
            if err is None:
                continue
            raw = err.payload.to_bytes()
            try:
                decoded: Any = json.loads(raw)
            except ValueError:
                decoded = None
            if isinstance(decoded, dict) and "error" in decoded:
                status = decoded.get("status")
                raise error_from_body(int(status) if isinstance(status, int) else None, decoded)
            text_err = raw.decode("utf-8", "replace")
            if text_err.strip().lower() == "timeout":
                raise PointfootTimeout(f"{selector}: no reply within {self.timeout} s")
            raise PointfootError(None, "zenoh_error", f"{selector}: {text_err}")
        raise PointfootTimeout(f"{selector}: no reply (is the server on {self.robot!r} reachable?)")

    def subscribe_status(self, callback: Callable[[Status], None], capacity: int = 64) -> StatusSubscription:
        """Calls ``callback(status)`` for each status the server publishes (10 Hz by default).

        The callback runs on a worker thread of the subscription, never on
        Zenoh's; ``handle.close()`` (or closing the client) ends it.
        Publications are best effort: a status sent before the subscription
        has propagated to the server is not seen.
        """
        sub = StatusSubscription(self.session, self.status_key, callback, capacity)
        self._subscriptions.append(sub)
        return sub
