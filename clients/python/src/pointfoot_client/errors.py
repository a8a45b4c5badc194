"""Exceptions raised by both clients.

The server answers every failed request with `{error, detail, field?}` and an
HTTP status code (over Zenoh the code travels inside the `reply_err` payload).
Each code the API documents maps to one subclass of :class:`PointfootError`,
so callers can catch what they can act on (a missing token, a bad field, a
mode change the robot's state does not allow) and still read the server's own
explanation in ``detail``.
"""

from __future__ import annotations

from typing import Any


class PointfootError(Exception):
    """A request the server refused, or one that never got an answer.

    Attributes:
        status: the HTTP status code (``None`` when no answer came back).
        error: the server's machine-readable kind (``invalid_field``, ...).
        detail: the server's explanation, for a person.
        field: the offending field as a JSON path (``params.tol``), if any.
        body: the whole decoded error body, for anything not covered above.
    """

    def __init__(
        self,
        status: int | None,
        error: str,
        detail: str,
        field: str | None = None,
        body: dict[str, Any] | None = None,
    ) -> None:
        self.status = status
        self.error = error
        self.detail = detail
        self.field = field
        self.body = body if body is not None else {}
        where = f" (field {field})" if field else ""
        code = f"{status} " if status is not None else ""
        super().__init__(f"{code}{error}: {detail}{where}")


class BadRequest(PointfootError):
    """400/405/413/415: the request itself is malformed (a client bug, usually)."""


class Unauthorized(PointfootError):
    """401: a mutating request without the server's API token, or with a wrong one."""


class NotFound(PointfootError):
    """404: no such resource, slot or plugin."""


class Conflict(PointfootError):
    """409: not allowed in the robot's state; ``detail`` says why.

    ``set_mode("start")`` while the e-stop is engaged, after a fall before
    ``hold``, or with a posture controller (``joint_impedance``, ``damping``)
    in the slot; swapping a posture controller in while the robot walks.
    """


class InvalidField(PointfootError):
    """422: a field that does not validate; ``field`` names it."""


class Unavailable(PointfootError):
    """503: the robot link refused the request (e-stop)."""


class PointfootTimeout(PointfootError, TimeoutError):
    """No answer within the client's timeout (or nobody answered at all).

    Also a :class:`TimeoutError`, so generic timeout handling catches it.
    """

    def __init__(self, detail: str) -> None:
        PointfootError.__init__(self, None, "timeout", detail)


class ConnectionFailed(PointfootError):
    """The server could not be reached (connection refused, DNS, ...)."""

    def __init__(self, detail: str) -> None:
        super().__init__(None, "connection_failed", detail)


_BY_STATUS: dict[int, type[PointfootError]] = {
    400: BadRequest,
    401: Unauthorized,
    404: NotFound,
    405: BadRequest,
    409: Conflict,
    413: BadRequest,
    415: BadRequest,
    422: InvalidField,
    503: Unavailable,
}


def error_from_body(status: int | None, body: Any) -> PointfootError:
    """Builds the exception for an error answer.

    ``body`` is the decoded JSON error body; anything else (a proxy's HTML
    page, a truncated body) still gives a :class:`PointfootError` whose
    detail shows what came back, so nothing is silently swallowed.
    """
    if isinstance(body, dict):
        error = str(body.get("error", "error"))
        detail = str(body.get("detail", ""))
        field = body.get("field")
        field = str(field) if field is not None else None
        raw = body
    else:
        error, detail, field, raw = "error", repr(body)[:500], None, {}
    cls = _BY_STATUS.get(status, PointfootError) if status is not None else PointfootError
    return cls(status, error, detail, field, raw)
