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
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from flie_bt.backends.pybullet.backend import BackendStats, PybulletBackend, SimulationParams
from flie_bt.backends.pybullet.camera import CameraParams, D455Camera
from flie_bt.backends.pybullet.flight_controller import FlightController, FlightControllerParams
from flie_bt.backends.pybullet.pose import PoseNoiseParams, PoseSource
from flie_bt.backends.pybullet.vehicle import Quadrotor, VehicleParams
from flie_bt.backends.pybullet.world import Box, Structure, World, load_world, world_from_text
from flie_bt.control.nmpc import NmpcParams
from flie_bt.faults import Faults
from flie_bt.ros2.params import Ros2Params
from flie_bt.trees.errors import MissionError, MissionErrors, suggest

__all__ = [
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
_TOP_LEVEL = {"name", "world", *SECTIONS, *(f.name for f in dataclasses.fields(SimulationParams))}


def _mark(config: Any, key: str, value: bool = True) -> Any:
    marks = getattr(config, "value_marks" if value else "key_marks", None)
    return marks.get(key) if isinstance(marks, dict) else None


def _coerce(value: Any, hint: Any, path: str, mark: Any) -> Any:
    """Check one value against a dataclass field's type hint (numbers, bools, strings, tuples)."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin is typing.Union or str(origin) == "<class 'types.UnionType'>":
        if value is None and type(None) in args:
            return None
        hint = next(a for a in args if a is not type(None))
        return _coerce(value, hint, path, mark)
    if origin is tuple:
        if not isinstance(value, (list, tuple)) or len(value) != len(args):
            raise MissionError(f"expected a list of {len(args)} numbers, got {value!r}", mark, path)
        return tuple(
            _coerce(v, a, f"{path}[{i}]", mark) for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if hint is bool:
        if not isinstance(value, bool):
            raise MissionError(f"expected true or false, got {value!r}", mark, path)
        return value
    if hint is float or hint is int:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise MissionError(f"expected a number, got {value!r}", mark, path)
        if hint is int:
            if int(value) != value:
                raise MissionError(f"expected a whole number, got {value!r}", mark, path)
            return int(value)
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise MissionError(f"expected a string, got {value!r}", mark, path)
        return value
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):  # nmpc.model, nmpc.hold
        return _build(hint, value, path, mark)
    return value


def _build(cls: type, config: Any, path: str, mark: Any = None) -> Any:
    """An instance of dataclass ``cls`` from a mapping of its field names (errors name the key)."""
    if config is None:
        return cls()
    if not isinstance(config, Mapping):
        raise MissionErrors([MissionError(f"expected a mapping, got {config!r}", mark, path)])
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    errors: list[MissionError] = []
    values = {}
    for key, value in config.items():
        kpath = f"{path}.{key}" if path else str(key)
        if key not in names:
            errors.append(
                MissionError(
                    f"unknown key '{key}'",
                    _mark(config, key, value=False),
                    kpath,
                    "one of " + ", ".join(names),
                    suggest(str(key), names),
                )
            )
            continue
        try:
            values[key] = _coerce(value, hints[key], kpath, _mark(config, key))
        except MissionError as exc:
            errors.append(exc)
        except MissionErrors as exc:
            errors.extend(exc.errors)
    if errors:
        raise MissionErrors(errors)
    return cls(**values)


def make_backend(
    config: Mapping[str, Any], base_dir: Path, seed: int = 0, faults: Faults | None = None
) -> PybulletBackend:
    """Build a :class:`PybulletBackend` from a mission's ``backend`` section.

    ``world`` (required) is a world file path, relative to ``base_dir`` (the mission file's directory)
    unless absolute. Raises :class:`~flie_bt.trees.errors.MissionErrors` naming every bad key.
    """
    errors: list[MissionError] = []
    for key in config:
        if key not in _TOP_LEVEL:
            errors.append(
                MissionError(
                    f"unknown key '{key}'",
                    _mark(config, key, value=False),
                    f"backend.{key}",
                    "one of " + ", ".join(sorted(_TOP_LEVEL)),
                    suggest(str(key), _TOP_LEVEL),
                )
            )
    name = config.get("name", "pybullet")
    if name != "pybullet":
        errors.append(
            MissionError(f"this is the pybullet backend, not '{name}'", _mark(config, "name"), "backend.name")
        )
    world_value = config.get("world")
    if not isinstance(world_value, str):
        errors.append(
            MissionError(
                "missing world file" if world_value is None else f"expected a file path, got {world_value!r}",
                _mark(config, "world") or getattr(config, "mark", None),
                "backend.world",
                "a world YAML path relative to the mission file",
            )
        )
    sim_cfg = {
        k: v
        for k, v in config.items()
        if k not in SECTIONS and k not in ("name", "world") and k in _TOP_LEVEL
    }
    parts: dict[str, Any] = {}
    for section, cls in [("sim", SimulationParams), *SECTIONS.items()]:
        try:
            if section == "sim":
                parts[section] = _build(cls, sim_cfg, "backend")
            else:
                parts[section] = _build(
                    cls, config.get(section), f"backend.{section}", _mark(config, section)
                )
        except MissionErrors as exc:
            errors.extend(exc.errors)
    if errors:
        raise MissionErrors(errors)
    world_path = Path(world_value)
    if not world_path.is_absolute():
        world_path = Path(base_dir) / world_path
    if not world_path.exists():
        raise MissionErrors(
            [MissionError(f"world file not found: {world_path}", _mark(config, "world"), "backend.world")]
        )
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
