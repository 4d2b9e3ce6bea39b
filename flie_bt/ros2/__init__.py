"""ROS 2 sensors in, setpoints and mission out (the optional ``ros2`` extra: rclpy + Fast DDS wheels).

Parts: :mod:`.params` (topics, frames, QoS: the ``backend.ros2`` section), :mod:`.convert` (messages ↔
arrays, no DDS), :mod:`.node` (one rclpy node spun in a thread), :mod:`.camera` (depth + colour +
CameraInfo paired by stamp: a camera source), :mod:`.pose` (PoseStamped or Odometry in),
:mod:`.mission_out` (tree status, clouds, path, markers, γ out) and :mod:`.hook` (where it attaches),
:mod:`.backend` (``type: ros2``: sensors in, setpoints out to MAVROS), :mod:`.loopback` (the simulated
vehicle publishing as the drivers do). Frames follow REP 103/105: world ENU
(``map``/``odom``), body FLU (``base_link``), camera optical x right, y down, z forward.
See docs/vehicle.md, "ROS 2".
"""
