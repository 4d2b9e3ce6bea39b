"""SceneRecog: ORB scene recognition that tells Inspect when a loop around the structure has closed."""

from __future__ import annotations

import dataclasses
from typing import Any

from py_trees.common import Status

from flie_bt import keys
from flie_bt.behaviours.base import FlieBehaviour
from flie_bt.behaviours.parameters import Parameter
from flie_bt.perception.scene import SceneRecognizer
from flie_bt.planning.loop import LoopProgress, advance, closed_by_geometry, gone_round, start_loop
from flie_bt.platform import SensorFrame


class SceneRecog(FlieBehaviour):
    """Score each new frame's RGB image against the loop's query image I_q; set ``visited_scene``.

    The first frame of a loop becomes I_q: at the start of an inspection (``/flie/scene/new_loop``, set
    by Inspect for a new structure) and on the frame after a revisit (the climbed pose starts the next
    loop). Each later frame is scored (γ_similarity = n_matches / n_descriptors of the candidate) against
    the dynamic threshold (mean of the loop's first ``horizon`` scores); the recogniser's departure guard
    keeps the frames right after I_q from firing.

    A revisit needs the geometry of a loop as well as ORB (issue 13: on plain blocks ORB's score is noise
    and fired half-way round). SceneRecog follows the capture poses since I_q (``planning.loop``: the
    heading turned through, the horizontal distance to I_q's position):

    - an ORB revisit counts only once the vehicle has gone round: the heading turned through
      ``revisit_turn_deg`` (300°) and the capture position within ``revisit_radius`` (1.5 m) of I_q's;
      before that it is refused (the feedback says so, the result is not a revisit). Without capture
      poses nothing can be judged and no revisit counts;
    - without ORB the loop closes on geometry: the heading turned through ``fallback_turn_deg`` (345°:
      on the loop's first face the heading is I_q's again, so a full 360° may only be reached after the
      start) and the vehicle back within ``fallback_radius`` (0.5 m) of I_q's position, or just past it.
      So featureless frames (a dark or blurred camera, a blank wall) and untextured structures, whose
      scores never reach the threshold, still complete full loops. ``fallback_turn_deg`` 0 switches
      this off;
    - a loop that has turned through ``max_turn_deg`` (720°: twice round) without coming back to I_q
      is complete all the same: after E1 crossed a breach to a wall's far section, the loop circles that
      section alone and would never reach I_q again (a livelock until the time limit).

    Which frames are scored (``score_frames``): ``all`` scores every frame, as the paper does; ``gated``
    (the default) scores only the frames whose score can still change a decision: from I_q until the
    threshold has settled and the departure guard is open, then none until the vehicle has gone round
    (the ORB gate above), then each. In between, an ORB revisit could only be refused (its one effect was
    to close the guard again, which the gate makes moot), so those frames are judged on geometry alone and
    their RGB is never read: a simulated camera then never renders it (issue 15: rendering was half a
    simulated mission's wall time). The same holds once the query image is featureless: no candidate can
    be scored against it. A frame that closes the loop on geometry is scored all the same (telemetry's
    row has its score, as with ``all``). On the shipped missions both give the same revisits
    (docs/scene-recognition.md).

    Place it just before Inspect in a non-memory sequence, so it processes a frame before Inspect plans on
    it: ``Sequence(memory=False)[SceneRecog, Inspect]``.

    Reads: ``/flie/frame/seq``, ``/flie/frame/raw`` (its RGB), ``/flie/frame/pose`` (heading rule),
    ``/flie/scene/new_loop``.
    Writes: ``/flie/visited_scene``, ``/flie/scene/result``, ``/flie/scene/seq``, ``/flie/scene/new_loop``.

    Status: SUCCESS every tick (also with no new frame, or a frame without RGB: visited_scene False; an
    unscored frame writes ``/flie/scene/result`` None);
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
            "revisit_turn_deg",
            float,
            300.0,
            "deg",
            0.0,
            3600.0,
            doc="An ORB revisit counts only once the heading has turned this far since I_q (gone round).",
        ),
        Parameter(
            "revisit_radius",
            float,
            1.5,
            "m",
            0.0,
            100.0,
            doc="... and the capture position is this close (horizontal) to I_q's; 0 = heading alone.",
        ),
        Parameter(
            "fallback_turn_deg",
            float,
            345.0,
            "deg",
            0.0,
            3600.0,
            doc="Without ORB, the loop closes once the heading turned this far since I_q; 0 = off.",
        ),
        Parameter(
            "fallback_radius",
            float,
            0.5,
            "m",
            0.0,
            100.0,
            doc="... and the capture position is this close (horizontal) to I_q's, or just past it "
            "(the previous frame within revisit_radius); 0 = heading alone.",
        ),
        Parameter(
            "max_turn_deg",
            float,
            720.0,
            "deg",
            0.0,
            36000.0,
            doc="The loop is complete once the heading turned this far since I_q without coming back to "
            "it (a broken structure's far section, circled on its own after E1 crossed to it); 0 = off.",
        ),
        Parameter(
            "score_frames",
            str,
            "gated",
            choices=("gated", "all"),
            doc="gated: score only frames that can change a decision (the RGB of the others is never "
            "read, nor rendered in simulation); all: every frame, as the paper.",
        ),
    )
    READS = (keys.FRAME_SEQ, keys.FRAME, keys.CAPTURE_POSE)
    WRITES = (keys.VISITED_SCENE, keys.SCENE, keys.SCENE_SEQ, keys.SCENE_NEW_LOOP)
    NEEDS_BACKEND = False

    def __init__(
        self, name: str | None = None, remappings: dict[str, str] | None = None, **parameters: object
    ):
        super().__init__(name=name, remappings=remappings, **parameters)
        self._make()

    def setup(self, **kwargs: Any) -> None:
        """Start afresh: a new recogniser, no loop in progress."""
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
        self._query: SensorFrame | None = None  # the frame of an I_q not yet handed to the recogniser
        self.progress: LoopProgress | None = None  # round the structure since I_q (None: no pose)

    def update(self) -> Status:
        """Process the latest frame once."""
        seq = int(self.read(keys.FRAME_SEQ, 0))
        if self.read(keys.SCENE_NEW_LOOP, False):
            self._new_loop = True
            self.write(keys.SCENE_NEW_LOOP, False)
        if seq <= self._seen:
            self.feedback_message = "no new frame"
            return Status.SUCCESS
        self._seen = seq
        self.write(keys.SCENE_SEQ, seq)
        frame = self.read(keys.FRAME, None)
        if frame is None or not frame.has_rgb:
            self.write(keys.VISITED_SCENE, False)
            self.feedback_message = f"frame {seq} has no RGB image"
            return Status.SUCCESS
        capture = self.read(keys.CAPTURE_POSE, None)
        if self._new_loop or not (self.recognizer.has_query or self._query is not None):
            self._query = frame  # I_q: its features are taken when the first candidate comes
            self._new_loop = False
            self.progress = None if capture is None else start_loop(capture.position, capture.yaw)
            self.write(keys.VISITED_SCENE, False)
            self.write(keys.SCENE, None)
            self.feedback_message = f"frame {seq}: new query image I_q"
            return Status.SUCCESS
        if self._query is not None:  # (an I_q replaced before any candidate is never rendered)
            self.recognizer.set_query(self._query.rgb)
            self._query = None
        if capture is None:
            self.progress = None  # the way round is unknown from here on: nothing can be judged
        elif self.progress is not None:
            self.progress = advance(self.progress, capture.position, capture.yaw)
        result = self.recognizer.update(frame.rgb) if self._worth_scoring() else None
        revisit, verdict = self._judge(result)
        if revisit and result is None:  # closed on geometry: scored all the same, for telemetry's row
            result = self.recognizer.update(frame.rgb)
        if result is not None and revisit != bool(result.revisit):  # what counted (telemetry's column)
            result = dataclasses.replace(result, revisit=revisit)
        self.write(keys.SCENE, result)
        self.write(keys.VISITED_SCENE, revisit)
        if revisit:
            self._new_loop = True
        if result is None:
            self.feedback_message = f"frame {seq}: not scored, {verdict}"
        else:
            self.feedback_message = (
                f"frame {seq}: similarity {result.similarity:.3f} vs threshold {result.threshold:.3f} "
                f"({result.n_matches}/{result.n_descriptors}) {verdict}"
            )
        return Status.SUCCESS

    def _worth_scoring(self) -> bool:
        """Whether this frame's score can change a decision (``score_frames: gated``; always with all)."""
        p, rec = self.params, self.recognizer
        if p.score_frames == "all":
            return True
        if rec.n_query_descriptors < rec.min_descriptors:
            return False  # a featureless I_q: every candidate is featureless, nothing is recorded
        if not rec.departed or len(rec.scores) < rec.horizon:
            return True  # the threshold or the departure guard still moves
        progress = self.progress
        return progress is not None and gone_round(progress, p.revisit_turn_deg, p.revisit_radius)

    def _judge(self, result: Any) -> tuple[bool, str]:
        """(revisit, verdict): ORB gated by having gone round, else the loop closed on geometry (alone
        for a frame that was not scored: ``result`` None)."""
        p = self.params
        progress = self.progress
        orb = result is not None and bool(result.revisit)
        if progress is None:
            return False, "no capture pose: no revisit" if orb else "no capture pose"
        where = f"turned {progress.turned_deg:.0f}°, {progress.distance:.2f} m from I_q"
        if orb:
            if gone_round(progress, p.revisit_turn_deg, p.revisit_radius):
                return True, f"REVISIT ({where})"
            return False, f"ORB revisit refused: {where}"
        if closed_by_geometry(progress, p.fallback_turn_deg, p.fallback_radius, p.revisit_radius):
            return True, f"REVISIT (loop closed on geometry: {where})"
        if p.max_turn_deg and progress.turned_deg >= p.max_turn_deg - 1e-6:
            return True, f"REVISIT (turned {progress.turned_deg:.0f}° without coming back to I_q: {where})"
        if result is None:
            return False, where
        state = "featureless" if result.featureless else ("departed" if result.departed else "near start")
        return False, f"{state}, {where}"
