"""The HTTP transport (stdlib ``urllib`` only, so the package needs no HTTP library)."""

from __future__ import annotations

import json
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Iterator
from typing import Any

from ._base import Client, JsonBody
from .errors import ConnectionFailed, PointfootError, PointfootTimeout, error_from_body
from .types import Status


class HttpClient(Client):
    """The Pointfoot API over HTTP (``/api/v1/...``).

    Args:
        url: the server's base URL.
        token: the API token; sent as ``Authorization: Bearer`` on mutating
            requests only (reads need none, and not sending it on reads
            keeps it out of logs that record them).
        timeout: seconds one request may take, connection included.
        robot: one of the server's robots (:meth:`robots`): its routes under
            ``/api/v1/robots/<robot>``; ``None``, the server's default robot.
    """

    def __init__(
        self,
        url: str = "http://127.0.0.1:8080",
        token: str | None = None,
        timeout: float = 5.0,
        robot: str | None = None,
    ) -> None:
        if timeout <= 0:
            raise ValueError(f"timeout must be positive, got {timeout}")
        if robot is not None and (not robot or any(c in robot for c in "/?#% ")):
            raise ValueError(f"robot name {robot!r} must be one path segment")
        self.robot = robot
        self._api = "/api/v1" if robot is None else f"/api/v1/robots/{robot}"
        self.url = url.rstrip("/")
        self.token = token
        self.timeout = float(timeout)
        # No proxies: the server is usually on loopback or a robot's LAN, and
        # an http_proxy from the environment would silently route around it.
        self._opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))

    def robots(self) -> list[dict[str, Any]]:
        """The server's robots (``GET /api/v1/robots``): name, Zenoh
        namespace, model, mode, phase, steps, e-stop, robot time."""
        resp = self._open("GET", "/api/v1/robots", None, self.timeout)
        with resp:
            return json.loads(resp.read())

    def close(self) -> None:
        """Nothing to release: every request opens and closes its own connection."""

    def _path(self, route: str) -> str:
        return "/metrics" if route == "metrics" else f"{self._api}/{route}"

    def _open(self, method: str, path: str, body: JsonBody, timeout: float) -> Any:
        """Opens ``path``; returns the response, raises the mapped PointfootError."""
        data = json.dumps(body).encode() if body is not None else None
        headers = {"accept": "application/json"}
        if data is not None:
            headers["content-type"] = "application/json"
        if self.token is not None and method not in ("GET", "HEAD"):
            headers["authorization"] = f"Bearer {self.token}"
        req = urllib.request.Request(self.url + path, data=data, headers=headers, method=method)
        try:
            return self._opener.open(req, timeout=timeout)
        except urllib.error.HTTPError as e:
            with e:
                raw = e.read()
            try:
                decoded: Any = json.loads(raw)
            except ValueError:
                decoded = raw.decode("utf-8", "replace")
            raise error_from_body(e.code, decoded) from None
        except TimeoutError as e:
            raise PointfootTimeout(f"{method} {self.url}{path}: no answer within {timeout} s") from e
        except urllib.error.URLError as e:
            if isinstance(e.reason, TimeoutError):
                raise PointfootTimeout(f"{method} {self.url}{path}: no answer within {timeout} s") from e
            raise ConnectionFailed(f"{method} {self.url}{path}: {e.reason}") from e
        except OSError as e:
            raise ConnectionFailed(f"{method} {self.url}{path}: {e}") from e

    def _request(self, method: str, route: str, body: JsonBody = None, *, text: bool = False) -> Any:
        path = self._path(route)
        resp = self._open(method, path, body, self.timeout)
        try:
            with resp:
                raw = resp.read()
        except TimeoutError as e:
            raise PointfootTimeout(f"{method} {self.url}{path}: body not read within {self.timeout} s") from e
        if text:
            return raw.decode("utf-8")
        if not raw:  # 204 (DELETE goal)
            return None
        try:
            return json.loads(raw)
        except ValueError as e:
            raise PointfootError(resp.status, "bad_response", f"{method} {path}: not JSON: {raw[:200]!r}") from e

    def stream_status(self, rate_hz: float = 20.0, *, read_timeout: float | None = None) -> Iterator[Status]:
        """Yields the status ``rate_hz`` times a second from the SSE ``/api/v1/telemetry``.

        The generator holds one HTTP connection; closing it (``close()``, a
        ``break`` in a ``for`` loop, garbage collection) closes the
        connection. A gap longer than ``read_timeout`` (default: the client's
        timeout) between bytes raises :class:`PointfootTimeout`, so a dead
        server never hangs the caller. Events of other types are skipped.
        Being a generator, it connects at the first ``next()``: a refused
        request (``rate_hz`` outside [1, 200]: InvalidField) raises there.
        """
        query = urllib.parse.urlencode({"rate_hz": rate_hz})
        path = f"{self._api}/telemetry?{query}"
        wait = self.timeout if read_timeout is None else float(read_timeout)
        resp = self._open("GET", path, None, wait)
        try:
            event = "message"
            data: list[str] = []
            while True:
                try:
                    line = resp.readline()
                except TimeoutError as e:
                    raise PointfootTimeout(f"GET {self.url}{path}: no event within {wait} s") from e
                if not line:
                    raise ConnectionFailed(f"GET {self.url}{path}: the server closed the stream")
                s = line.decode("utf-8").rstrip("\r\n")
                if s == "":  # end of one event
                    if data and event == "status":
                        yield Status.from_json(json.loads("\n".join(data)))
                    event, data = "message", []
                elif s.startswith(":"):  # keep-alive comment
                    continue
                else:
                    name, _, value = s.partition(":")
                    value = value.removeprefix(" ")
                    if name == "event":
                        event = value
                    elif name == "data":
                        data.append(value)
        finally:
            resp.close()
