"""Safety: the rules that hold whatever the tree does, on every backend.

* :mod:`flie_bt.safety.rules` — the ``safety:`` section (:class:`SafetyParams`), the geofence, the
  controller watchdog (:class:`SafetyMonitor`, :class:`FencedBackend`).
* :mod:`flie_bt.safety.layer` — the seen-space layer (:class:`SafeBackend`): every frame fused into a
  voxel map, every reference checked (and re-routed) before it is flown, a reactive stop at the control
  rate. Its pure geometry lives in :mod:`flie_bt.perception.seen_space` and :mod:`flie_bt.planning.routes`.

docs/safety.md describes the whole layer.
"""

from flie_bt.safety.layer import Intervention, SafeBackend
from flie_bt.safety.rules import FencedBackend, Geofence, SafetyMonitor, SafetyParams, Violation

__all__ = [
    "FencedBackend",
    "Geofence",
    "Intervention",
    "SafeBackend",
    "SafetyMonitor",
    "SafetyParams",
    "Violation",
]
