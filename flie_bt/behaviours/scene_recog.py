"""SceneRecog: ORB scene recognition that tells Inspect when a loop around the structure has closed."""

from __future__ import annotations

from typing import Any

from py_trees.common import Status

from flie_bt.behaviours import keys
from flie_bt.behaviours.base import FlieBehaviour
from flie_bt.behaviours.parameters import Parameter
from flie_bt.perception.scene import SceneRecognizer


class SceneRecog(FlieBehaviour):
    """Score each new frame's RGB image against the loop's query image I_q; set ``visited_scene``.

    The first frame of a loop becomes I_q: at the start of an inspection (``/flie/scene/new_loop``, set
    by Inspect for a new structure) and on the frame after a revisit (the climbed pose starts the next
    loop). Each later frame is scored (γ_similarity = n_matches / n_descriptors of the candidate) against
    the dynamic threshold (mean of the loop's first ``horizon`` scores); the recogniser's departure guard
    keeps the frames right after I_q from firing.

    Place it just before Inspect in a non-memory sequence, so it processes a frame before Inspect plans on
    it: ``Sequence(memory=False)[SceneRecog, Inspect]``.

    Reads: ``/flie/frame/seq``, ``/flie/rgb``, ``/flie/scene/new_loop``.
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
    )
    READS = (keys.FRAME_SEQ, keys.RGB)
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
        if self._new_loop or not self.recognizer.has_query:
            self.recognizer.set_query(rgb)
            self._new_loop = False
            self.write(keys.VISITED_SCENE, False)
            self.write(keys.SCENE, None)
            self.feedback_message = f"frame {seq}: new query image I_q"
            return Status.SUCCESS
        result = self.recognizer.update(rgb)
        self.write(keys.SCENE, result)
        self.write(keys.VISITED_SCENE, bool(result.revisit))
        if result.revisit:
            self._new_loop = True
        verdict = "REVISIT" if result.revisit else ("departed" if result.departed else "near start")
        self.feedback_message = (
            f"frame {seq}: similarity {result.similarity:.3f} vs threshold {result.threshold:.3f} "
            f"({result.n_matches}/{result.n_descriptors}) {verdict}"
        )
        return Status.SUCCESS
