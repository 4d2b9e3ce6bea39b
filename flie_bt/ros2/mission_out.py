"""Mission out on ROS 2 (``ros2: {publish: true}``): what RViz2 or Foxglove shows of a running mission.

It is a run *recorder* in the CLI's sense (``start`` / ``on_tick`` / ``finish``), so it reads the same
tick-by-tick mission events as the run recorder and attaches the same way; it reads the blackboard with
its own READ-only client. Topics, under ``namespace`` (default ``/flie``), frame ``world_frame``:

==================  ==============================  ========================================================
``tree``            std_msgs/String (latched)       the ASCII tree with statuses, on change
``cloud/frame``     sensor_msgs/PointCloud2         P_c, the latest frame filtered, on every new frame
``cloud/merged``    sensor_msgs/PointCloud2 (l.)    every P_c so far on a 5 cm voxel grid, on a new frame
``path/flown``      nav_msgs/Path (latched)         the vehicle's positions, one every 0.1 m
``path/views``      nav_msgs/Path (latched)         the references sent while inspecting (view poses)
``markers``         visualization_msgs/MarkerArray  POI (sphere, id 0) and next view pose (arrow, id 1)
``scene/gamma``     std_msgs/Float64                γ, scene-recognition similarity, on each scored frame
``scene/threshold`` std_msgs/Float64                the adaptive threshold, with γ
``outcome``         std_msgs/String (latched)       the mission outcome, at the end
==================  ==============================  ========================================================
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Access
from std_msgs.msg import Float64, String
from visualization_msgs.msg import Marker, MarkerArray

from flie_bt import keys
from flie_bt.ros2 import convert
from flie_bt.ros2.node import LATCHED, RELIABLE
from flie_bt.ros2.params import Ros2Params

READ_KEYS = (keys.REFERENCE, keys.POI, keys.SCENE, keys.SCENE_SEQ, keys.FRAME_SEQ, keys.CLOUD)
PATH_STEP = 0.1  # m between two flown-path poses
VOXEL = 0.05  # m, merged-cloud grid


def _tree_text(root: py_trees.behaviour.Behaviour) -> str:
    return py_trees.display.ascii_tree(root, show_status=True)


class MissionPublisher:
    """Publishes a running mission on ROS 2 (see the module doc for the topics)."""

    def __init__(self, node: Any, params: Ros2Params, remappings: Mapping[str, str] | None = None) -> None:
        from geometry_msgs.msg import PoseStamped  # noqa: F401  (the Path's element type is loaded)
        from nav_msgs.msg import Path
        from sensor_msgs.msg import PointCloud2

        self.params = params
        self.remappings = {keys.absolute(k): v for k, v in (remappings or {}).items()}
        t = params.topic
        self.pub = {
            "tree": node.create_publisher(String, t("tree"), LATCHED),
            "frame": node.create_publisher(PointCloud2, t("cloud/frame"), RELIABLE),
            "merged": node.create_publisher(PointCloud2, t("cloud/merged"), LATCHED),
            "flown": node.create_publisher(Path, t("path/flown"), LATCHED),
            "views": node.create_publisher(Path, t("path/views"), LATCHED),
            "markers": node.create_publisher(MarkerArray, t("markers"), RELIABLE),
            "gamma": node.create_publisher(Float64, t("scene/gamma"), RELIABLE),
            "threshold": node.create_publisher(Float64, t("scene/threshold"), RELIABLE),
            "outcome": node.create_publisher(String, t("outcome"), LATCHED),
        }
        self._client: py_trees.blackboard.Client | None = None

    # -- RunObserver hook ----------------------------------------------------------------------------
    def start(self, mission: Any, backend: Any, tree: py_trees.trees.BehaviourTree) -> None:
        """Register the READ keys and reset the accumulated path, views and cloud."""
        client = py_trees.blackboard.Client(name="Ros2MissionOut")
        for key in READ_KEYS:
            remap = self.remappings.get(key.name)
            kwargs = {"remap_to": keys.absolute(remap)} if remap is not None else {}
            client.register_key(key=key.name, access=Access.READ, **kwargs)
        self._client = client
        self._tree = ""
        self._flown: list[tuple[np.ndarray, float]] = []
        self._views: list[tuple[np.ndarray, float]] = []
        self._voxels: set[tuple[int, int, int]] = set()
        self._frame_seq = self._read(keys.FRAME_SEQ, 0)
        self._scene_seq = self._read(keys.SCENE_SEQ, None)
        self._last_ref = self._read(keys.REFERENCE, None)

    def on_tick(self, tree: py_trees.trees.BehaviourTree, backend: Any) -> None:
        """Publish what changed in this tick."""
        now, frame = backend.time(), self.params.world_frame
        text = _tree_text(tree.root)
        if text != self._tree:
            self._tree = text
            self.pub["tree"].publish(String(data=text))
        state = backend.state()
        pos = np.asarray(state.position, dtype=float)
        if not self._flown or np.linalg.norm(pos - self._flown[-1][0]) >= PATH_STEP:
            self._flown.append((pos.copy(), float(state.yaw)))
            self.pub["flown"].publish(convert.path(self._flown, now, frame))
        ref = self._read(keys.REFERENCE, None)
        tip = tree.tip()
        if (
            ref is not None
            and ref is not self._last_ref
            and tip is not None
            and type(tip).__name__ == "Inspect"
        ):
            self._views.append((np.asarray(ref.position, dtype=float), float(ref.yaw)))
            self.pub["views"].publish(convert.path(self._views, now, frame))
        self._last_ref = ref
        self._markers(now, ref)
        seq = self._read(keys.FRAME_SEQ, 0)
        if seq != self._frame_seq:
            self._frame_seq = seq
            cloud = self._read(keys.CLOUD, None)
            if cloud is not None and len(cloud):
                pts = np.asarray(cloud, dtype=float).reshape(-1, 3)
                self.pub["frame"].publish(convert.cloud2(pts, now, frame))
                self._voxels.update(map(tuple, np.floor(pts / VOXEL).astype(int)))
                merged = (np.array(sorted(self._voxels), dtype=float) + 0.5) * VOXEL
                self.pub["merged"].publish(convert.cloud2(merged, now, frame))
        scene, scene_seq = self._read(keys.SCENE, None), self._read(keys.SCENE_SEQ, None)
        if scene is not None and scene_seq != self._scene_seq:
            self.pub["gamma"].publish(Float64(data=float(scene.similarity)))
            self.pub["threshold"].publish(Float64(data=float(scene.threshold)))
        self._scene_seq = scene_seq

    def _markers(self, now: float, ref: Any) -> None:
        frame, ns = self.params.world_frame, "flie"
        out = MarkerArray()
        poi = self._read(keys.POI, None)
        if poi is not None:
            out.markers.append(
                convert.marker(Marker.SPHERE, 0, ns, poi, 0.0, now, frame, 0.15, (1.0, 0.3, 0.1, 1.0))
            )
        if ref is not None:
            out.markers.append(
                convert.marker(
                    Marker.ARROW, 1, ns, ref.position, ref.yaw, now, frame, 0.1, (0.1, 0.6, 1.0, 1.0)
                )
            )
        if out.markers:
            self.pub["markers"].publish(out)

    def finish(self, outcome: str, interrupted: bool, messages: Sequence[str] = (), **info: Any) -> None:
        """Publish the outcome (latched)."""
        text = outcome + (" (interrupted)" if interrupted else "") + "".join(f"\n{m}" for m in messages)
        self.pub["outcome"].publish(String(data=text))

    def _read(self, key: keys.Key, default: Any) -> Any:
        assert self._client is not None
        try:
            return self._client.get(key.name)
        except KeyError:
            return default
