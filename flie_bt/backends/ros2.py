"""The ``type: ros2`` backend type: sensors in over ROS 2, setpoints out to MAVROS (flie_bt.ros2.backend).

Its keys are pure dataclasses (:mod:`flie_bt.ros2.params`), so a mission is validated without rclpy; the
backend itself (and rclpy) is imported when it is built.
"""

from __future__ import annotations

import importlib
from typing import Any

from flie_bt.config.backends import BackendSchema, BackendType
from flie_bt.config.fields import dataclass_fields
from flie_bt.ros2.params import Ros2BackendParams, Ros2Params


def _schema() -> BackendSchema:
    return BackendSchema.of(dataclass_fields(Ros2BackendParams), {"ros2": Ros2Params})


def _factory(config: Any) -> Any:
    return importlib.import_module("flie_bt.ros2.backend").backend_factory(config)


BACKEND = BackendType("ros2", _schema, _factory)
