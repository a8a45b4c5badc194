"""Python client for the Pointfoot control server.

Two transports with the same methods and the same typed results:

- :class:`HttpClient` talks to the HTTP API (``/api/v1/...``) with the
  standard library only;
- :class:`ZenohClient` sends the same requests as Zenoh queries on
  ``<robot>/ctl/server/...`` (docs/zenoh-api.md) and subscribes to the
  published status.

Errors from the server raise :class:`PointfootError` subclasses carrying the
server's ``detail`` and ``field``; no answer in time raises
:class:`PointfootTimeout`.
"""

from ._base import MODES, Client
from .errors import (
    BadRequest,
    Conflict,
    ConnectionFailed,
    InvalidField,
    NotFound,
    PointfootError,
    PointfootTimeout,
    Unauthorized,
    Unavailable,
)
from .http import HttpClient
from .types import (
    Fall,
    Footstep,
    GaitParams,
    Goal,
    LastPlan,
    ModeView,
    PlanOutcome,
    PluginInfo,
    PluginSpec,
    SlotView,
    Status,
    SwapResult,
    Waypoint,
)
from .zenoh_client import StatusSubscription, ZenohClient, zenoh_config

__version__ = "0.1.0"

__all__ = [
    "MODES",
    "BadRequest",
    "Client",
    "Conflict",
    "ConnectionFailed",
    "Fall",
    "Footstep",
    "GaitParams",
    "Goal",
    "HttpClient",
    "InvalidField",
    "LastPlan",
    "ModeView",
    "NotFound",
    "PlanOutcome",
    "PluginInfo",
    "PluginSpec",
    "PointfootError",
    "PointfootTimeout",
    "SlotView",
    "Status",
    "StatusSubscription",
    "SwapResult",
    "Unauthorized",
    "Unavailable",
    "Waypoint",
    "ZenohClient",
    "zenoh_config",
]
