"""Typed views of the server's JSON bodies (server/src/api.rs, app.rs).

Each dataclass names the members a script usually needs and keeps the whole
decoded body in ``raw``: the server may add members before this client
knows about them, and nothing should be lost on the way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


def _point(v: Any) -> tuple[float, float]:
    return float(v[0]), float(v[1])


def _pair(v: Any) -> tuple[float, float] | None:
    return _point(v) if v is not None else None


@dataclass(frozen=True)
class PluginSpec:
    """A plugin named with its parameters: ``{"kind": ..., "params": {...}}``."""

    kind: str
    params: dict[str, Any]

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> PluginSpec:
        return cls(kind=str(d["kind"]), params=dict(d.get("params") or {}))


@dataclass(frozen=True)
class PluginInfo:
    """One available plugin of a slot, with the JSON schema of its parameters."""

    name: str
    summary: str
    params: dict[str, Any]

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> PluginInfo:
        return cls(name=str(d["name"]), summary=str(d.get("summary", "")), params=dict(d.get("params") or {}))


@dataclass(frozen=True)
class SlotView:
    """A plugin slot (``surface``, ``planner``, ``controller``): what is active, what could be."""

    slot: str
    active: PluginSpec
    available: list[PluginInfo]
    raw: dict[str, Any] = field(repr=False, compare=False)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> SlotView:
        return cls(
            slot=str(d["slot"]),
            active=PluginSpec.from_json(d["active"]),
            available=[PluginInfo.from_json(p) for p in d.get("available", [])],
            raw=d,
        )

    def names(self) -> list[str]:
        """The names of the available plugins."""
        return [p.name for p in self.available]


@dataclass(frozen=True)
class SwapResult:
    """The outcome of a plugin swap: ``result`` is ``applied`` once the new plugin is active."""

    result: str
    slot: str
    active: PluginSpec
    raw: dict[str, Any] = field(repr=False, compare=False)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> SwapResult:
        return cls(result=str(d["result"]), slot=str(d["slot"]), active=PluginSpec.from_json(d["active"]), raw=d)


@dataclass(frozen=True)
class Waypoint:
    """A timed goal point; ``t`` in seconds from the time the goal is set."""

    t: float
    point: tuple[float, float]


@dataclass(frozen=True)
class Goal:
    """The planner's goal: a point, a point moving at ``velocity``, or timed waypoints."""

    point: tuple[float, float] | None
    velocity: tuple[float, float] | None
    waypoints: list[Waypoint] | None
    raw: dict[str, Any] = field(repr=False, compare=False)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Goal:
        w = d.get("waypoints")
        return cls(
            point=_pair(d.get("point")),
            velocity=_pair(d.get("velocity")),
            waypoints=[Waypoint(float(p["t"]), _point(p["point"])) for p in w] if w is not None else None,
            raw=d,
        )


@dataclass(frozen=True)
class WalkParams:
    """The walking parameters (BRIEF §2.6, §3)."""

    t_reversal: tuple[float, float]
    swing_duration: float
    transition_duration: float
    planning_start: float
    swing_height: float
    goal_gain: float
    raw: dict[str, Any] = field(repr=False, compare=False)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> WalkParams:
        return cls(
            t_reversal=_point(d["t_reversal"]),
            swing_duration=float(d["swing_duration"]),
            transition_duration=float(d["transition_duration"]),
            planning_start=float(d["planning_start"]),
            swing_height=float(d["swing_height"]),
            goal_gain=float(d["goal_gain"]),
            raw=d,
        )


@dataclass(frozen=True)
class LastPlan:
    """The newest footstep plan the server made (``status.last_plan``).

    ``source`` is ``planner`` or ``fallback`` (then ``reason`` says why);
    ``planner`` is the active planner's kind (``remote`` for a planner behind
    a Zenoh query).
    """

    source: str
    reason: str | None
    planner: str
    footstep: tuple[float, float, float]
    converged: bool
    elapsed_us: float

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> LastPlan:
        f = d["footstep"]
        return cls(
            source=str(d["source"]),
            reason=d.get("reason"),
            planner=str(d.get("planner", "")),
            footstep=(float(f[0]), float(f[1]), float(f[2])),
            converged=bool(d.get("converged", False)),
            elapsed_us=float(d.get("elapsed_us", 0.0)),
        )


@dataclass(frozen=True)
class Status:
    """The ``/api/v1/status`` body (also what ``<ns>/data/server/status`` publishes).

    ``plugins`` maps each slot to its active plugin (the server lists them as
    ``slot:kind``); ``ticks``, ``robot`` and ``bridge`` stay dicts because
    their members follow the robot and the bridge in use.
    """

    mode: str
    phase: str
    walking: bool
    estop: bool
    ticks: dict[str, Any]
    robot: dict[str, Any]
    bridge: dict[str, Any]
    plugins: dict[str, PluginSpec]
    planner_fallbacks: int
    uptime_s: float
    safe_entries: int
    safe_reason: str | None
    goal: Goal | None
    last_plan: LastPlan | None
    raw: dict[str, Any] = field(repr=False, compare=False)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Status:
        plugins: dict[str, PluginSpec] = {}
        for p in d.get("plugins", []):
            slot, _, kind = str(p["kind"]).partition(":")
            plugins[slot] = PluginSpec(kind=kind, params=dict(p.get("params") or {}))
        goal = d.get("goal")
        last_plan = d.get("last_plan")
        return cls(
            mode=str(d["mode"]),
            phase=str(d["phase"]),
            walking=bool(d["walking"]),
            estop=bool(d["estop"]),
            ticks=dict(d.get("ticks") or {}),
            robot=dict(d.get("robot") or {}),
            bridge=dict(d.get("bridge") or {}),
            plugins=plugins,
            planner_fallbacks=int(d.get("planner_fallbacks", 0)),
            uptime_s=float(d.get("uptime_s", 0.0)),
            safe_entries=int(d.get("safe_entries", 0)),
            safe_reason=d.get("safe_reason"),
            goal=Goal.from_json(goal) if goal is not None else None,
            last_plan=LastPlan.from_json(last_plan) if last_plan is not None else None,
            raw=d,
        )


@dataclass(frozen=True)
class PlanOutcome:
    """The answer of ``plan()``: the footstep plan and where it came from.

    ``source`` is ``planner`` (the active planner answered within the
    deadline) or ``fallback`` (the LIPM closed form, with ``reason``).
    ``plan`` is the planner's full answer (``switch_state``, ``residual``,
    ``failure``, ...).
    """

    footstep: tuple[float, float, float]
    converged: bool
    source: str
    reason: str | None
    planner: str
    elapsed_us: float
    plan: dict[str, Any]
    raw: dict[str, Any] = field(repr=False, compare=False)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> PlanOutcome:
        plan = dict(d["plan"])
        f = plan["footstep"]
        return cls(
            footstep=(float(f[0]), float(f[1]), float(f[2])),
            converged=bool(plan.get("converged", False)),
            source=str(d["source"]),
            reason=d.get("reason"),
            planner=str(d.get("planner", "")),
            elapsed_us=float(d.get("elapsed_us", 0.0)),
            plan=plan,
            raw=d,
        )
