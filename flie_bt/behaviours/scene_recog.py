"""SceneRecog: ORB scene recognition that tells Inspect when a loop around the structure has closed."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from py_trees.common import Status

from flie_bt.behaviours import keys
from flie_bt.behaviours.base import FlieBehaviour, wrap
from flie_bt.behaviours.parameters import Parameter
from flie_bt.perception.scene import SceneRecognizer


class SceneRecog(FlieBehaviour):
    """Score each new frame's RGB image against the loop's query image I_q; set ``visited_scene``.

    The first frame of a loop becomes I_q: at the start of an inspection (``/flie/scene/new_loop``, set
    by Inspect for a new structure) and on the frame after a revisit (the climbed pose starts the next
    loop). Each later frame is scored (γ_similarity = n_matches / n_descriptors of the candidate) against
    the dynamic threshold (mean of the loop's first ``horizon`` scores); the recogniser's departure guard
    keeps the frames right after I_q from firing.

    Featureless frames (a dark or blurred camera, a blank wall: the recogniser marks the result
    ``featureless``) carry no evidence, so ORB alone would never fire and the inspection would never
    climb. The fallback is a heading-turned-through rule: SceneRecog sums the change of the capture
    heading from frame to frame since I_q, and a featureless frame is a revisit once the heading has
    turned through ``fallback_turn_deg`` (345°: one loop around a convex structure, less a margin: on
    the loop's first face the heading is I_q's again, so a full 360° may only be reached after the vehicle
    has passed the start; measured in the fault campaign) and the capture
    position is back within ``fallback_radius`` (horizontal) of I_q's; ``fallback_radius`` 0 drops the
    position test. ``fallback_turn_deg`` 0 switches the rule off. Frames with features are judged by ORB
    alone.

    Place it just before Inspect in a non-memory sequence, so it processes a frame before Inspect plans on
    it: ``Sequence(memory=False)[SceneRecog, Inspect]``.

    Reads: ``/flie/frame/seq``, ``/flie/rgb``, ``/flie/frame/pose`` (heading rule), ``/flie/scene/new_loop``.
    Writes: ``/flie/visited_scene``, ``/flie/scene/result``, ``/flie/scene/seq``, ``/flie/scene/new_loop``.

    Status: SUCCESS every tick (also with no new frame, or a frame without RGB: visited_scene False);
    FAILURE only on an error.
    """

    PARAMETERS = (
        Parameter("n_features", int, 1000, "", 1, 100000, doc="ORB keypoints per image."),
        Parameter("horizon", int, 6, "frames", 1, 1000, doc="N: scores averaged into the threshold."),
        Parameter("initial_threshold", float, 0.6, "", 0.0, 1.0, doc="γ̄_threshold until N scores exist."),
        Parameter(
            "min_departure_frames",
            int,
            None,
            "frames",
            1,
            1000,
            doc="Scored frames after I_q before a revisit may fire (null: horizon).",
        ),
        Parameter(
            "departure_ratio",
            float,
            0.75,
            "",
            0.01,
            1.0,
            doc="Left the start view once a score < ratio x threshold.",
        ),
        Parameter(
            "fallback_turn_deg",
            float,
            345.0,
            "deg",
            0.0,
            3600.0,
            doc="A featureless frame is a revisit once the heading turned this far since I_q; 0 = off.",
        ),
        Parameter(
            "fallback_radius",
            float,
            0.5,
            "m",
            0.0,
            100.0,
            doc="... and the capture position is this close (horizontal) to I_q's; 0 = heading alone.",
        ),
    )
    READS = (keys.FRAME_SEQ, keys.RGB, keys.CAPTURE_POSE)
    WRITES = (keys.VISITED_SCENE, keys.SCENE, keys.SCENE_SEQ, keys.SCENE_NEW_LOOP)
    NEEDS_BACKEND = False

    def setup(self, **kwargs: Any) -> None:
        """Create this behaviour's recogniser (state lives across ticks, not per initialise)."""
        super().setup(**kwargs)
        self._make()

    def _make(self) -> None:
        p = self.params
        self.recognizer = SceneRecognizer(
            n_features=p.n_features,
            horizon=p.horizon,
            initial_threshold=p.initial_threshold,
            min_departure_frames=p.min_departure_frames,
            departure_ratio=p.departure_ratio,
        )
        self._seen = 0
        self._new_loop = True
        self._turned = 0.0  # heading turned through since I_q (rad, signed)
        self._last_yaw: float | None = None
        self._start_xy: np.ndarray | None = None  # I_q's capture position (horizontal)

    def update(self) -> Status:
        """Process the latest frame once."""
        if not hasattr(self, "recognizer"):
            self._make()
        seq = int(self.read(keys.FRAME_SEQ, 0))
        if self.read(keys.SCENE_NEW_LOOP, False):
            self._new_loop = True
            self.write(keys.SCENE_NEW_LOOP, False)
        if seq <= self._seen:
            self.feedback_message = "no new frame"
            return Status.SUCCESS
        self._seen = seq
        self.write(keys.SCENE_SEQ, seq)
        rgb = self.read(keys.RGB, None)
        if rgb is None:
            self.write(keys.VISITED_SCENE, False)
            self.feedback_message = f"frame {seq} has no RGB image"
            return Status.SUCCESS
        capture = self.read(keys.CAPTURE_POSE, None)
        if self._new_loop or not self.recognizer.has_query:
            self.recognizer.set_query(rgb)
            self._new_loop = False
            self._turned = 0.0
            self._last_yaw = None if capture is None else float(capture.yaw)
            self._start_xy = None if capture is None else np.asarray(capture.position, dtype=float)[:2]
            self.write(keys.VISITED_SCENE, False)
            self.write(keys.SCENE, None)
            self.feedback_message = f"frame {seq}: new query image I_q"
            return Status.SUCCESS
        if capture is not None:
            yaw = float(capture.yaw)
            if self._last_yaw is not None:
                self._turned += wrap(yaw - self._last_yaw)
            self._last_yaw = yaw
        result = self.recognizer.update(rgb)
        revisit = bool(result.revisit)
        verdict = "REVISIT" if revisit else ("departed" if result.departed else "near start")
        if result.featureless:
            revisit = self._turned_through(capture)
            if revisit:  # the result says so too (telemetry's revisit column)
                result = dataclasses.replace(result, revisit=True)
            verdict = f"featureless, turned {math.degrees(abs(self._turned)):.0f}°" + (
                ": REVISIT (heading rule)" if revisit else ""
            )
        self.write(keys.SCENE, result)
        self.write(keys.VISITED_SCENE, revisit)
        if revisit:
            self._new_loop = True
        self.feedback_message = (
            f"frame {seq}: similarity {result.similarity:.3f} vs threshold {result.threshold:.3f} "
            f"({result.n_matches}/{result.n_descriptors}) {verdict}"
        )
        return Status.SUCCESS

    def _turned_through(self, capture: Any) -> bool:
        """The heading-turned-through rule for a featureless frame (see the class docstring)."""
        p = self.params
        if p.fallback_turn_deg <= 0 or capture is None:
            return False
        if abs(self._turned) < math.radians(p.fallback_turn_deg) - 1e-6:
            return False
        if p.fallback_radius <= 0 or self._start_xy is None:
            return True
        here = np.asarray(capture.position, dtype=float)[:2]
        return float(np.linalg.norm(here - self._start_xy)) <= p.fallback_radius
