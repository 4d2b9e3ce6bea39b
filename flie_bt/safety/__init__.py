"""Safety: the rules that hold whatever the tree does, on every backend.

* :mod:`flie_bt.safety.rules` — the mission's one ``safety:`` section (:class:`SafetyParams`), the rule
  objects (geofence, controller watchdog, heartbeat, camera stall) under one :class:`SafetyMonitor` with
  one :class:`SafetyEvent`; :class:`FencedBackend`. The MAVLink backend's link rules are the same objects.
* :mod:`flie_bt.safety.stop` — the one stop sequence, :class:`HoldThenLand`.
* :mod:`flie_bt.safety.layer` — the seen-space layer (:class:`SafeBackend`): every frame fused into a
  voxel map, every reference checked (and re-routed) before it is flown, a reactive stop at the control
  rate. Its pure geometry lives in :mod:`flie_bt.perception.seen_space` and :mod:`flie_bt.planning.routes`.

docs/safety.md describes the whole layer.
"""

from flie_bt.safety.layer import SafeBackend
from flie_bt.safety.rules import (
    LINK_KEYS,
    CameraStallRule,
    ControllerWatchdog,
    Facts,
    FencedBackend,
    Geofence,
    GeofenceRule,
    HeartbeatRule,
    SafetyEvent,
    SafetyMonitor,
    SafetyParams,
)
from flie_bt.safety.stop import HoldThenLand

__all__ = [
    "LINK_KEYS",
    "CameraStallRule",
    "ControllerWatchdog",
    "Facts",
    "FencedBackend",
    "Geofence",
    "GeofenceRule",
    "HeartbeatRule",
    "HoldThenLand",
    "SafeBackend",
    "SafetyEvent",
    "SafetyMonitor",
    "SafetyParams",
]
