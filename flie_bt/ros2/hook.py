"""Where mission out attaches: ``backend.ros2.publish: true`` adds a :class:`MissionPublisher` beside the
run recorder (both get every ``start`` / ``on_tick`` / ``finish``; the run recorder stays the primary:
its attributes are what the CLI reads). Any backend type whose section accepts ``ros2`` (scripted,
pybullet, mavlink) can ask for it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from flie_bt.ros2.params import Ros2Params


class _Tee:
    """Feeds a primary recorder and the mission-out publisher; closes the publisher's node at the end."""

    def __init__(self, primary: Any, publisher: Any, node: Any) -> None:
        self._primary, self._publisher, self._node = primary, publisher, node

    def start(self, mission: Any, backend: Any, tree: Any) -> None:
        self._primary.start(mission, backend, tree)
        self._publisher.start(mission, backend, tree)

    def on_tick(self, tree: Any, backend: Any) -> None:
        self._primary.on_tick(tree, backend)
        self._publisher.on_tick(tree, backend)

    def finish(self, outcome: str, interrupted: bool, messages: Any = (), **info: Any) -> Any:
        try:
            return self._primary.finish(outcome, interrupted, messages, **info)
        finally:
            try:
                self._publisher.finish(outcome, interrupted, messages)
            finally:
                self._node.close()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._primary, name)


def ros2_params(section: Mapping[str, Any] | None) -> Ros2Params | None:
    """The mission's ``backend.ros2`` section (already validated by the backend) when it asks to publish."""
    if not isinstance(section, Mapping) or not section.get("publish"):
        return None
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in section.items()}
    return Ros2Params(**values)


def with_mission_out(recorder: Any, backend_section: Mapping[str, Any] | None) -> Any:
    """``recorder`` itself, or a tee that also publishes the mission on ROS 2 (``ros2.publish: true``)."""
    params = ros2_params(backend_section.get("ros2") if isinstance(backend_section, Mapping) else None)
    if params is None:
        return recorder
    from flie_bt.ros2.mission_out import MissionPublisher
    from flie_bt.ros2.node import Ros2Node

    node = Ros2Node("flie_bt_mission_out", params.domain_id)
    return _Tee(recorder, MissionPublisher(node.node, params), node)
