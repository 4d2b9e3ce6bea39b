"""ExploreE1/E2/E3: headings or backtracking poses, gains, the best view, the approach target."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from py_trees.common import Status

from flie_bt.behaviours import ExploreE1, ExploreE2, ExploreE3, RejectTarget
from flie_bt.planning.exploration import e1_edge_headings, e1_headings, e2_headings
from flie_bt.planning.inspection import ViewPose
from flie_bt.platform import Reference, ReferenceRefusedError
from flie_bt.testing import Harness, box, scripted_backend

BEHIND = box((-2.5, 0.0, 1.0), (1.0, 1.0, 2.0))  # face at x = -2.0, 2 m behind the start


def at_origin(*boxes, yaw=0.0, **kw):
    return scripted_backend(
        list(boxes), start=(0.0, 0.0, 1.0), start_yaw=yaw, flying=True, resolution=(96, 60), **kw
    )


def test_e2_turns_a_full_circle_and_targets_the_structure_behind():
    b = at_origin(BEHIND)
    e2 = ExploreE2()
    harness = Harness(e2, b)
    harness.tick_until(Status.SUCCESS, max_ticks=1000)
    gains = harness.get("explore/gains")
    headings = e2_headings(0.0, math.radians(86))
    np.testing.assert_allclose([y for y, _ in gains], headings)
    best = max(range(len(gains)), key=lambda i: gains[i][1])
    assert abs(abs(gains[best][0]) - math.pi) < 1e-6  # facing -x
    assert sum(g > 0 for _, g in gains) == 1
    target = harness.get("explore/target")
    np.testing.assert_allclose(target.position, [-1.0, 0.0, 1.0], atol=0.05)  # 1 m short of the face
    assert abs(abs(target.yaw) - math.pi) < 0.05
    assert harness.get("explore/phase") == "E2" and e2.feedback_message.startswith("E2: G = ")
    assert b.frames_rendered == len(headings)


LOW_BEHIND = box((-3.0, 0.0, 0.5), (1.0, 1.0, 1.0))  # 1 m high, face at x = -2.5


def test_e2_descends_to_a_part_that_would_be_below_the_view_once_approached():
    """Seen from 2 m at 2.5 m the face shows from 0.64 m to its 1.0 m top; at the 1 m standoff the view
    reaches down to 1.57 m only: the approach goes down to the top."""
    b = scripted_backend([LOW_BEHIND], start=(0.0, 0.0, 2.0), flying=True, resolution=(96, 60))
    harness = Harness(ExploreE2(), b)
    assert harness.tick_until(Status.SUCCESS, max_ticks=1000) == Status.SUCCESS
    np.testing.assert_allclose(harness.get("explore/target").position, [-1.5, 0.0, 1.0], atol=0.06)
    kept = Harness(ExploreE2(descend_to_part=False), b)
    assert kept.tick_until(Status.SUCCESS, max_ticks=1000) == Status.SUCCESS
    assert kept.get("explore/target").position[2] == pytest.approx(2.0, abs=0.05)


def test_while_a_structure_is_engaged_a_part_below_the_view_is_approached_at_its_level():
    """gen901: a cluster's loop at a level above its low member, abandoned there, left its tower's upper
    levels unflown. An engaged structure's loop goes on at its level."""
    b = scripted_backend([LOW_BEHIND], start=(0.0, 0.0, 2.0), flying=True, resolution=(96, 60))
    harness = Harness(ExploreE2(), b, blackboard={"engaged": True})
    assert harness.tick_until(Status.SUCCESS, max_ticks=1000) == Status.SUCCESS
    assert harness.get("explore/target").position[2] == pytest.approx(2.0, abs=0.05)


def test_e2_fails_when_nothing_is_in_range():
    harness = Harness(ExploreE2(), at_origin())
    harness.tick_until(Status.FAILURE, max_ticks=1000)
    assert harness.feedback == "E2: G = 0 in all 4 views"
    assert harness.get("explore/target") is None


def test_detection_range_bounds_what_counts():
    """BEHIND's face is 2 m away: found at the default range, not within 1.5 m."""
    found = Harness(ExploreE2(), at_origin(BEHIND))
    assert found.tick_until(Status.SUCCESS, max_ticks=1000) == Status.SUCCESS
    assert found.feedback.startswith("E2: G = ") and " at yaw 180°" in found.feedback
    harness = Harness(ExploreE2(detection_range=1.5), at_origin(BEHIND))
    assert harness.tick_until(Status.FAILURE, max_ticks=1000) == Status.FAILURE
    assert harness.feedback == "E2: G = 0 in all 4 views"
    assert harness.get("explore/target") is None


def test_e1_sweeps_the_forward_half_space_and_keeps_engaged_on_success():
    side = box((0.0, 2.0, 1.0), (2.0, 0.4, 2.0))  # a wall to the left (+y), 1.8 m away
    b = at_origin(side, BEHIND)
    harness = Harness(ExploreE1(), b, blackboard={"engaged": True})
    harness.tick_until(Status.SUCCESS, max_ticks=1000)
    gains = harness.get("explore/gains")
    np.testing.assert_allclose([y for y, _ in gains], e1_headings(0.0, math.radians(86)))
    assert all(abs(y) <= math.pi / 2 + 1e-9 for y, _ in gains)  # never looks behind
    target = harness.get("explore/target")
    assert target.position[1] == pytest.approx(0.8, abs=0.1) and target.yaw == pytest.approx(
        math.pi / 2, abs=0.3
    )
    assert harness.get("engaged") is True


def test_after_an_edge_stop_e1_sweeps_only_the_side_ahead_and_else_resumes_at_the_edge():
    """The loop travels left (v_y = n_z x v_x): a face's continuation beyond the edge is on the left;
    what is on the right is behind, where the loop came from."""
    edge = ViewPose(np.array([0.0, 0.0, 1.0]), 0.0)
    ahead = box((0.0, 2.0, 1.0), (2.0, 0.4, 2.0))  # left (+y), 1.8 m away
    harness = Harness(ExploreE1(), at_origin(ahead), blackboard={"engaged": True, "inspection/edge": edge})
    harness.tick_until(Status.SUCCESS, max_ticks=1000)
    gains = harness.get("explore/gains")
    np.testing.assert_allclose([y for y, _ in gains], e1_edge_headings(0.0, math.radians(86)))
    assert harness.get("explore/target").position[1] == pytest.approx(0.8, abs=0.1)
    behind = box((0.0, -2.0, 1.0), (2.0, 0.4, 2.0))  # right (-y): the way the loop came
    harness = Harness(ExploreE1(), at_origin(behind), blackboard={"engaged": True, "inspection/edge": edge})
    harness.tick_until(Status.SUCCESS, max_ticks=1000)
    assert harness.get("explore/target") is edge and harness.get("inspection/dead_end") is edge
    full = Harness(ExploreE1(edge_ahead_only=False), at_origin(behind), blackboard={"inspection/edge": edge})
    full.tick_until(Status.SUCCESS, max_ticks=1000)
    assert full.get("explore/target").position[1] == pytest.approx(-0.8, abs=0.1)


def test_e1_picks_the_largest_gain():
    near = box((2.0, 0.0, 1.0), (0.2, 1.0, 2.0))  # ahead, wide in view
    far = box((0.0, 2.8, 1.0), (0.3, 0.3, 2.0))  # left, a thin post
    harness = Harness(ExploreE1(), at_origin(near, far), blackboard={"engaged": True})
    harness.tick_until(Status.SUCCESS, max_ticks=1000)
    assert abs(harness.get("explore/target").yaw) < 0.3


def test_e1_failure_abandons_the_engaged_structure():
    harness = Harness(ExploreE1(), at_origin(BEHIND), blackboard={"engaged": True})
    harness.tick_until(Status.FAILURE, max_ticks=1000)
    assert harness.get("engaged") is False


def loop_poses():
    """A base loop on the -x side of a structure at +x, facing it (yaw 0)."""
    return [ViewPose(np.array([0.0, y, 1.0]), 0.0) for y in (-0.4, 0.0, 0.4)]


def test_e3_backtracks_looking_away_and_stops_at_the_first_gain():
    b = at_origin(BEHIND)
    harness = Harness(ExploreE3(), b, blackboard={"inspection/poses": loop_poses()})
    harness.tick_until(Status.SUCCESS, max_ticks=1000)
    gains = harness.get("explore/gains")
    assert len(gains) == 1 and gains[0][1] > 0  # the first backtracking view already sees it
    assert abs(abs(gains[0][0]) - math.pi) < 1e-9  # turned by pi
    np.testing.assert_allclose(b.references[0].position, [0.0, 0.4, 1.0])  # reversed order
    assert harness.get("inspection/poses") == []
    assert harness.get("explore/backtrack") == loop_poses()[:2]  # not got to: for the next E3
    np.testing.assert_allclose(harness.get("explore/target").position, [-1.0, 0.4, 1.0], atol=0.05)


@pytest.mark.parametrize("reanchor", [False, True])
def test_after_a_target_that_led_nowhere_the_next_e3_goes_on_from_the_next_pose(reanchor):
    """Held-out gen907 and gen934: E3 stopped at a leftover of the structure just inspected, the
    target led nowhere (the inspection it started was lost at once, and had replaced ξ_insp), and the
    next E3 had nothing of the loop left: the next structure, farther along it, was never seen. Now E3
    keeps what it did not get to in /flie/explore/backtrack; the next one backtracks ξ_insp (here the
    short loop of the inspection that was lost), then those."""
    e3 = ExploreE3(reanchor=reanchor)
    harness = Harness(e3, at_origin(BEHIND), blackboard={"inspection/poses": loop_poses()})
    harness.tick_until(Status.SUCCESS, max_ticks=3000)
    left = harness.get("explore/backtrack")
    assert [float(p.position[1]) for p in left] == [-0.4, 0.0]
    then = at_origin(BEHIND)
    pois = np.array([[-2.0, y, 1.0] for y in np.linspace(-0.5, 0.5, 5)])  # say it was inspected since
    lost = [ViewPose(np.array([0.5, 0.8, 1.0]), math.pi)]  # the loop of the inspection lost at once
    state = {"inspection/poses": lost, "explore/backtrack": left, "inspected/pois": pois}
    again = Harness(ExploreE3(backtrack_spacing=0.0), then, blackboard=state)
    assert again.tick_until(Status.FAILURE, max_ticks=3000) == Status.FAILURE
    assert again.feedback == "E3: G = 0 in all 3 views"  # the lost loop's pose, then the two left
    views = [r.position for r in then.references if r.position[0] < 0.4]  # the outward views
    np.testing.assert_allclose(views[-2:], [[-0.3, 0.0, 1.0], [-0.3, -0.4, 1.0]], atol=1e-9)  # 0.3 m out
    assert again.get("explore/backtrack") == [] and again.get("inspection/poses") == []


def test_e3_first_looks_back_at_a_part_left_open_and_keeps_the_loop_for_the_next_e3():
    """Held-out gen916: a 2.0 m T inside the base loop round it and a 1.2 m wall, its top left open; E3
    only looked outward, found nothing, and the mission ended with the T's top unseen."""
    ahead = box((2.5, 0.0, 1.0), (1.0, 1.0, 2.0))  # face at x = 2.0, where the loop faced
    part = np.array([[2.0, y, 1.0] for y in (0.3, 0.5)])
    state = {"inspection/poses": loop_poses(), "inspection/open_parts": part}
    harness = Harness(ExploreE3(), at_origin(ahead), blackboard=state)
    assert harness.tick_until(Status.SUCCESS, max_ticks=1000) == Status.SUCCESS
    assert len(harness.get("explore/gains")) == 1  # the view back at it, from the loop pose nearest it
    np.testing.assert_allclose(harness.get("explore/target").position, [1.0, 0.4, 1.0], atol=0.06)
    assert harness.get("explore/backtrack") == loop_poses() and harness.get("inspection/open_parts") is None


def test_after_the_next_structure_e3_goes_on_along_the_earlier_loop_spaced_out():
    """Held-out gen927: E3 found the second structure at the first pose of the first one's loop; once the
    second was inspected, its own E3 was the last, and a wall 2.4 m beyond the first one's far side was
    never seen. The first loop's leftover now follows ξ_insp, one pose a metre."""
    rest = [ViewPose(np.array([0.0, y, 1.0]), 0.0) for y in np.arange(-2.0, 2.01, 0.4)]  # 11 poses, facing +x
    loop = [ViewPose(np.array([0.0, 4.0, 1.0]), 0.0)]  # the second structure's base loop (one pose)
    hidden = box((-2.5, -3.6, 1.0), (0.6, 0.6, 2.0))  # seen only looking out from the leftover's far end
    state = {"inspection/poses": loop, "explore/backtrack": rest}
    harness = Harness(ExploreE3(), at_origin(hidden), blackboard=state)
    assert harness.tick_until(Status.SUCCESS, max_ticks=4000) == Status.SUCCESS
    scored = [float(p.position[1]) for p in harness.backend.references if p.position[0] < -0.2]
    np.testing.assert_allclose(scored, [4.0, 2.0, 0.8, -0.4, -1.6], atol=1e-9)  # ξ_insp, then every 1.2 m
    target = harness.get("explore/target").position
    assert np.linalg.norm(target[:2] - [-2.2, -3.3]) == pytest.approx(1.0, abs=0.15)  # d_safety short of it
    assert [round(float(p.position[1]), 1) for p in harness.get("explore/backtrack")] == [-2.0]  # the rest


def test_e3_backtracks_one_pose_a_metre_of_the_base_loop():
    """The base loop's poses are 0.3-0.4 m apart; outward views 86° wide overlap by 80% there, and an
    E3 took 130-200 s of a cluster's missions. One every backtrack_spacing, the last first."""
    ring = [ViewPose(np.array([0.0, y, 1.0]), 0.0) for y in np.arange(-2.0, 2.01, 0.4)]  # 11 poses, facing +x
    b = at_origin()
    harness = Harness(ExploreE3(), b, blackboard={"inspection/poses": ring})
    assert harness.tick_until(Status.FAILURE, max_ticks=4000) == Status.FAILURE
    scored = [float(p.position[1]) for p in b.references if p.position[0] < -0.2]
    np.testing.assert_allclose(scored, [2.0, 0.8, -0.4, -1.6], atol=1e-9)
    assert harness.feedback == "E3: G = 0 in all 4 views"


def test_e3_ignores_inspected_structures_and_fails_when_done():
    b = at_origin(BEHIND)
    pois = np.array([[-2.0, y, 1.0] for y in np.linspace(-0.5, 0.5, 5)])
    state = {"inspection/poses": loop_poses(), "inspected/pois": pois}
    harness = Harness(ExploreE3(backtrack_spacing=0.0), b, blackboard=state)
    assert harness.tick_until(Status.FAILURE, max_ticks=2000) == Status.FAILURE
    assert harness.feedback == "E3: G = 0 in all 3 views"
    assert len(harness.get("explore/gains")) == 3
    assert harness.get("inspection/poses") == []
    # the structure whose loop is backtracked is ignored too, even unfinished
    harness = Harness(
        ExploreE3(backtrack_spacing=0.0),
        at_origin(BEHIND),
        blackboard={"inspection/poses": loop_poses(), "inspection/pois": list(pois)},
    )
    assert harness.tick_until(Status.FAILURE, max_ticks=2000) == Status.FAILURE
    assert harness.feedback == "E3: G = 0 in all 3 views"


def test_e3_counts_a_neighbour_a_higher_loop_of_the_lost_inspection_took_in():
    """Held-out gen909: the loop round two blocks took in a wall at its second level and was lost at its
    third; E3 left the wall out with the blocks, and the mission ended with the wall's foot and top
    unseen. Outside the base loop, it counts, as a finished inspection leaves it out."""
    corners = ((0.0, -0.4), (0.0, 0.4), (1.0, 0.4), (1.0, -0.4))
    ring = [ViewPose(np.array([x, y, 1.0]), 0.0) for x, y in corners]
    wall = [np.array([-2.0, y, 1.0]) for y in np.linspace(-0.5, 0.5, 5)]  # BEHIND's face, outside the ring
    inside = [np.array([0.5, 0.0, 1.0])]
    for level, expected in ((1, Status.SUCCESS), (0, Status.FAILURE)):
        state = {"inspection/poses": ring, "inspection/pois": wall + inside, "inspection/level": level}
        harness = Harness(ExploreE3(), at_origin(BEHIND), blackboard=state)
        assert harness.tick_until(expected, max_ticks=3000) == expected, level


class Refusing:
    """A test double of the safety layer: the first ``count`` references (all with None) raise
    ReferenceRefusedError (no route keeps the clearance), the rest reach the backend."""

    def __init__(self, backend, count=None) -> None:
        self._backend, self.count, self.refused = backend, count, 0

    def refuses(self, reference) -> bool:
        return self.count is None or self.refused < self.count

    def set_reference(self, reference) -> None:
        if self.refuses(reference):
            self.refused += 1
            raise ReferenceRefusedError("safety: no route keeps 0.50 m from what was seen (test double)")
        self._backend.set_reference(reference)

    def __getattr__(self, name):
        return getattr(self._backend, name)


def test_e3_skips_a_view_the_safety_layer_refuses_and_backtracks_on():
    b = Refusing(at_origin(BEHIND), count=1)
    harness = Harness(ExploreE3(backtrack_spacing=0.0), b, blackboard={"inspection/poses": loop_poses()})
    assert harness.tick_until(Status.SUCCESS, max_ticks=1000) == Status.SUCCESS
    assert b.refused == 1 and len(harness.get("explore/gains")) == 1  # scored from the second view on
    assert harness.get("explore/target").position[0] == pytest.approx(-1.0, abs=0.05)  # d_safety short
    every = ExploreE3(backtrack_spacing=0.0)
    harness = Harness(every, Refusing(at_origin(BEHIND)), blackboard={"inspection/poses": loop_poses()})
    assert harness.tick_until(Status.FAILURE, max_ticks=1000) == Status.FAILURE
    # refused: the waypoint on the way along the flown path and the 3 views
    assert harness.feedback == "E3: G = 0 in all 0 views (4 refused by the safety layer)"


class RefusesBeyond(Refusing):
    """:class:`Refusing` every reference with x below ``x`` (too near something seen there)."""

    def __init__(self, backend, x: float) -> None:
        super().__init__(backend)
        self.x = x

    def refuses(self, reference) -> bool:
        return reference.position[0] < self.x


def test_an_outward_view_the_safety_layer_refuses_is_tried_at_its_stored_pose():
    """Held-out gen928: the one outward view near a low block was refused 0.50 m from it (the 0.3 m
    margin took it there), the views 1 m on either side did not face it, and the block was never found."""
    b = RefusesBeyond(at_origin(BEHIND), -0.2)
    harness = Harness(ExploreE3(), b, blackboard={"inspection/poses": loop_poses()})
    assert harness.tick_until(Status.SUCCESS, max_ticks=1000) == Status.SUCCESS
    assert b.refused == 1 and len(harness.get("explore/gains")) == 1
    np.testing.assert_allclose(b.references[-1].position, [0.0, 0.4, 1.0])  # the stored pose, facing out
    assert abs(abs(b.references[-1].yaw) - math.pi) < 1e-9


class BlockingOnce:
    """A test double of the safety layer: the way to the first reference sent is blocked on the next
    step (a re-route found no way on: the vehicle holds, ``safety_block`` set until the next reference)."""

    def __init__(self, backend) -> None:
        self._backend, self.sent, self._block = backend, 0, None

    def set_reference(self, reference) -> None:
        self.sent += 1
        self._block = None
        self._backend.set_reference(reference)

    def advance(self, duration) -> None:
        self._backend.advance(duration)
        if self.sent == 1 and self._block is None:
            self._block = (self._backend.time(), "the re-route to the view is blocked (test double)")

    def state(self):
        state = self._backend.state()
        if self._block is None:
            return state
        return dataclasses.replace(state, safety_block=self._block[1], safety_block_since=self._block[0])

    def __getattr__(self, name):
        return getattr(self._backend, name)


def test_a_view_whose_way_the_safety_layer_blocks_is_skipped_and_the_sweep_goes_on():
    b = BlockingOnce(at_origin(BEHIND))
    harness = Harness(ExploreE3(), b, blackboard={"inspection/poses": loop_poses()})
    assert harness.tick_until(Status.SUCCESS, max_ticks=1000) == Status.SUCCESS
    assert b.sent >= 2 and harness.get("explore/target") is not None


def test_an_error_while_planning_the_views_fails_the_policy_with_the_error():
    harness = Harness(ExploreE3(), at_origin(BEHIND), blackboard={"inspection/poses": ["not a pose"]})
    assert harness.tick_until(Status.FAILURE, max_ticks=10) == Status.FAILURE
    assert harness.feedback.startswith("error in initialise: AttributeError")


def test_e3_without_a_base_loop_fails_at_once():
    harness = Harness(ExploreE3(), at_origin(BEHIND))
    assert harness.tick() == Status.FAILURE and harness.feedback == "E3: no views to explore"


def test_views_that_cannot_be_reached_time_out():
    harness = Harness(ExploreE2(timeout=0.5), at_origin(BEHIND, max_yaw_rate=0.01))
    harness.tick_until(Status.FAILURE, max_ticks=100)
    assert "not reached" in harness.feedback


def test_e1_gives_up_a_structure_after_too_many_re_engagements():
    base = ViewPose(np.array([0.0, 0.0, 1.0]), 0.0)
    # re-engaged from the same spot each time: without fruitless_steps -1 the second would be rejected
    e1 = ExploreE1(max_reengagements=2, fruitless_steps=-1)
    wall = box((2.0, 0.0, 1.0), (0.2, 2.0, 2.0))
    harness = Harness(e1, at_origin(wall), blackboard={"engaged": True, "base_pose": base})
    assert [harness.run(), harness.run(), harness.run()] == [Status.SUCCESS, Status.SUCCESS, Status.FAILURE]
    assert "abandoning" in e1.feedback_message and harness.get("engaged") is False
    # a new structure (another base pose) starts the count again
    harness.set("engaged", True)
    harness.set("base_pose", ViewPose(np.ones(3), 0.0))
    harness.backend.set_reference(Reference(np.array([0.0, 0.0, 1.0]), 0.0))  # face the wall again
    harness.backend.advance(5.0)
    assert harness.run() == Status.SUCCESS


def test_e3_reanchor_corrects_the_standoff_of_drifted_poses():
    ahead = box((2.0, 0.0, 1.0), (1.0, 3.0, 2.0))  # face at x = 1.5
    # the stored loop says 1 m from the face, but the estimate has drifted: the poses are 0.6 m away
    drifted = [ViewPose(np.array([0.9, y, 1.0]), 0.0) for y in (-0.4, 0.0, 0.4)]
    b = at_origin(ahead)
    e3 = ExploreE3(reanchor=True, backtrack_spacing=0.0)
    harness = Harness(e3, b, blackboard={"inspection/poses": drifted})
    harness.tick_until(Status.FAILURE, max_ticks=3000)
    refs = b.references[len(e3.transits) :]  # after the route from the origin to the stored loop
    assert len(e3.transits) == 1
    np.testing.assert_allclose(b.references[0].position, [0.9, 0.0, 1.0])  # joins the loop's nearest pose
    assert len(refs) == 6  # anchor + outward view per pose
    np.testing.assert_allclose(refs[0].position, [0.9, 0.4, 1.0])  # anchor at the stored pose, facing
    assert refs[0].yaw == pytest.approx(0.0)
    np.testing.assert_allclose(refs[1].position, [0.2, 0.4, 1.0], atol=0.03)  # corrected, 0.3 m out, away
    assert abs(abs(refs[1].yaw) - math.pi) < 1e-9
    np.testing.assert_allclose(refs[2].position, [0.5, 0.0, 1.0], atol=0.03)  # the correction carries on
    assert len(harness.get("explore/gains")) == 3
    assert b.min_clearance > 0.55
    plain = at_origin(ahead)
    Harness(ExploreE3(backtrack_spacing=0.0), plain, blackboard={"inspection/poses": drifted}).tick_until(
        Status.FAILURE, max_ticks=3000
    )
    np.testing.assert_allclose(plain.references[1].position, [0.9, 0.4, 1.0])  # no correction


def specks(distance: float = 2.0) -> list:
    """Small cubes (8 cm) 0.4 m apart, ``distance`` ahead: a few isolated voxels each, like depth-noise
    outliers (ground pixels lifted above the ground mask)."""
    return [
        box((distance, y, 1.0 + 0.1 * k), (0.08, 0.08, 0.08))
        for k, y in enumerate((-0.8, -0.4, 0.0, 0.4, 0.8))
    ]


def test_isolated_points_are_not_a_structure():
    harness = Harness(ExploreE2(), at_origin(*specks()))
    harness.tick_until(Status.FAILURE, max_ticks=1000)
    assert harness.feedback == "E2: G = 0 in all 4 views"
    # every point counts with min_cluster 1: the specks are a "structure" (the behaviour before)
    harness = Harness(ExploreE2(min_cluster=1), at_origin(*specks()))
    harness.tick_until(Status.SUCCESS, max_ticks=1000)
    assert 0 < max(g for _, g in harness.get("explore/gains")) < 30


def test_e3_skips_a_view_of_outliers_and_stops_at_the_structure():
    outward_specks = [box((-2.0, 0.4 + 0.4 * k, 1.0), (0.08, 0.08, 0.08)) for k in range(-1, 2)]
    structure = box((-2.5, -1.6, 1.0), (1.0, 1.0, 2.0))  # behind the last loop pose (y = -0.4), off the first
    loop = loop_poses()
    harness = Harness(
        ExploreE3(), at_origin(structure, *outward_specks), blackboard={"inspection/poses": loop}
    )
    harness.tick_until(Status.SUCCESS, max_ticks=3000)
    gains = harness.get("explore/gains")
    assert [g > 0 for _, g in gains][-1] and not any(g > 0 for _, g in gains[:-1])
    assert harness.get("explore/target").position[1] < 0.0  # towards the structure, not the specks


def blocked_scene():
    """A low wall 1 m ahead (already inspected: its POIs are excluded) and a tall wall behind it at 1.8 m.

    The tall wall is what counts for G, but its approach pose (0.8 m ahead) is 0.2 m from the low wall:
    backed off until d_safety from everything seen, the target is the vehicle's own position.
    """
    low = box((1.05, 0.0, 0.55), (0.1, 2.0, 0.7))  # x 1.0-1.1, z 0.2-0.9
    tall = box((1.9, 0.0, 1.0), (0.2, 2.0, 2.0))  # face at x = 1.8
    pois = np.array([[1.0, y, 0.8] for y in np.linspace(-1.0, 1.0, 9)])
    return at_origin(low, tall), {"inspected/pois": pois}


def test_a_view_whose_approach_is_blocked_does_not_count():
    backend, blackboard = blocked_scene()
    harness = Harness(ExploreE2(), backend, blackboard=blackboard)
    harness.tick_until(Status.FAILURE, max_ticks=1000)
    assert harness.feedback == "E2: G = 0 in all 4 views (1 blocked)"
    assert harness.get("explore/target") is None
    assert max(g for _, g in harness.get("explore/gains")) > 50  # the tall wall was seen
    # without the check: a "target" where the vehicle already is (the tree would loop on it)
    backend, blackboard = blocked_scene()
    harness = Harness(ExploreE2(skip_blocked=False), backend, blackboard=blackboard)
    harness.tick_until(Status.SUCCESS, max_ticks=1000)
    np.testing.assert_allclose(harness.get("explore/target").position, [0.0, 0.0, 1.0], atol=0.06)


def test_a_blocked_view_gives_way_to_the_next_best():
    backend, blackboard = blocked_scene()
    side = box((0.0, -2.5, 1.0), (2.0, 0.4, 2.0))  # a wall 2.3 m to the right (-y): fewer points, reachable
    backend = at_origin(*backend.world.boxes, side)
    harness = Harness(ExploreE2(), backend, blackboard=blackboard)
    harness.tick_until(Status.SUCCESS, max_ticks=1000)
    target = harness.get("explore/target")
    assert target.position[1] == pytest.approx(-1.3, abs=0.1) and target.yaw == pytest.approx(
        -math.pi / 2, abs=0.3
    )


def test_e3_reaches_the_far_side_of_a_loop_cut_short_along_the_flown_path():
    """Issue 13: a loop cut short half-way round leaves its last pose on the far side of the structure.
    From the base, E3 flies back along the loop to it, never straight through the structure."""
    block = box((2.0, 0.0, 1.0), (1.0, 1.0, 2.0))  # faces at x 1.5 / 2.5, y -0.5 / 0.5
    loop = [ViewPose(np.array([0.5, y, 1.0]), 0.0) for y in (0.0, 0.37)]
    for a in np.linspace(math.pi, 0.0, 9):  # round the +y side, 1 m off the faces
        loop.append(ViewPose(np.array([2.0 + 1.5 * math.cos(a), 1.5 * math.sin(a), 1.0]), a + math.pi))
    pois = [np.array([x, y, 1.0]) for x in (1.5, 2.0, 2.5) for y in (-0.5, 0.0, 0.5)]
    b = scripted_backend([block], start=(0.5, 0.0, 1.0), flying=True, resolution=(96, 60))
    e3 = ExploreE3()
    harness = Harness(e3, b, blackboard={"inspection/poses": loop, "inspection/pois": pois})
    harness.tick_until(Status.FAILURE, max_ticks=6000)  # nothing else to find
    assert len(e3.transits) >= 2  # waypoints along the loop before its last pose
    first_view = b.references[len(e3.transits)]
    np.testing.assert_allclose(first_view.position, loop[-1].position + np.array([0.3, 0.0, 0.0]))
    assert b.min_clearance > 0.7  # the loop's own (0.79 at the corners); a straight line crosses the block


def test_a_view_whose_target_was_rejected_gives_way_to_the_next_best():
    """After a failed approach (RejectTarget), exploration from the same spot chooses another view."""
    ahead = box((2.0, 0.0, 1.0), (0.2, 1.0, 2.0))  # a narrow wall ahead (+x)
    side = box((0.0, 2.8, 1.0), (2.0, 0.3, 2.0))  # a wide wall to the left (+y): the best view
    first = Harness(ExploreE2(), at_origin(ahead, side))
    first.tick_until(Status.SUCCESS, max_ticks=1000)
    rejected = first.get("explore/target")
    assert rejected.yaw == pytest.approx(math.pi / 2, abs=0.3)
    again = Harness(ExploreE2(), at_origin(ahead, side), blackboard={"explore/rejected": [rejected]})
    again.tick_until(Status.SUCCESS, max_ticks=1000)
    target = again.get("explore/target")
    assert abs(target.yaw) < 0.3 and target.position[0] == pytest.approx(0.9, abs=0.1)  # the wall ahead
    assert again.feedback.startswith("E2: G = ")


def test_from_the_spot_where_a_target_led_nowhere_a_surface_the_other_way_still_counts():
    """Held-out gen919: an E1 target 0.8 m from three surfaces led nowhere (its first step refused);
    the vehicle was at it, every view's target was to stay and turn, and all were taken for that
    target again: E1, E2 and E3 failed and the mission ended at 167 s with 0.28 of it seen. What
    failed was looking that way from there; another surface from the same spot is another target."""
    ahead = box((1.0, 0.0, 1.0), (0.2, 1.0, 2.0))  # face x = 0.9: within d_safety already
    left = box((0.0, 1.0, 1.0), (1.0, 0.2, 2.0))  # face y = 0.9
    failed = ViewPose(np.array([0.0, 0.0, 1.0]), 0.0)  # here, facing ahead: led nowhere
    harness = Harness(ExploreE2(), at_origin(ahead, left), blackboard={"explore/rejected": [failed]})
    harness.tick_until(Status.SUCCESS, max_ticks=1000)
    target = harness.get("explore/target")
    assert target.yaw == pytest.approx(math.pi / 2, abs=0.3)  # the wall on the left
    assert np.linalg.norm(target.position - failed.position) < 0.1  # from the same spot
    both = [failed, ViewPose(failed.position, math.pi / 2)]
    harness = Harness(ExploreE2(), at_origin(ahead, left), blackboard={"explore/rejected": both})
    assert harness.tick_until(Status.FAILURE, max_ticks=1000) == Status.FAILURE


def test_reject_target_remembers_the_failed_target_and_gives_up_after_max_rejections():
    target = ViewPose(np.array([1.0, 0.0, 1.0]), 0.0)
    harness = Harness(RejectTarget(max_rejections=2), gather=False, blackboard={"explore/target": target})
    assert harness.tick() == Status.SUCCESS
    assert harness.get("explore/target") is None and harness.get("explore/rejected") == [target]
    assert harness.tick() == Status.FAILURE and harness.feedback == "no target to reject"
    harness.set("explore/target", target)
    assert harness.tick() == Status.SUCCESS and len(harness.get("explore/rejected")) == 2
    harness.set("explore/target", target)
    assert harness.tick() == Status.FAILURE and harness.feedback == "2 targets rejected already: giving up"


def test_e1_exclude_level_counts_the_far_side_of_a_thin_wall_seen_from_behind_the_loop_s_face():
    """Issue 13: the loop's POIs on a 0.15 m wall's near face lie within level_exclude_radius (0.25 m)
    of its far face too. Seen from the far side, those POIs' face is turned away (their views are on
    the other side), so the far face counts; from the near side the face just inspected does not."""
    wall = box((1.575, 0.0, 1.0), (0.15, 4.0, 2.0))  # near face x = 1.5, far face x = 1.65
    ys = np.linspace(-2.0, 2.0, 17)
    pois = [np.array([1.5, y, 1.0]) for y in ys]
    views = [np.array([0.5, y, 1.0]) for y in ys]  # seen from the near side, d_safety out
    loop = {"engaged": True, "inspection/level_pois": pois, "inspection/level_views": views}
    far_side = scripted_backend(
        [wall], start=(2.65, 0.0, 1.0), start_yaw=math.pi, flying=True, resolution=(96, 60)
    )
    harness = Harness(ExploreE1(exclude_level=True), far_side, blackboard=loop)
    harness.tick_until(Status.SUCCESS, max_ticks=1000)
    target = harness.get("explore/target")
    assert target.position[0] == pytest.approx(2.65, abs=0.1)  # d_safety off the far face
    near_side = scripted_backend(
        [wall], start=(0.5, 0.0, 1.0), start_yaw=0.0, flying=True, resolution=(96, 60)
    )
    harness = Harness(ExploreE1(exclude_level=True), near_side, blackboard=loop)
    harness.tick_until(Status.FAILURE, max_ticks=1000)  # only the face just inspected is in view
    assert all(g == 0 for _, g in harness.get("explore/gains"))


def test_a_target_after_which_nothing_was_inspected_is_rejected_by_the_next_exploration():
    wall = box((2.0, 0.0, 1.0), (0.2, 2.0, 2.0))
    harness = Harness(ExploreE2(), at_origin(wall))
    assert harness.run() == Status.SUCCESS
    target = harness.get("explore/target")
    assert harness.get("explore/last_choice")[0] is target
    # no view pose inspected since: explore, approach, explore would loop here
    assert harness.run() == Status.FAILURE and "blocked" in harness.feedback
    assert [r.position.tolist() for r in harness.get("explore/rejected")] == [target.position.tolist()]
    assert harness.get("explore/target") is None


def test_the_same_target_again_is_rejected_even_after_some_inspection():
    wall = box((2.0, 0.0, 1.0), (0.2, 2.0, 2.0))
    harness = Harness(ExploreE2(), at_origin(wall))
    assert harness.run() == Status.SUCCESS
    target = harness.get("explore/target")
    harness.set("inspection/steps", 4)  # the inspection got on, and was lost where it started
    assert harness.run() == Status.SUCCESS  # once again: a step refused there is moved clear this time
    assert harness.get("explore/last_choice")[2] == 1
    harness.set("inspection/steps", 8)
    assert harness.run() == Status.FAILURE and "blocked" in harness.feedback  # lost there each time
    assert [r.position.tolist() for r in harness.get("explore/rejected")] == [target.position.tolist()]
    # from elsewhere the target is another one: chosen
    recent = {"explore/last_choice": (target, 0, 1), "explore/recent_choices": [target, target]}
    harness = Harness(ExploreE2(), at_origin(wall), blackboard=recent)
    harness.backend.set_reference(Reference(np.array([0.0, 0.5, 1.0]), 0.0))
    harness.backend.advance(5.0)
    assert harness.run() == Status.SUCCESS and harness.get("explore/rejected", []) == []


def test_a_target_that_keeps_coming_up_between_other_choices_is_rejected():
    """A cycle through two spots (E3's leftover refused, E1 at an edge, E2 beside it, ...) repeats no
    target twice in a row; the recent choices still catch it."""
    wall = box((2.0, 0.0, 1.0), (0.2, 2.0, 2.0))
    harness = Harness(ExploreE2(), at_origin(wall))
    assert harness.run() == Status.SUCCESS
    target = harness.get("explore/target")
    elsewhere = ViewPose(np.array([-3.0, 4.0, 1.0]), 1.0)
    for steps, verdict in ((4, Status.SUCCESS), (8, Status.FAILURE)):
        harness.set("inspection/steps", steps)  # inspected a little each time, then lost there again
        harness.set("explore/recent_choices", [*harness.get("explore/recent_choices"), elsewhere])
        harness.set("explore/last_choice", (elsewhere, steps, 0))  # another spot was chosen in between
        assert harness.run() == verdict
    assert [r.position.tolist() for r in harness.get("explore/rejected")] == [target.position.tolist()]


def test_fruitless_steps_minus_one_never_rejects():
    wall = box((2.0, 0.0, 1.0), (0.2, 2.0, 2.0))
    harness = Harness(ExploreE2(fruitless_steps=-1), at_origin(wall))
    assert [harness.run(), harness.run()] == [Status.SUCCESS, Status.SUCCESS]
    assert harness.get("explore/rejected", []) == []
