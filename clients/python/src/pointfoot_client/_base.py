"""The operations both clients share, written once over one abstract request.

A transport only has to implement :meth:`Client._request`: a verb, a route
below the API root (``status``, ``plugins/planner``, ...) and an optional
JSON body in, the decoded answer out, or a :class:`PointfootError`. Keeping
the request building here is what guarantees the two clients send the same
bodies and return the same types.
"""

from __future__ import annotations

import abc
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, TypeVar

from .types import GaitParams, Goal, ModeView, PlanOutcome, SlotView, Status, SwapResult

_C = TypeVar("_C", bound="Client")
JsonBody = dict[str, Any] | list[Any] | None

#: The mode changes ``set_mode`` sends (``PUT mode {"mode": ...}``).
MODES = ("start", "stop", "hold")
WaypointLike = Mapping[str, Any] | Sequence[float]


def _waypoint(w: WaypointLike) -> dict[str, Any]:
    """A waypoint as the server wants it, from ``{t, point}`` or ``(t, x, y)``."""
    if isinstance(w, Mapping):
        return {"t": float(w["t"]), "point": [float(w["point"][0]), float(w["point"][1])]}
    if len(w) != 3:
        raise ValueError(f"a waypoint is {{t, point}} or (t, x, y), got {w!r}")
    return {"t": float(w[0]), "point": [float(w[1]), float(w[2])]}


def goal_body(
    x: float | None,
    y: float | None,
    velocity: Sequence[float] | None,
    waypoints: Iterable[WaypointLike] | None,
) -> dict[str, Any]:
    """The `Goal` JSON of api.rs: ``{point, velocity?}`` or ``{waypoints}``.

    Only the shape is checked here (the server validates the values and
    names the field), so a client-side mistake fails before any traffic.
    """
    body: dict[str, Any] = {}
    if waypoints is not None:
        if x is not None or y is not None or velocity is not None:
            raise ValueError("give either x, y (with an optional velocity) or waypoints, not both")
        body["waypoints"] = [_waypoint(w) for w in waypoints]
        return body
    if x is None or y is None:
        raise ValueError("a goal needs x and y, or waypoints")
    body["point"] = [float(x), float(y)]
    if velocity is not None:
        if len(velocity) != 2:
            raise ValueError(f"velocity is [vx, vy], got {velocity!r}")
        body["velocity"] = [float(velocity[0]), float(velocity[1])]
    return body


def _merge(params: Mapping[str, Any] | None, kw: Mapping[str, Any], what: str) -> dict[str, Any]:
    if params is not None and kw:
        raise TypeError(f"give the {what} either as params= or as keyword arguments, not both")
    return dict(params if params is not None else kw)


class Client(abc.ABC):
    """The Pointfoot API; :class:`HttpClient` and :class:`ZenohClient` are its transports."""

    token: str | None
    timeout: float

    @abc.abstractmethod
    def _request(self, method: str, route: str, body: JsonBody = None, *, text: bool = False) -> Any:
        """Sends one request; returns the decoded JSON (or text), raises PointfootError."""

    @abc.abstractmethod
    def close(self) -> None:
        """Releases the transport (idempotent)."""

    def __enter__(self: _C) -> _C:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # --- reads --------------------------------------------------------------

    def status(self) -> Status:
        """The server's status: loop mode, phase, e-stop, tick statistics, robot, plugins."""
        return Status.from_json(self._request("GET", "status"))

    def plugins(self) -> list[SlotView]:
        """Every plugin slot with its active plugin and the available ones."""
        return [SlotView.from_json(s) for s in self._request("GET", "plugins")]

    def plugin(self, slot: str) -> SlotView:
        """One slot (``surface``, ``planner``, ``controller``); NotFound for another name."""
        return SlotView.from_json(self._request("GET", f"plugins/{slot}"))

    def goal(self) -> Goal | None:
        """The goal, or ``None`` when none is set (the server answers ``null``)."""
        body = self._request("GET", "goal")
        return None if body is None else Goal.from_json(body)

    def params(self) -> GaitParams:
        """The gait parameters of the walking state machine."""
        return GaitParams.from_json(self._request("GET", "params"))

    def mode(self) -> ModeView:
        """Where the walk stands: the phase, whether the robot walks, whether it can."""
        return ModeView.from_json(self._request("GET", "mode"))

    def metrics(self) -> str:
        """The Prometheus text of ``/metrics``."""
        return str(self._request("GET", "metrics", text=True))

    # --- writes -------------------------------------------------------------

    def set_plugin(self, slot: str, kind: str, params: Mapping[str, Any] | None = None, **kw: Any) -> SwapResult:
        """Swaps the plugin of ``slot`` to ``kind``; returns once the swap is applied.

        Parameters come as ``params={...}`` or as keyword arguments; omitted
        ones take the plugin's defaults (not the active plugin's values).
        """
        body = {"kind": kind, "params": _merge(params, kw, "plugin parameters")}
        return SwapResult.from_json(self._request("PUT", f"plugins/{slot}", body))

    def set_goal(
        self,
        x: float | None = None,
        y: float | None = None,
        velocity: Sequence[float] | None = None,
        waypoints: Iterable[WaypointLike] | None = None,
    ) -> Goal:
        """Sets the goal: a point ``(x, y)``, optionally moving at ``velocity`` (m/s),
        or ``waypoints`` as ``(t, x, y)`` tuples or ``{t, point}`` dicts."""
        return Goal.from_json(self._request("PUT", "goal", goal_body(x, y, velocity, waypoints)))

    def clear_goal(self) -> None:
        """Clears the goal (no error when none is set)."""
        self._request("DELETE", "goal")

    def set_params(self, params: Mapping[str, Any] | None = None, **fields: Any) -> GaitParams:
        """Changes gait parameters; the ones not given keep their current values.

        The server's PUT replaces the whole set (omitted members take their
        defaults), so the client reads the current set first and sends it
        back with the changes. Two writers racing can still overwrite each
        other: this is a convenience, not a transaction.
        """
        changes = _merge(params, fields, "gait parameters")
        current = dict(self._request("GET", "params"))
        current.update(changes)
        return GaitParams.from_json(self._request("PUT", "params", current))

    def set_mode(self, mode: str) -> ModeView:
        """Changes the walking mode; returns the mode view once the loop took it.

        ``start``: lower the robot from the harness, hand it to the balancing
        controller, let go and step. ``stop``: step in place where the robot
        is (the goal becomes its position). ``hold``: catch it in the harness.
        The server refuses ``start`` with :class:`Conflict` (``field`` is
        ``mode``, ``detail`` says why) while the e-stop is engaged, after a
        fall until ``hold``, and with a posture controller in the slot.
        Another value raises ``ValueError`` before any traffic.
        """
        if not isinstance(mode, str) or mode not in MODES:
            raise ValueError(f"mode is one of {', '.join(MODES)}, got {mode!r}")
        return ModeView.from_json(self._request("PUT", "mode", {"mode": mode}))

    def estop(self, engaged: bool | None = None) -> bool:
        """Reads the e-stop (``engaged=None``) or engages/releases it; returns its state."""
        if engaged is None:
            return bool(self._request("GET", "estop")["engaged"])
        return bool(self._request("PUT", "estop", {"engaged": bool(engaged)})["engaged"])

    def push(
        self,
        force: Sequence[float],
        duration: float = 0.1,
        *,
        body: str | None = None,
        point: Sequence[float] | None = None,
    ) -> dict[str, Any]:
        """Pushes the simulated robot now: ``force`` (world frame, N) on link
        ``body`` (default the floating base's) at ``point`` (link frame, m)
        for ``duration`` s (at most 5). Returns the push as sent, its link
        named. A bad field raises :class:`InvalidField` naming it.
        """
        request: dict[str, Any] = {"force": [float(f) for f in force], "duration": float(duration)}
        if body is not None:
            request["body"] = body
        if point is not None:
            request["point"] = [float(p) for p in point]
        return dict(self._request("POST", "push", request))

    def plan(self, request: Mapping[str, Any]) -> PlanOutcome:
        """Plans one footstep with the server's active surface and planner.

        ``request`` is a plan body (docs/plan-request.md without ``surface``,
        ``planner`` and ``terrain``): ``state``, ``stance``,
        ``time_to_switch``, ``swing_side``, optional ``t_reversal``,
        ``limits``, ``goal``.
        """
        return PlanOutcome.from_json(self._request("POST", "plan", dict(request)))


__all__ = ["MODES", "Client", "goal_body"]
