"""Typed views of the server's JSON bodies (server/src/api.rs, app.rs).

Each dataclass names the members a script usually needs and keeps the whole
decoded body in ``raw``: the server may add members before this client
knows about them, and nothing should be lost on the way.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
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


def _vec3(v: Any) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


@dataclass(frozen=True)
class GaitParams:
    """The gait parameters of the walking state machine (``/api/v1/params``).

    Durations in s, lengths in m; ``deploy/server.toml`` (section ``[gait]``)
    documents each with its default, ``/api/v1/params/schema`` gives the
    ranges. ``raw`` is the body as the server sent it: what ``set_params``
    merges its changes into.
    """

    t_reversal: tuple[float, float]
    dual_support: float
    transition: float
    lift: float
    land: float
    lift_height: float
    plan_ratio: float
    replan_period: float
    replan_until: float
    replan_deviation: float
    landing_timeout: float
    landing_depth: float
    touchdown_speed: float
    width_bias: float
    width_target: float
    width_gain: float
    approach_speed: float
    step_x: tuple[float, float]
    step_y: tuple[float, float]
    handover: float
    height_rise: float
    start_offset: float
    release: float
    max_tilt: float
    min_height_ratio: float
    max_lean: float
    raw: dict[str, Any] = field(repr=False, compare=False)

    _PAIRS = ("t_reversal", "step_x", "step_y")

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> GaitParams:
        names = [f.name for f in fields(cls) if f.name != "raw"]
        values = {k: _point(d[k]) if k in cls._PAIRS else float(d[k]) for k in names}
        return cls(**values, raw=d)

    def step_time(self) -> float:
        """Touchdown to touchdown: two transitions, the dual support, the lift and the landing."""
        return 2.0 * self.transition + self.dual_support + self.lift + self.land


@dataclass(frozen=True)
class ModeView:
    """Where the walk stands (``/api/v1/mode``, also the answer of ``set_mode``).

    ``phase`` is the state machine's (``held``, ``lowering``, ``handover``,
    ``releasing``, a step phase, ``fallen``, ``catching``); ``walking``: the
    robot balances by stepping; ``can_walk``: the controller in the slot can
    balance the robot (a posture controller such as ``joint_impedance`` or
    ``damping`` cannot).
    """

    phase: str
    walking: bool
    can_walk: bool
    raw: dict[str, Any] = field(repr=False, compare=False)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> ModeView:
        return cls(phase=str(d["phase"]), walking=bool(d["walking"]), can_walk=bool(d["can_walk"]), raw=d)


@dataclass(frozen=True)
class Fall:
    """A fall the state machine detected (``status.fall``): robot time (s), why
    (``tilt``, ``height`` or ``lean``), the CoM (m, estimator frame) and the torso tilt (rad)."""

    time: float
    reason: str
    com: tuple[float, float, float]
    tilt: float

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Fall:
        return cls(time=float(d["time"]), reason=str(d["reason"]), com=_vec3(d["com"]), tilt=float(d["tilt"]))


@dataclass(frozen=True)
class Footstep:
    """One touchdown (``status.footsteps``): where the ``side`` foot was to land
    (``target``) and where it did (``position``), estimator frame, m.
    ``contact`` is false when the landing timed out without sensing the ground."""

    step: int
    time: float
    side: str
    target: tuple[float, float, float]
    position: tuple[float, float, float]
    contact: bool

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Footstep:
        return cls(
            step=int(d["step"]),
            time=float(d["time"]),
            side=str(d["side"]),
            target=_vec3(d["target"]),
            position=_vec3(d["position"]),
            contact=bool(d["contact"]),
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

    ``mode`` is the control loop's (``starting``, ``active``, ``safe``);
    ``phase``, ``walking``, ``stance``, ``steps`` and ``can_walk`` are the
    walking state machine's (see :class:`ModeView`), ``fall`` the last fall
    (``None`` before any), ``footsteps`` the newest touchdowns, oldest first,
    and ``landing_target`` the swing foot's target while one is set.
    ``plugins`` maps each slot to its active plugin (the server lists them as
    ``slot:kind``); ``ticks``, ``robot`` and ``bridge`` stay dicts because
    their members follow the robot and the bridge in use.
    """

    mode: str
    phase: str
    walking: bool
    stance: str
    steps: int
    can_walk: bool
    fall: Fall | None
    footsteps: list[Footstep]
    landing_target: tuple[float, float, float] | None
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
        fall = d.get("fall")
        target = d.get("landing_target")
        return cls(
            mode=str(d["mode"]),
            phase=str(d["phase"]),
            walking=bool(d["walking"]),
            stance=str(d["stance"]),
            steps=int(d["steps"]),
            can_walk=bool(d["can_walk"]),
            fall=Fall.from_json(fall) if fall is not None else None,
            footsteps=[Footstep.from_json(f) for f in d.get("footsteps", [])],
            landing_target=_vec3(target) if target is not None else None,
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
