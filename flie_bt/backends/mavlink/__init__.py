"""The MAVLink real-vehicle backend: a PX4 or ArduPilot flight controller over MAVLink, a RealSense (or
the loopback simulator's camera), the project's NMPC on the companion. See docs/vehicle.md.

Parts: :mod:`.enu_ned` (every ENU/FLU ↔ NED/FRD conversion), :mod:`.link` (connection, heartbeat,
commands and ACKs), :mod:`.px4` / :mod:`.ardupilot` (modes), :mod:`.clock` (wall clock or lock-step),
:mod:`.camera` (camera sources), :mod:`.backend` (the Backend protocol). Its safety rules (link loss,
camera stall, geofence) are :mod:`flie_bt.safety`'s, set in the mission's one ``safety:`` section.


:func:`make_backend` builds one from a mission's ``backend`` section::

    backend:
      type: mavlink                         # its BACKEND type (flie_bt.config.backends)
      connection: udpout:127.0.0.1:14540    # pymavlink connection string
      autopilot: px4                        # or ardupilot
      control: position                     # or attitude (NMPC on the companion)
      sim_channel: tcp:127.0.0.1:14600      # only against the loopback simulator
      realsense: {width: 848, height: 480, fps: 30, mount_translation: [0.12, 0, 0]}
      nmpc: {horizon: 40}
      camera_source: ros2                   # or pose_source: ros2 — sensors over ROS 2 (flie_bt.ros2)
      ros2: {depth_topic: /camera/camera/aligned_depth_to_color/image_raw, pose_topic: /vrpn_mocap/flie/pose}
    safety: {heartbeat_timeout: 1.5, camera_timeout: 1.0, hold_time: 1.0, geofence_min: [-5, -5, -0.5],
             geofence_max: [5, 5, 3]}       # the mission's section: the runner's rules and the link's

The link rules' keys (``flie_bt.safety.LINK_KEYS``) are still accepted in a ``backend.safety:``
sub-section (older files; there the fence is the backend's alone); a key may not be in both.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from flie_bt.backends.realsense.source import RealSenseParams
from flie_bt.config.backends import RUN_LOOP_KEYS, BackendSchema, BackendType
from flie_bt.config.errors import MissionError, MissionErrors
from flie_bt.config.fields import build, dataclass_fields, key_mark, value_mark
from flie_bt.control.nmpc import NmpcParams
from flie_bt.ros2.params import Ros2Params
from flie_bt.safety.rules import LINK_KEYS, SafetyParams

__all__ = [
    "BACKEND",
    "SECTIONS",
    "MavlinkBackend",
    "MavlinkParams",
    "Phase",
    "RealSenseParams",
    "backend_factory",
    "make_backend",
]

_LAZY = ("MavlinkBackend", "MavlinkParams", "Phase")  # need pymavlink: imported on first use


def __getattr__(name: str) -> Any:
    """MavlinkBackend, MavlinkParams and Phase, imported on first use (they need pymavlink), so that
    :mod:`.enu_ned`, :mod:`.px4` and :mod:`.ardupilot` work without it."""
    if name in _LAZY:
        from flie_bt.backends.mavlink import backend

        return getattr(backend, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: Nested sections of the backend config and the parameter class each one fills (top level: MavlinkParams);
#: ``safety`` takes only the link keys (LINK_KEYS), the older place of the mission's ``safety:`` ones.
SECTIONS: dict[str, type] = {
    "safety": SafetyParams,
    "realsense": RealSenseParams,
    "nmpc": NmpcParams,
    "ros2": Ros2Params,
}
_RUN_LOOP_KEYS = (*RUN_LOOP_KEYS, "name")


def parse_config(
    config: Mapping[str, Any], safety: Mapping[str, Any] | None = None
) -> tuple[Any, SafetyParams, RealSenseParams, NmpcParams | None]:
    """(MavlinkParams, SafetyParams, RealSenseParams, NmpcParams or None) from a ``backend`` section and
    the mission's checked ``safety:`` section (its link keys); MissionErrors naming every bad key."""
    from flie_bt.backends.mavlink.backend import MavlinkParams

    errors: list[MissionError] = []
    mark = getattr(config, "mark", None)
    params = build(MavlinkParams, config, "backend", mark, errors, ignore=(*_RUN_LOOP_KEYS, *SECTIONS))
    _check_legacy_safety(config.get("safety"), set(safety or ()), value_mark(config, "safety", mark), errors)
    parts = {
        name: build(cls, config.get(name), f"backend.{name}", value_mark(config, name, mark), errors)
        for name, cls in SECTIONS.items()
    }
    if params is not None:
        for key, allowed in (
            ("control", ("position", "attitude")),
            ("autopilot", ("px4", "ardupilot")),
            ("pose_source", ("fc", "ros2")),
        ):
            if getattr(params, key) not in allowed:
                errors.append(
                    MissionError(
                        f"'{getattr(params, key)}' is not a {key}",
                        value_mark(config, key, mark),
                        f"backend.{key}",
                        " or ".join(allowed),
                    )
                )
        sources = ("auto", "sim", "realsense", "ros2", "none")
        if params.camera_source not in sources:
            errors.append(
                MissionError(
                    f"unknown camera_source '{params.camera_source}'",
                    value_mark(config, "camera_source", mark),
                    "backend.camera_source",
                    ", ".join(sources),
                )
            )
    if errors:
        raise MissionErrors(errors)
    nmpc = parts["nmpc"] if config.get("nmpc") is not None else None
    if nmpc is not None and "dt" not in config["nmpc"]:
        nmpc = dataclasses.replace(nmpc, dt=1.0 / params.control_rate)
    link = {k: tuple(v) if isinstance(v, list) else v for k, v in (safety or {}).items() if k in LINK_KEYS}
    return params, dataclasses.replace(parts["safety"], **link), parts["realsense"], nmpc


def _check_legacy_safety(section: Any, mission_keys: set[str], mark: Any, errors: list[MissionError]) -> None:
    """``backend.safety:`` holds only link keys, none of them also in the mission's ``safety:``."""
    if not isinstance(section, Mapping):
        return
    runner_keys = {f.name for f in dataclass_fields(SafetyParams)} - set(LINK_KEYS)
    for key in section:
        where, path = key_mark(section, key, mark), f"backend.safety.{key}"
        if key in runner_keys:
            message = f"'{key}' is a rule of the run, not of the link: set it in the mission's safety:"
            errors.append(MissionError(message, where, path, "one of " + ", ".join(LINK_KEYS)))
        elif key in mission_keys:
            message = f"'{key}' is set both in the mission's safety: section and in backend.safety"
            errors.append(MissionError(message, where, path, "one place: the mission's safety: section"))


def make_backend(
    config: Mapping[str, Any],
    base_dir: Path | None = None,
    seed: int = 0,
    safety: Mapping[str, Any] | None = None,
) -> Any:
    """Build a :class:`MavlinkBackend` from a mission's ``backend`` section and its checked ``safety:``
    section (connects at once).

    ``base_dir`` resolves a relative ``realsense.playback`` path; ``seed`` is unused (a vehicle is not
    random) but accepted for symmetry with the simulation. Raises MissionErrors for bad keys and
    BackendError when the flight controller (or the simulator) does not answer.
    """
    from flie_bt.backends.mavlink.backend import MavlinkBackend

    params, link_safety, realsense, nmpc = parse_config(config, safety)
    source = params.camera_source
    if source == "auto":
        source = "sim" if params.sim_channel else "realsense"
    backend = MavlinkBackend(
        dataclasses.replace(params, camera_source=source if source not in ("realsense", "ros2") else "none"),
        safety=link_safety,
        nmpc=nmpc,
    )
    if "ros2" in (source, params.pose_source):
        try:
            _attach_ros2(backend, _ros2_params(config), source == "ros2", params.pose_source == "ros2")
        except BaseException:
            backend.close()
            raise
    if source == "realsense":
        try:
            from flie_bt.backends.realsense import RealSenseCamera

            if realsense.playback and base_dir is not None and not Path(realsense.playback).is_absolute():
                realsense = dataclasses.replace(realsense, playback=str(Path(base_dir) / realsense.playback))
            backend.camera = RealSenseCamera(realsense, pose=backend.state, clock=backend.time)
        except BaseException:
            backend.close()
            raise
    return backend


def _ros2_params(config: Mapping[str, Any]) -> Ros2Params:
    """The ``ros2`` sub-section (already checked by :func:`parse_config`)."""
    errors: list[MissionError] = []
    built = build(Ros2Params, config.get("ros2"), "backend.ros2", None, errors)
    if errors:
        raise MissionErrors(errors)
    return built


def _attach_ros2(backend: Any, ros2: Ros2Params, camera: bool, pose: bool) -> None:
    """Sensors over ROS 2 (the ``ros2`` extra): one node, the camera source and/or the mocap/VIO pose
    forwarded to the flight controller (VISION_POSITION_ESTIMATE); frames are placed with that pose at
    their stamp when it is there, else with the flight controller's estimate."""
    try:
        from flie_bt.ros2.camera import Ros2Camera
        from flie_bt.ros2.node import Ros2Node
        from flie_bt.ros2.pose import Ros2Pose
    except ImportError as exc:
        raise RuntimeError(f"camera_source/pose_source 'ros2' needs the ros2 extra: {exc}") from exc
    node = Ros2Node("flie_bt", ros2.domain_id)
    vision = Ros2Pose(node.node, ros2) if pose else None
    backend.vision = vision if vision is not None else None
    if camera:
        backend.camera = Ros2Camera(
            node.node, ros2, pose=backend.state, clock=backend.time, poses=vision, owner=node
        )
    elif vision is not None:
        vision.owner = node


def backend_factory(config: Any) -> Any:
    """The ``flie-bt run`` factory (``backend: {type: flie_bt.backends.mavlink:backend_factory}``).

    Takes a flie_bt.mission_run.BackendConfig: the ``backend:`` section as written (marks kept for errors)
    and the checked ``safety:`` section.
    """
    raw = config.raw.get("backend") if hasattr(config, "raw") else None
    section = raw if isinstance(raw, Mapping) else getattr(config, "options", config)
    base_dir, seed = getattr(config, "base_dir", None), getattr(config, "seed", 0)
    return make_backend(section, base_dir, seed, getattr(config, "safety", None))


def _schema() -> BackendSchema:
    """The ``type: mavlink`` keys (MavlinkParams needs pymavlink: without it, a note and no checks)."""
    from flie_bt.backends.mavlink.backend import MavlinkParams

    schema = BackendSchema.of(dataclass_fields(MavlinkParams), SECTIONS)
    link = tuple(f for f in schema.nested["safety"] if f.name in LINK_KEYS)
    return dataclasses.replace(schema, nested={**schema.nested, "safety": link})


BACKEND = BackendType("mavlink", _schema, backend_factory)
