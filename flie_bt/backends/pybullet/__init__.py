"""The PyBullet simulation backend: worlds of textured blocks, a quadrotor with an emulated PixHawk
attitude loop, the NMPC, a D455 camera and a (optionally drifting) motion-capture pose.

Parts, one job each: :mod:`.world` (world files and ground truth), :mod:`.scene` (bodies and textures),
:mod:`.vehicle` (rigid body and motors), :mod:`.flight_controller` (attitude loop and mixer),
:mod:`.camera` (D455), :mod:`.pose` (pose errors), :mod:`.backend` (the Backend protocol).

:func:`make_backend` builds one from a mission's ``backend`` section (see ``docs/worlds.md``)::

    backend:
      name: pybullet
      world: worlds/single_structure.yaml   # relative to the mission file's directory
      gui: false                            # plus any SimulationParams field
      vehicle: {mass: 1.5}                  # VehicleParams fields
      flight_controller: {attitude_gain: 5.0}
      camera: {width: 848, height: 480, mount_translation: [0.12, 0, 0]}
      pose: {drift_velocity: [0.002, 0, 0]}  # PoseNoiseParams fields
      nmpc: {horizon: 40}                    # NmpcParams fields
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from flie_bt.backends.pybullet.backend import BackendStats, PybulletBackend, SimulationParams
from flie_bt.backends.pybullet.camera import CameraParams, D455Camera
from flie_bt.backends.pybullet.flight_controller import FlightController, FlightControllerParams
from flie_bt.backends.pybullet.pose import PoseNoiseParams, PoseSource
from flie_bt.backends.pybullet.vehicle import Quadrotor, VehicleParams
from flie_bt.backends.pybullet.world import Box, Structure, World, load_world, world_from_text
from flie_bt.config.backends import RUN_LOOP_KEYS, BackendSchema, BackendType
from flie_bt.config.errors import Mark, MissionError, MissionErrors, display_path
from flie_bt.config.fields import Field, build, dataclass_fields, value_mark
from flie_bt.config.marked_yaml import MarkedDict
from flie_bt.control.nmpc import NmpcParams
from flie_bt.faults import Faults
from flie_bt.ros2.params import Ros2Params

__all__ = [
    "BACKEND",
    "SECTIONS",
    "BackendStats",
    "Box",
    "CameraParams",
    "D455Camera",
    "FlightController",
    "FlightControllerParams",
    "PoseNoiseParams",
    "PoseSource",
    "PybulletBackend",
    "Quadrotor",
    "SimulationParams",
    "Structure",
    "VehicleParams",
    "World",
    "load_world",
    "make_backend",
    "world_from_text",
]

#: Nested sections of the backend config and the parameter class each one fills.
SECTIONS: dict[str, type] = {
    "vehicle": VehicleParams,
    "flight_controller": FlightControllerParams,
    "camera": CameraParams,
    "pose": PoseNoiseParams,
    "nmpc": NmpcParams,
    "ros2": Ros2Params,  # mission out on ROS 2 only (flie_bt.ros2.hook); the simulation ignores it
}
_OWN_KEYS = ("name", "world")  # besides SimulationParams' fields and SECTIONS


def _schema() -> BackendSchema:
    """The ``type: pybullet`` keys, read from the parameter dataclasses so they cannot drift."""
    world = Field("world", str, doc="world file, relative to the mission file")
    vehicle, camera = dataclass_fields(VehicleParams), dataclass_fields(CameraParams)
    return BackendSchema.of(
        (world, *dataclass_fields(SimulationParams)), SECTIONS, vehicle=vehicle, camera=camera
    )


def _check_world(checked: dict, raw: Any, mark: Mark, base_dir: Path, errors: list[MissionError]) -> None:
    """The world file's own errors, located in it: ``validate`` then catches a broken world too."""
    world = checked.get("world")
    if not isinstance(world, str):
        return
    path = (Path(base_dir) / world).resolve()
    if path.is_file():
        try:
            load_world(path, display_name=display_path(path))
        except MissionErrors as exc:
            errors.extend(exc.errors)


def make_backend(
    config: Mapping[str, Any], base_dir: Path, seed: int = 0, faults: Faults | None = None
) -> PybulletBackend:
    """Build a :class:`PybulletBackend` from a mission's ``backend`` section.

    ``world`` (required) is a world file path, relative to ``base_dir`` (the mission file's directory)
    unless absolute. Raises :class:`~flie_bt.config.errors.MissionErrors` naming every bad key.
    """
    errors: list[MissionError] = []
    mark = getattr(config, "mark", None)
    name = config.get("name", "pybullet")
    if name != "pybullet":
        errors.append(
            MissionError(
                f"this is the pybullet backend, not '{name}'",
                value_mark(config, "name", mark),
                "backend.name",
            )
        )
    world_value = config.get("world")
    if not isinstance(world_value, str):
        errors.append(
            MissionError(
                "missing world file" if world_value is None else f"expected a file path, got {world_value!r}",
                value_mark(config, "world", mark),
                "backend.world",
                "a world YAML path relative to the mission file",
            )
        )
    parts = {"sim": build(SimulationParams, config, "backend", mark, errors, ignore=(*_OWN_KEYS, *SECTIONS))}
    for section, cls in SECTIONS.items():
        smark = value_mark(config, section, mark)
        parts[section] = build(cls, config.get(section), f"backend.{section}", smark, errors)
    if errors:
        raise MissionErrors(errors)
    world_path, wmark = Path(world_value), value_mark(config, "world", mark)
    if not world_path.is_absolute():
        world_path = Path(base_dir) / world_path
    if not world_path.exists():
        raise MissionErrors([MissionError(f"world file not found: {world_path}", wmark, "backend.world")])
    world = load_world(world_path)
    nmpc = parts["nmpc"]
    if config.get("nmpc") is None or "dt" not in config.get("nmpc", {}):
        nmpc = dataclasses.replace(nmpc, dt=1.0 / parts["sim"].control_rate)
    return PybulletBackend(
        world,
        sim=parts["sim"],
        vehicle=parts["vehicle"],
        flight_controller=parts["flight_controller"],
        camera=parts["camera"],
        pose=parts["pose"],
        nmpc=nmpc,
        seed=seed,
        faults=faults if faults is not None else Faults(),
    )


def backend_factory(config: Any) -> PybulletBackend:
    """The ``type: pybullet`` factory: a flie_bt.mission_run.BackendConfig -> :func:`make_backend`, with
    the section as written (its marks: the backend's errors point at the file), the mission's top-level
    vehicle/camera sections, the command line's ``--gui``/``--realtime`` and the mission's faults."""
    from flie_bt.faults import faults_from_config

    raw = config.raw.get("backend")
    section = MarkedDict()
    if isinstance(raw, MarkedDict):
        section.mark = raw.mark
        for key, value in raw.items():
            if key in RUN_LOOP_KEYS:
                continue
            section[key] = value
            section.key_marks[key] = raw.key_marks.get(key, raw.mark)
            section.value_marks[key] = raw.value_marks.get(key, raw.mark)
    for name in ("vehicle", "camera"):
        given = config.raw.get(name)
        if isinstance(given, dict) and name not in section:
            section[name] = given
    if config.gui:
        section["gui"] = True
    if config.realtime:
        section["realtime"] = True
    faults = faults_from_config(config.faults, run_seed=config.seed)
    return make_backend(section, config.base_dir, seed=config.seed, faults=faults)


BACKEND = BackendType("pybullet", _schema, backend_factory, _check_world)
