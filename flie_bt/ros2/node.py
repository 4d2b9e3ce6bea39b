"""One rclpy node in its own context, spun by an executor thread (callbacks never run in the tick loop).

Its own ``rclpy.Context`` keeps flie-bt's node apart from any other rclpy user in the process (a test's
loopback node, a user's script). QoS profiles as the drivers use them: :data:`SENSOR` (best effort,
keep last 5: realsense2_camera, vrpn_mocap, VIO), :data:`RELIABLE` (setpoints, as MAVROS subscribes),
:data:`LATCHED` (reliable, transient local: the slow mission-out topics).

Fast DDS's defaults move camera images badly: a 848x480 frame exceeds the 0.5 MB shared-memory
segment and a reliable writer's 3 s heartbeat period makes a lost fragment cost seconds. Unless the
environment already names a profile, the first node of a process loads ``data/fastdds_large_images.xml``
(16 MB segment, 20 ms heartbeat), as image pipelines on ROS 2 are usually tuned; set
``FASTRTPS_DEFAULT_PROFILES_FILE`` yourself to use your own.
"""

from __future__ import annotations

import contextlib
import os
import threading
from pathlib import Path
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

PROFILE = Path(__file__).with_name("data") / "fastdds_large_images.xml"
SENSOR = qos_profile_sensor_data
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


class Ros2Node:
    """``node`` for publishers and subscriptions; ``close()`` stops the thread and the context."""

    def __init__(self, name: str, domain_id: int = -1) -> None:
        if (
            "FASTRTPS_DEFAULT_PROFILES_FILE" not in os.environ
            and "FASTDDS_DEFAULT_PROFILES_FILE" not in os.environ
        ):
            os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(PROFILE)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, **({"domain_id": domain_id} if domain_id >= 0 else {}))
        self.node: Any = rclpy.create_node(name, context=self.context)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name=f"ros2-{name}", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        with contextlib.suppress(ExternalShutdownException, RuntimeError):
            while self.context.ok():
                self._executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        """Shut the context down and join the spinner; safe to call twice."""
        if self.context.ok():
            self.context.try_shutdown()
        self._thread.join(timeout=2.0)
        with contextlib.suppress(Exception):
            self._executor.shutdown(timeout_sec=0.5)
            self.node.destroy_node()
