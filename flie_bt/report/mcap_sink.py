"""The MCAP recording of a run (``run.mcap``) and its live view, with the Foxglove SDK.

:class:`McapSink` is one :class:`~flie_bt.report.events.MissionSubscriber`: it turns the mission events
into Foxglove's well-known schemas (protobuf) and JSON channels on one SDK ``Context`` of its own, to
which the MCAP writer and, with ``live_port``, the SDK's WebSocket server are both attached — so the
file and the live view carry the very same channels and messages. Topics and schemas: docs/recording.md.

Why these choices:

- Times are the backend's clock (simulated seconds, the vehicle's clock on MAVLink), as MCAP log
  times and message stamps alike: a recording scrubs in mission time, and the live server broadcasts
  it (the WebSocket ``time`` capability) so the app's clock follows the vehicle, not the wall.
- Written as it goes: the SDK writes a chunk when it reaches ``chunk_size`` and :meth:`McapSink.on_step`
  ends the current chunk every ``flush_period`` wall seconds, so a killed run's file holds every chunk
  up to its last flush (read it with a streaming reader; it has no summary section).
- State that grows (the flown path, the view poses) is republished whole, the path every
  ``path_period`` s: Foxglove shows the latest message of a topic after a seek, so each message must
  stand alone. Live, the scene's state (structures, view poses, targets) is also repeated with the
  path, for a client that connects after it was sent (the SDK keeps no latched messages).
- RGB is JPEG (a CompressedImage); depth is a RawImage ``16UC1`` in millimetres inside zstd-compressed
  chunks, because the app decodes a PNG through the browser to 8 bits and would lose the metres.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import foxglove
import numpy as np
from foxglove import Channel, Context
from foxglove.channels import (
    CameraCalibrationChannel,
    CompressedImageChannel,
    FrameTransformChannel,
    LogChannel,
    PointCloudChannel,
    RawImageChannel,
    SceneUpdateChannel,
)
from foxglove.mcap import MCAPWriteOptions
from foxglove.messages import (
    ArrowPrimitive,
    CameraCalibration,
    Color,
    CompressedImage,
    CubePrimitive,
    FrameTransform,
    LinePrimitive,
    LinePrimitiveLineType,
    Log,
    LogLevel,
    PackedElementField,
    PackedElementFieldNumericType,
    Point3,
    PointCloud,
    Pose,
    Quaternion,
    RawImage,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

from flie_bt.perception import camera
from flie_bt.report.events import Frame, Message, RunEnd, RunStart, Step, TreeChange
from flie_bt.report.telemetry import COLUMN_SPEC, missing_value

MCAP_FILE = "run.mcap"
WORLD, BASE, CAMERA = "world", "base", "camera"

#: topic -> schema name, in the order docs/recording.md lists them.
TOPICS: dict[str, str] = {
    "/tf": "foxglove.FrameTransform",
    "/flie/telemetry": "flie.Telemetry",
    "/flie/scene": "flie.Scene",
    "/flie/standoff": "flie.Standoff",
    "/flie/camera/rgb": "foxglove.CompressedImage",
    "/flie/camera/depth": "foxglove.RawImage",
    "/flie/camera/calibration": "foxglove.CameraCalibration",
    "/flie/cloud": "foxglove.PointCloud",
    "/flie/cloud/merged": "foxglove.PointCloud",
    "/flie/path": "foxglove.SceneUpdate",
    "/flie/view_poses": "foxglove.SceneUpdate",
    "/flie/targets": "foxglove.SceneUpdate",
    "/flie/structures": "foxglove.SceneUpdate",
    "/flie/tree": "flie.TreeStatus",
    "/flie/log": "foxglove.Log",
}

_JSON_KIND = {"float": "number", "int": "integer", "str": "string"}
TELEMETRY_SCHEMA: dict[str, Any] = {
    "title": "flie.Telemetry",
    "type": "object",
    "description": "One telemetry.csv row per control step (docs/report.md); null where the row is empty.",
    "properties": {
        name: {"type": [_JSON_KIND[kind], "null"], "description": doc} for name, kind, doc in COLUMN_SPEC
    },
}
SCENE_SCHEMA: dict[str, Any] = {
    "title": "flie.Scene",
    "type": "object",
    "description": "Scene recognition on a scored frame: γ_similarity against the dynamic threshold.",
    "properties": {
        "similarity": {"type": "number"},
        "threshold": {"type": "number"},
        "revisit": {"type": "boolean"},
    },
}
STANDOFF_SCHEMA: dict[str, Any] = {
    "title": "flie.Standoff",
    "type": "object",
    "description": "Distance to the point of interest against the desired standoff d_safety, m.",
    "properties": {
        "distance": {"type": "number"},
        "desired": {"type": "number"},
        "error": {"type": "number"},
    },
}
TREE_SCHEMA: dict[str, Any] = {
    "title": "flie.TreeStatus",
    "type": "object",
    "description": "Every node of the behaviour tree when some node's status changed (depth-first).",
    "properties": {
        "root_status": {"type": "string"},
        "tip": {"type": "string"},
        "text": {"type": "string", "description": "the ASCII tree with statuses, as in tree.log"},
        "nodes": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "depth": {"type": "integer"},
                    "name": {"type": "string"},
                    "type": {"type": "string"},
                    "status": {"type": "string"},
                    "feedback": {"type": "string"},
                },
            },
        },
    },
}
_COLUMNS = tuple(
    (name, kind, None if kind == "float" else missing_value(name)) for name, kind, _ in COLUMN_SPEC
)
_LEVELS = {"info": LogLevel.Info, "warning": LogLevel.Warning, "error": LogLevel.Error}


def _ns(t: float) -> int:
    return max(0, round(float(t) * 1e9))


def _stamp(t: float) -> Timestamp:
    ns = _ns(t)
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def quaternion_rpy(roll: float, pitch: float, yaw: float) -> Quaternion:
    """The rotation world-from-body of ZYX Euler angles (``perception.camera.quaternion_rpy``)."""
    x, y, z, w = camera.quaternion_rpy(roll, pitch, yaw)
    return Quaternion(x=x, y=y, z=z, w=w)


def quaternion_matrix(r: np.ndarray) -> Quaternion:
    """The unit quaternion of a 3x3 rotation matrix (Shepperd's method: stable for every angle)."""
    m = np.asarray(r, dtype=float)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * math.sqrt(trace + 1.0)
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    return Quaternion(x=float(x), y=float(y), z=float(z), w=float(w))


def _vec(p: Sequence[float]) -> Vector3:
    return Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def _point(p: Sequence[float]) -> Point3:
    return Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def _yaw_pose(p: Sequence[float], yaw: float) -> Pose:
    return Pose(position=_vec(p), orientation=quaternion_rpy(0.0, 0.0, yaw))


def _finite(x: Any) -> bool:
    return x is not None and not (isinstance(x, float) and math.isnan(x))


def _json_row(row: Any) -> dict[str, Any]:
    """The telemetry row as telemetry.csv reads back (:func:`~flie_bt.report.telemetry.missing_value`
    for a missing int or string), in JSON: a missing or NaN float is null."""
    out: dict[str, Any] = {}
    for name, kind, missing in _COLUMNS:
        value = row.get(name)
        if value is None:
            out[name] = missing
        elif kind == "float":
            x = float(value)
            out[name] = None if x != x else x  # NaN
        else:
            out[name] = int(value) if kind == "int" else str(value)
    return out


def depth_mm(depth: np.ndarray) -> np.ndarray:
    """z-depth in m as ``16UC1`` millimetres, rounded; NaN, Inf, negative or beyond 65.5 m become 0
    (no depth), as the D455's own depth stream marks invalid pixels."""
    d = np.asarray(depth, dtype=np.float32) * np.float32(1000.0)
    d[~((d >= 0.0) & (d < 65535.0))] = 0.0  # NaN fails both comparisons
    return (d + np.float32(0.5)).astype("<u2")


def point_cloud(points: np.ndarray, t: float, frame_id: str = WORLD) -> PointCloud:
    """An (N,3) array as a PointCloud of float32 x, y, z (12 bytes a point)."""
    data = np.ascontiguousarray(np.asarray(points, dtype="<f4").reshape(-1, 3))
    fields = [
        PackedElementField(name=n, offset=4 * i, type=PackedElementFieldNumericType.Float32)
        for i, n in enumerate("xyz")
    ]
    return PointCloud(
        timestamp=_stamp(t), frame_id=frame_id, pose=Pose(position=Vector3(), orientation=Quaternion(w=1.0)),
        point_stride=12, fields=fields, data=data.tobytes(),
    )  # fmt: skip


class McapSink:
    """Record the mission events into ``path`` (an MCAP file, created; never overwritten), and serve
    them live on ``ws://127.0.0.1:live_port`` when ``live_port`` is given (0: a free port).

    ``flush_period`` (wall s): the longest a message waits before its chunk is on disk;
    ``path_period`` (mission s): how often the flown path is republished; ``jpeg_quality``: RGB frames;
    ``compression_level``: zstd's, for the chunks (1: a third of the default level's time on the D455's
    frames, for files about 12 % larger: benchmarks/recording.py).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        live_port: int | None = None,
        live_host: str = "127.0.0.1",
        flush_period: float = 1.0,
        path_period: float = 1.0,
        path_spacing: float = 0.05,
        jpeg_quality: int = 90,
        chunk_size: int = 1 << 20,
        compression_level: int = 1,
    ) -> None:
        self.path = Path(path)
        self.flush_period = float(flush_period)
        self.path_period = float(path_period)
        self.path_spacing = float(path_spacing)
        self.jpeg_quality = int(jpeg_quality)
        self.counts: dict[str, int] = dict.fromkeys(TOPICS, 0)
        self.context = Context()
        self.server: Any = None  # first: a taken port fails before any file exists
        if live_port is not None:
            from foxglove.websocket import Capability

            self.server = foxglove.start_server(
                name="flie-bt", host=live_host, port=int(live_port),
                capabilities=[Capability.Time], context=self.context,
            )  # fmt: skip
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = foxglove.open_mcap(
            self.path,
            context=self.context,
            writer_options=MCAPWriteOptions(chunk_size=chunk_size, compression_level=compression_level),
        )
        ctx = self.context
        self._tf = FrameTransformChannel("/tf", context=ctx)
        self._telemetry = Channel("/flie/telemetry", schema=TELEMETRY_SCHEMA, context=ctx)
        self._scene = Channel("/flie/scene", schema=SCENE_SCHEMA, context=ctx)
        self._standoff = Channel("/flie/standoff", schema=STANDOFF_SCHEMA, context=ctx)
        self._rgb = CompressedImageChannel("/flie/camera/rgb", context=ctx)
        self._depth = RawImageChannel("/flie/camera/depth", context=ctx)
        self._calibration = CameraCalibrationChannel("/flie/camera/calibration", context=ctx)
        self._cloud = PointCloudChannel("/flie/cloud", context=ctx)
        self._merged = PointCloudChannel("/flie/cloud/merged", context=ctx)
        self._path = SceneUpdateChannel("/flie/path", context=ctx)
        self._view_poses = SceneUpdateChannel("/flie/view_poses", context=ctx)
        self._targets = SceneUpdateChannel("/flie/targets", context=ctx)
        self._structures = SceneUpdateChannel("/flie/structures", context=ctx)
        self._tree = Channel("/flie/tree", schema=TREE_SCHEMA, context=ctx)
        self._log = LogChannel("/flie/log", context=ctx)
        self._desired = 1.0
        self._path_points: list[Point3] = []
        self._path_last: tuple[float, float, float] | None = None
        self._last_path_t = -math.inf
        self._poses: list[tuple[tuple[float, float, float], float]] = []
        self._targets_key: tuple[Any, ...] | None = None
        self._state: dict[str, tuple[Any, Any]] = {}
        self._last_flush = time.monotonic()
        self._closed = False

    @property
    def live_url(self) -> str | None:
        """``ws://127.0.0.1:PORT`` of the live server (None without one)."""
        return None if self.server is None else f"ws://127.0.0.1:{self.server.port}"

    def _log_on(self, channel: Any, topic: str, message: Any, t: float) -> None:
        channel.log(message, log_time=_ns(t))
        self.counts[topic] += 1

    # -- the subscriber ------------------------------------------------------------------------------
    def on_start(self, event: RunStart) -> None:
        self._desired = float(event.desired_standoff)
        self._writer.write_metadata(
            "flie-bt", {k: json.dumps(v) for k, v in event.info.items() if v is not None}
        )
        cubes = []
        for s in event.truth:
            for cx, cy, cz, sx, sy, sz, yaw in np.asarray(s.boxes, dtype=float).reshape(-1, 7):
                cubes.append(
                    CubePrimitive(
                        pose=_yaw_pose((cx, cy, cz), yaw), size=_vec((sx, sy, sz)),
                        color=Color(r=0.6, g=0.6, b=0.6, a=0.35),
                    )
                )  # fmt: skip
        if cubes:
            entity = SceneEntity(timestamp=_stamp(event.t), frame_id=WORLD, id="structures", cubes=cubes)
            self._log_state(self._structures, "/flie/structures", SceneUpdate(entities=[entity]), event.t)
        self._say(event.t, f"run started: {event.info.get('mission', '')} -> {event.run_dir}", "info", "run")

    def on_step(self, event: Step) -> None:
        t, row = event.t, event.row
        if self.server is not None:
            self.server.broadcast_time(_ns(t))
        if _finite(row.get("x")):
            p = (float(row["x"]), float(row["y"]), float(row["z"]))
            roll = float(row["roll"]) if _finite(row.get("roll")) else 0.0
            pitch = float(row["pitch"]) if _finite(row.get("pitch")) else 0.0
            tf = FrameTransform(
                timestamp=_stamp(t), parent_frame_id=WORLD, child_frame_id=BASE,
                translation=_vec(p), rotation=quaternion_rpy(roll, pitch, float(row["yaw"])),
            )  # fmt: skip
            self._log_on(self._tf, "/tf", tf, t)
            if self._path_last is None or math.dist(self._path_last, p) >= self.path_spacing:
                self._path_last = p
                self._path_points.append(_point(p))  # built once: republishing then costs no conversion
            if t - self._last_path_t >= self.path_period:
                self._publish_path(t)
                if self.server is not None:  # a client that connected late gets the scene too
                    for topic, (channel, message) in self._state.items():
                        self._log_on(channel, topic, message, t)
        self._log_on(self._telemetry, "/flie/telemetry", _json_row(row), t)
        if _finite(row.get("similarity")):
            scene = {
                "similarity": float(row["similarity"]),
                "threshold": float(row["threshold"]) if _finite(row.get("threshold")) else None,
                "revisit": bool(row.get("revisit")),
            }
            self._log_on(self._scene, "/flie/scene", scene, t)
        if _finite(row.get("dist_poi")):
            d = float(row["dist_poi"])
            standoff = {"distance": d, "desired": self._desired, "error": d - self._desired}
            self._log_on(self._standoff, "/flie/standoff", standoff, t)
        cmd = (row.get("cmd_x"), row.get("cmd_y"), row.get("cmd_z"), row.get("cmd_yaw"))
        has_cmd = all(_finite(v) for v in cmd)
        if event.view_pose and has_cmd:
            self._poses.append(((float(cmd[0]), float(cmd[1]), float(cmd[2])), float(cmd[3])))
            self._publish_view_poses(t)
        poi = None if event.poi is None else tuple(float(v) for v in event.poi)
        key = (poi, tuple(float(v) for v in cmd) if has_cmd else None)
        if key != self._targets_key:
            self._targets_key = key
            self._publish_targets(t, poi, cmd if has_cmd else None)
        now = time.monotonic()
        if now - self._last_flush >= self.flush_period:
            self._writer.flush()
            self._last_flush = now

    def on_frame(self, event: Frame) -> None:
        t, stamp = event.t, _stamp(event.t)
        if event.T_world_base is not None and event.T_world_optical is not None:
            t_base_cam = np.linalg.solve(np.asarray(event.T_world_base), np.asarray(event.T_world_optical))
            tf = FrameTransform(
                timestamp=stamp, parent_frame_id=BASE, child_frame_id=CAMERA,
                translation=_vec(t_base_cam[:3, 3]), rotation=quaternion_matrix(t_base_cam[:3, :3]),
            )  # fmt: skip
            self._log_on(self._tf, "/tf", tf, t)
        if event.rgb is not None:
            ok, jpeg = cv2.imencode(
                ".jpg", cv2.cvtColor(np.asarray(event.rgb, dtype=np.uint8), cv2.COLOR_RGB2BGR),
                [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality],
            )  # fmt: skip
            if ok:
                image = CompressedImage(timestamp=stamp, frame_id=CAMERA, data=jpeg.tobytes(), format="jpeg")
                self._log_on(self._rgb, "/flie/camera/rgb", image, t)
        if event.depth is not None:
            mm = depth_mm(event.depth)
            h, w = mm.shape
            raw = RawImage(
                timestamp=stamp, frame_id=CAMERA, width=w, height=h, encoding="16UC1", step=2 * w,
                data=mm.tobytes(),
            )  # fmt: skip
            self._log_on(self._depth, "/flie/camera/depth", raw, t)
            if event.K is not None:
                k = np.asarray(event.K, dtype=float)
                fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
                calibration = CameraCalibration(
                    timestamp=stamp, frame_id=CAMERA, width=w, height=h, distortion_model="plumb_bob",
                    D=[0.0] * 5, K=[float(v) for v in k.ravel()], R=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
                    P=[fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
                )  # fmt: skip
                self._log_on(self._calibration, "/flie/camera/calibration", calibration, t)
        cloud = np.asarray(event.cloud, dtype=float).reshape(-1, 3)
        self._log_on(self._cloud, "/flie/cloud", point_cloud(cloud[np.all(np.isfinite(cloud), axis=1)], t), t)

    def on_tree(self, event: TreeChange) -> None:
        status = {
            "root_status": event.root_status,
            "tip": event.tip,
            "text": event.text,
            "nodes": [
                {"depth": n.depth, "name": n.name, "type": n.type, "status": n.status, "feedback": n.feedback}
                for n in event.nodes
            ],
        }
        self._log_on(self._tree, "/flie/tree", status, event.t)
        tip = next((n for n in reversed(event.nodes) if n.name == event.tip), None)
        feedback = f": {tip.feedback}" if tip is not None and tip.feedback else ""
        self._say(event.t, f"tree {event.root_status}, active {event.tip or '-'}{feedback}", "info", "tree")

    def on_message(self, event: Message) -> None:
        self._say(event.t, event.text, event.level, event.source)

    def on_end(self, event: RunEnd) -> None:
        """Publish the merged cloud (cloud.ply) and the outcome, then close the file and the server."""
        from flie_bt.report.ply import read_ply

        ply = event.run_dir / "cloud.ply"
        if ply.is_file():
            vertices = read_ply(ply).vertices
            if len(vertices):
                self._log_on(self._merged, "/flie/cloud/merged", point_cloud(vertices, event.t), event.t)
        self._publish_path(event.t)
        level = "info" if event.outcome == "complete" else "warning"
        self._say(event.t, f"outcome: {event.outcome}", level, "run")
        self.close()

    def close(self) -> None:
        """Finish the MCAP file (its summary and index) and stop the live server; safe to call twice."""
        if self._closed:
            return
        self._closed = True
        self._writer.close()
        if self.server is not None:
            self.server.stop()

    # -- helpers -------------------------------------------------------------------------------------
    def _say(self, t: float, text: str, level: str, source: str) -> None:
        log = Log(timestamp=_stamp(t), level=_LEVELS.get(level, LogLevel.Info), message=text, name=source)
        self._log_on(self._log, "/flie/log", log, t)

    def _log_state(self, channel: Any, topic: str, message: Any, t: float) -> None:
        """A state message (the structures, view poses, targets): logged, and kept to repeat live."""
        self._state[topic] = (channel, message)
        self._log_on(channel, topic, message, t)

    def _publish_path(self, t: float) -> None:
        self._last_path_t = t
        if len(self._path_points) < 2:
            return
        line = LinePrimitive(
            type=LinePrimitiveLineType.LineStrip, thickness=0.03,
            points=self._path_points,
            color=Color(r=0.1, g=0.5, b=1.0, a=1.0),
        )  # fmt: skip
        entity = SceneEntity(timestamp=_stamp(t), frame_id=WORLD, id="path", lines=[line])
        self._log_on(self._path, "/flie/path", SceneUpdate(entities=[entity]), t)

    def _publish_view_poses(self, t: float) -> None:
        arrows = [
            ArrowPrimitive(
                pose=_yaw_pose(p, yaw), shaft_length=0.25, shaft_diameter=0.03, head_length=0.1,
                head_diameter=0.08, color=Color(r=1.0, g=0.6, b=0.0, a=1.0),
            )
            for p, yaw in self._poses
        ]  # fmt: skip
        entity = SceneEntity(timestamp=_stamp(t), frame_id=WORLD, id="view_poses", arrows=arrows)
        self._log_state(self._view_poses, "/flie/view_poses", SceneUpdate(entities=[entity]), t)

    def _publish_targets(self, t: float, poi: tuple[float, ...] | None, cmd: Sequence[Any] | None) -> None:
        stamp = _stamp(t)
        entities = []
        if poi is not None:
            sphere = SpherePrimitive(
                pose=Pose(position=_vec(poi), orientation=Quaternion(w=1.0)), size=_vec((0.12, 0.12, 0.12)),
                color=Color(r=1.0, g=0.1, b=0.1, a=1.0),
            )  # fmt: skip
            entities.append(SceneEntity(timestamp=stamp, frame_id=WORLD, id="poi", spheres=[sphere]))
        if cmd is not None:
            arrow = ArrowPrimitive(
                pose=_yaw_pose(cmd[:3], float(cmd[3])), shaft_length=0.35, shaft_diameter=0.04,
                head_length=0.12, head_diameter=0.1, color=Color(r=0.1, g=0.9, b=0.2, a=1.0),
            )  # fmt: skip
            entities.append(SceneEntity(timestamp=stamp, frame_id=WORLD, id="next_view_pose", arrows=[arrow]))
        deletions = [SceneEntityDeletion(timestamp=stamp, type=SceneEntityDeletionType.All)]
        self._log_state(
            self._targets, "/flie/targets", SceneUpdate(deletions=deletions, entities=entities), t
        )
