"""Inspect: one view-planning step per reached pose, climbing on revisits, ending at the top."""

from __future__ import annotations

import itertools
import math

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from flie_bt.behaviours import Inspect as _Inspect
from flie_bt.behaviours import SceneRecog
from flie_bt.planning.inspection import InspectionParams, ViewPose, next_view_pose
from flie_bt.planning.levels import LevelState
from flie_bt.platform import ReferenceRefusedError
from flie_bt.testing import Harness, box, scripted_backend

BOX = box((2.0, 0.0, 0.8), (1.0, 1.0, 1.6))  # face at x = 1.5
TALL_WALL = box((2.0, 0.0, 2.0), (0.2, 6.0, 4.0))  # face at x = 1.9


def Inspect(**parameters: object) -> _Inspect:  # noqa: N802
    """Inspect at the altitude it starts at: these tests are about the steps (the foot has its own)."""
    return _Inspect(**{"inspect_foot": False, **parameters})


def facing(structure, x=0.5, resolution=(160, 100), **kw):
    return scripted_backend([structure], start=(x, 0.0, 1.0), flying=True, resolution=resolution, **kw)


def engaged_round_box(z: float, level: int, pois: list, more: dict | None = None) -> dict:
    """The blackboard of an inspection engaged at ``level`` whose base loop went round BOX at ``z``
    (four poses, the start first), with ``pois`` seen so far and ``more`` keys."""
    ring = [ViewPose(np.array((*xy, z)), 0.0) for xy in ((0.5, -1.5), (3.5, -1.5), (3.5, 1.5), (0.5, 1.5))]
    base = {"engaged": True, "inspection/poses": ring, "inspection/level": level, "inspection/pois": pois}
    return {**base, "base_pose": ring[0], **(more or {})}


def test_first_step_plans_from_the_capture_pose():
    b = facing(BOX)
    inspect = Inspect()
    harness = Harness(inspect, b)
    assert harness.tick() == Status.RUNNING and inspect.feedback_message == "waiting for a frame"
    assert harness.tick() == Status.RUNNING
    assert inspect.feedback_message.startswith("step 1, level 0")
    poi = harness.get("poi")
    assert poi[0] == pytest.approx(1.5, abs=0.03) and abs(poi[1]) < 0.05
    expected = next_view_pose(np.array([0.5, 0.0, 1.0]), poi, InspectionParams(), level=True)
    np.testing.assert_allclose(b.references[-1].position, expected.position)
    assert b.references[-1].yaw == pytest.approx(expected.yaw)
    poses = harness.get("inspection/poses")
    assert len(poses) == 1 and poses[0] == harness.get("base_pose")  # ξ_insp: the poses flown
    np.testing.assert_allclose(poses[0].position, [0.5, 0.0, 1.0])
    assert harness.get("engaged") is True and harness.get("inspection/level") == 0
    assert harness.get("scene/new_loop") is True  # a new structure: SceneRecog takes a new I_q


def test_a_step_whose_standoff_correction_points_down_stays_at_min_altitude():
    """Beside a structure lower than the camera its top edge is the POI: the paper's 3-D correction
    v_x (d - d_safety) steps down a little every step (held-out gen921 sank to the ground that way)."""
    low = box((2.0, 0.0, 0.15), (1.0, 2.0, 0.3))  # top at 0.3 m, near face x = 1.5
    b = scripted_backend([low], start=(0.2, 0.0, 0.42), flying=True, resolution=(160, 100))
    harness = Harness(Inspect(min_altitude=0.4, hold_level=False), b)
    harness.tick_until(lambda h: len(b.references) > 0, max_ticks=50)
    poi = harness.get("poi")
    assert poi[2] < 0.35  # the POI is below the camera: the paper's step would descend
    assert next_view_pose(np.array([0.2, 0.0, 0.42]), poi, InspectionParams()).position[2] < 0.4
    assert b.references[-1].position[2] == pytest.approx(0.4)


@pytest.mark.parametrize("hold_level", [True, False])
def test_beside_a_structure_lower_than_the_camera_the_loop_holds_its_altitude(hold_level):
    """Held-out gen923: at a 1.2 m wall the loop at 1.8 m sank 0.45 m in one loop, and its loop round a
    cluster needed five levels for 2.25 m. With hold_level only the horizontal part of the paper's
    correction v_x (d - d_safety) is kept."""
    low = box((2.5, 0.0, 0.6), (1.0, 3.0, 1.2))  # top at 1.2 m, near face x = 2.0
    b = scripted_backend([low], start=(0.7, 0.0, 1.8), flying=True, resolution=(160, 100))
    harness = Harness(Inspect(hold_level=hold_level, inspect_foot=False), b)
    harness.tick_until(lambda h: len(b.references) > 0, max_ticks=50)
    assert harness.get("poi")[2] < 1.25  # the top edge, 0.6 m below the camera
    sent = b.references[-1].position
    assert bool(sent[2] == pytest.approx(1.8)) is hold_level
    assert sent[0] > 0.7  # nearer, horizontally: 1.43 m from the edge, 1 m wanted


def test_waits_at_each_reached_pose_for_a_fresh_frame():
    b = facing(BOX)
    harness = Harness(Inspect(settle_time=0.2), b)
    harness.tick_until(lambda h: b.frames_rendered == 3, max_ticks=400)
    # each frame is planned on in the tick it arrives; it was captured at the pose planned before
    refs = b.references
    assert len(refs) == 3
    np.testing.assert_allclose(harness.get("frame/pose").position, refs[-2].position, atol=0.1)


def test_a_full_inspection_climbs_on_revisits_and_ends_at_the_top():
    b = facing(BOX, resolution=(320, 200))
    inspect = Inspect()
    tree = py_trees.composites.Sequence("Inspecting", memory=False, children=[SceneRecog(), inspect])
    harness = Harness(tree, b)
    harness.tick_until(Status.SUCCESS, max_ticks=6000)
    assert "inspection finished: 2 level(s)" in inspect.feedback_message
    assert harness.get("engaged") is False and harness.get("inspected/count") == 1
    assert harness.get("inspection/level") == 1
    base = harness.get("inspection/poses")
    assert 20 <= len(base) <= 40  # one loop of ~0.37 m steps around a 1 m box at 1 m
    assert all(abs(p.position[2] - 1.0) < 0.1 for p in base)  # only the base loop
    pois = harness.get("inspected/pois")
    assert pois.shape[1] == 3 and pois[:, 2].max() > 1.4
    for p in pois:  # every POI is on the box surface
        assert abs(BOX.distance(p)) < 0.05
    assert b.min_clearance > 0.6


LOW_BOX = box((2.0, 0.0, 0.4), (1.0, 1.0, 0.8))  # top at 0.8 m, below the 1.0 m flight altitude


def test_the_end_test_waits_for_the_loop_a_low_structure_gets_its_full_loop():
    """Nothing of P_c is above 1.0 m on the first frame; judged per frame the inspection ended there."""
    b = facing(LOW_BOX, resolution=(320, 200))
    inspect = Inspect()
    tree = py_trees.composites.Sequence("Inspecting", memory=False, children=[SceneRecog(), inspect])
    harness = Harness(tree, b)
    harness.tick_until(Status.SUCCESS, max_ticks=4000)
    assert "inspection finished: 1 level(s)" in inspect.feedback_message
    base = harness.get("inspection/poses")
    assert 20 <= len(base) <= 40  # the whole loop
    turned = sum(abs(math.remainder(q.yaw - p.yaw, 2 * math.pi)) for p, q in itertools.pairwise(base))
    assert math.degrees(turned) >= 300


def test_the_loop_state_is_what_the_end_test_judges():
    """A frame that sees nothing above the next level does not end the loop before it is complete."""
    b = facing(LOW_BOX)
    harness = Harness(Inspect(), b)
    harness.tick(2)
    assert harness.status == Status.RUNNING
    seen = harness.get("inspection/loop")
    assert seen.steps == 1 and seen.top_z == pytest.approx(0.8, abs=0.05) and seen.cut_off == 0


def test_the_base_loop_descends_so_its_view_reaches_the_foot():
    """From 1.0 m the view at 1 m reaches down to 0.46 m; the base loop flies at 0.2 + tan(23.5°) m."""
    b = facing(BOX)
    inspect = _Inspect()
    harness = Harness(inspect, b)
    harness.tick(2)
    lowest = 0.2 + math.tan(math.radians(28.5 - 5.0))
    assert inspect.lowest == pytest.approx(lowest)
    assert "descending to the lowest level at 0.63 m" in inspect.feedback_message
    np.testing.assert_allclose(b.references[-1].position, [0.5, 0.0, lowest], atol=1e-9)  # straight down
    assert harness.get("base_pose") is None and harness.get("inspection/poses") == []
    assert harness.get("scene/new_loop") is True  # I_q is taken down there
    harness.tick_until(lambda h: "step 2, level 0" in inspect.feedback_message, max_ticks=400)
    base = harness.get("base_pose")
    assert base.position[2] == pytest.approx(lowest, abs=0.1)
    assert harness.get("inspection/poses") == [base]


def test_the_foot_rule_never_raises_a_low_approach():
    b = scripted_backend([BOX], start=(0.5, 0.0, 0.5), flying=True, resolution=(160, 100))
    harness = Harness(_Inspect(), b)
    harness.tick(2)
    assert "step 1, level 0" in harness.feedback
    assert harness.get("base_pose").position[2] == pytest.approx(0.5)


def test_visited_scene_climbs_one_level_and_is_consumed():
    b = facing(TALL_WALL, x=0.9)
    harness = Harness(Inspect(), b, blackboard={"visited_scene": True})
    harness.tick(2)
    ref = b.references[-1]
    assert ref.position[2] == pytest.approx(1.0 + math.tan(math.radians(28.5)), abs=0.02)
    assert harness.get("inspection/level") == 1 and harness.get("visited_scene") is False
    assert len(harness.get("inspection/poses")) == 1  # climbed: nothing appended to the base loop


def test_top_edge_guard_against_the_paper_end_test():
    # square-on to a tall wall, the next level is exactly the top of the view: the paper's test alone
    # would end the inspection here
    b = facing(TALL_WALL, x=0.9)
    paper = Harness(Inspect(top_margin_deg=0.0), b, blackboard={"visited_scene": True})
    assert paper.tick(2) == Status.SUCCESS
    guarded = Harness(Inspect(), facing(TALL_WALL, x=0.9), blackboard={"visited_scene": True})
    assert guarded.tick(2) == Status.RUNNING


def test_max_loop_steps_forces_a_climb_and_max_levels_ends():
    b = facing(TALL_WALL, x=0.9)
    harness = Harness(Inspect(max_loop_steps=2, max_levels=2), b)
    harness.tick_until(Status.SUCCESS, max_ticks=2000)
    assert "2 level(s)" in harness.feedback
    assert harness.get("inspection/level") == 1


def test_empty_cloud_means_structure_lost_and_engaged_stays():
    b = facing(BOX, x=-1.0)  # the face 2.5 m away: beyond max_range, only the (masked) ground is seen
    harness = Harness(
        Inspect(), b, blackboard={"engaged": True, "inspection/poses": [], "inspection/level": 0}
    )
    assert harness.run() == Status.FAILURE
    assert harness.feedback == "structure lost: P_c is empty"
    assert harness.get("engaged") is True


def test_nothing_to_inspect_just_after_a_climb_finishes_the_structure_below():
    """The loop at level 1 climbed to 3 m, 1.4 m above BOX's top: its roof lies below the view, so
    P_c is empty. On the level's first frame that ends the inspection (the structure ends
    below this level), not a lost structure; later in a loop it is still lost."""
    pois = [np.array([1.5, 0.0, 1.0]), np.array([2.0, -0.5, 1.0])]
    state = engaged_round_box(1.0, 2, pois, {"inspection/loop": LevelState()})
    above = scripted_backend([BOX], start=(0.5, 0.0, 3.0), flying=True, resolution=(160, 100))
    harness = Harness(Inspect(), above, blackboard=dict(state))
    assert harness.run() == Status.SUCCESS
    assert harness.feedback.startswith("inspection finished: 2 level(s)")
    assert harness.get("engaged") is False and len(harness.get("inspected/pois")) == 2
    above = scripted_backend([BOX], start=(0.5, 0.0, 3.0), flying=True, resolution=(160, 100))
    later = Harness(Inspect(), above, blackboard={**state, "inspection/loop": LevelState(steps=3)})
    assert later.run() == Status.FAILURE and later.feedback == "structure lost: P_c is empty"


def test_nothing_in_view_after_a_climb_flies_on_to_where_the_loop_below_was_cut_off():
    """A loop round a low block and a tower (held-out gen926) climbs beside the block: nothing is in
    view there, but the loop below was cut off by the top of its view all along the tower. The level
    goes on from in front of the tower; without that the tower's upper metre was never seen."""
    tower = box((2.0, 4.0, 1.5), (1.0, 1.0, 3.0))  # face at x = 1.5, y 3.5..4.5, 3 m tall
    ring = [ViewPose(np.array([0.5, y, 1.0]), 0.0) for y in (-1.5, 0.0, 1.5, 3.0, 4.0)]
    pois = [np.array([1.5, y, 1.0]) for y in (-1.0, 0.0, 1.0, 3.6, 4.0, 4.4)]
    state = {
        **engaged_round_box(1.0, 2, pois, {"inspection/loop": LevelState()}),
        "inspection/poses": ring,
        "inspection/below_cut": [3, 4, 5],  # the tower's frames, in a row
    }
    b = scripted_backend([BOX, tower], start=(0.5, 0.0, 2.5), flying=True, resolution=(160, 100))
    harness = Harness(Inspect(), b, blackboard=state)
    harness.tick_until(lambda h: len(b.references) > 0, max_ticks=20)
    assert harness.status == Status.RUNNING and "on to" in harness.feedback
    onward = b.references[-1].position
    assert onward[2] == pytest.approx(2.5) and np.linalg.norm(onward[:2] - [1.5, 3.6]) == pytest.approx(1.0)
    assert harness.get("scene/new_loop") is True  # the level's I_q is taken there
    harness.tick_until(lambda h: h.feedback.startswith("step 2"), max_ticks=400)  # the tower in view
    assert harness.get("engaged") is True and harness.get("inspected/pois", None) is None


def test_re_engaging_continues_the_same_inspection():
    start = ViewPose(np.array([0.5, 0.0, 1.0]), 0.0)
    state = {
        "engaged": True,
        "inspection/poses": [start, start],
        "inspection/level": 1,
        "inspection/pois": [np.array([1.5, 0.0, 1.0])],
        "base_pose": start,
    }
    harness = Harness(Inspect(), facing(BOX, x=0.5), blackboard=state)
    harness.tick(2)
    assert harness.get("inspection/level") == 1
    assert len(harness.get("inspection/poses")) == 2  # level 1: nothing appended
    assert len(harness.get("inspection/pois")) == 2
    assert harness.get("base_pose") is start


def test_finished_structures_are_ignored():
    pois = np.array([[1.5, y, 1.0] for y in np.linspace(-0.5, 0.5, 5)] + [[2.5, 0.0, 1.0]])
    harness = Harness(Inspect(), facing(BOX), blackboard={"inspected/pois": pois})
    assert harness.run() == Status.FAILURE
    assert harness.feedback == "structure lost: P_c is empty"  # the finished structure's points are dropped
    unfinished = Harness(Inspect(), facing(BOX))
    assert unfinished.tick(2) != Status.FAILURE, unfinished.feedback  # the same view, nothing finished


def test_unreachable_view_pose_times_out():
    b = facing(BOX, max_speed=0.01)
    harness = Harness(Inspect(timeout=0.5), b)
    harness.tick_until(Status.FAILURE, max_ticks=100)
    assert "not reached" in harness.feedback


def test_blank_frames_never_become_a_view_pose_inspect_holds_and_re_requests():
    b = facing(BOX, x=0.5)
    b.faults.blank_frames = 5  # the first five frames are empty (all-zero depth)
    inspect = Inspect()
    harness = Harness(inspect, b)
    harness.tick(6)  # the first tick requests; the next five get blank frames
    assert harness.status == Status.RUNNING and inspect.feedback_message == "waiting for a frame"
    assert harness.get("frame/seq") == 0 and harness.get("reference", None) is None  # nothing sent: holds
    assert b.frames_rendered == 5  # asked again every tick
    harness.tick()
    assert harness.get("frame/seq") == 1
    np.testing.assert_allclose(harness.get("poi")[0], 1.5, atol=0.02)  # planned on the first valid frame
    assert harness.get("reference") is not None


def test_the_standoff_is_held_from_finished_structures_too():
    """A finished structure's points are not inspected again, but the next pose keeps d_safety from them.

    A thin wall 0.8 m ahead (finished: its POIs are excluded) hides most of a new wall 1.4 m ahead; the
    POI is on the new wall's visible part, to the right. The planner's step (left, and 0.4 m forward)
    would put the vehicle ~0.4 m from the finished wall; hold_standoff pushes it back to d_safety.
    """
    finished = box((1.05, 0.65, 1.0), (0.1, 1.7, 2.0))  # face x = 1.0, y -0.2 .. 1.5
    new = box((1.7, 0.0, 1.0), (0.2, 4.0, 2.0))  # face x = 1.6
    pois = np.array([[1.0, y, 1.0] for y in np.linspace(-0.2, 1.5, 8)])
    start = np.array([0.2, 0.0, 1.0])
    backend = scripted_backend([finished, new], start=tuple(start), flying=True, resolution=(160, 100))
    harness = Harness(Inspect(hold_standoff=True), backend, blackboard={"inspected/pois": pois})
    assert harness.tick() == Status.RUNNING  # waiting for the frame
    assert harness.tick() == Status.RUNNING, harness.feedback
    poi = harness.get("poi")
    assert poi[0] == pytest.approx(1.6, abs=0.03) and poi[1] < -0.2  # the new wall, beside the finished one
    planned = next_view_pose(start, poi, InspectionParams())
    assert 1.0 - planned.position[0] < 0.5 and -0.2 < planned.position[1] < 1.5  # before the finished wall
    sent = backend.references[-1].position
    assert 1.0 - sent[0] == pytest.approx(1.0, abs=0.05)  # d_safety from the finished wall's face


def test_edge_check_stops_at_both_ends_of_a_short_thin_section_not_at_an_end_s_second_corner():
    """A broken wall's 0.6 m section, 0.15 m thick: the loop stops at one end (E1 then looks across),
    resumes there, wraps that end's second corner ~90° later without stopping, and stops at the other
    end, only 0.6 m from the first but 180° further round (issue 13: a distance rule skipped it)."""
    piece = box((1.575, 0.0, 1.0), (0.15, 0.6, 2.0))  # near face x = 1.5, from y = -0.3 to 0.3
    backend = facing(piece, x=0.5)
    inspect = Inspect(edge_check=True, hold_standoff=True, max_loop_steps=200)
    harness = Harness(inspect, backend)
    harness.tick_until(Status.FAILURE, max_ticks=3000)
    first = harness.get("inspection/edge")
    assert first is not None and "convex edge" in inspect.feedback_message
    first_poi = harness.get("poi").copy()
    assert abs(first_poi[1]) == pytest.approx(0.3, abs=0.06)  # at one end of the near face
    # E1 found nothing beyond: the inspection resumes where it stopped (engaged, at the edge pose)
    harness.tick_until(Status.FAILURE, max_ticks=3000)
    second = harness.get("inspection/edge")
    second_poi = harness.get("poi")
    assert second is not None and harness.get("inspection/level") == 0  # on the same loop
    assert second_poi[1] * first_poi[1] < 0  # the other end
    turned = abs(float(np.angle(np.exp(1j * (second.yaw - first.yaw)))))
    assert turned > math.radians(135.0)  # from the far face: not the first end's second corner


@pytest.mark.parametrize("radius", [0.3, 0.0])
def test_an_edge_e1_found_no_continuation_beyond_is_wrapped_around_at_once_when_met_again(radius):
    """The same 0.6 m section: E1 found nothing beyond its first end (``inspection/dead_end``), and
    something beyond the second. Round the loop, the first end is wrapped around without stopping, so
    the next stop is the second end again; with ``dead_end_radius`` 0 the loop stops at the first."""
    piece = box((1.575, 0.0, 1.0), (0.15, 0.6, 2.0))
    harness = Harness(
        Inspect(edge_check=True, hold_standoff=True, max_loop_steps=200, dead_end_radius=radius),
        facing(piece, x=0.5),
    )
    harness.tick_until(Status.FAILURE, max_ticks=3000)
    first = harness.get("poi").copy()
    harness.set("inspection/dead_end", harness.get("inspection/edge"))  # E1: back to the edge
    harness.tick_until(Status.FAILURE, max_ticks=3000)
    second = harness.get("poi").copy()
    assert second[1] * first[1] < 0
    harness.tick_until(Status.FAILURE, max_ticks=6000)  # E1 crossed beyond it: no dead end
    third = harness.get("poi")
    assert "convex edge" in harness.behaviour.feedback_message
    met_again = second if radius else first
    assert third[1] * met_again[1] > 0 and abs(third[1]) == pytest.approx(0.3, abs=0.06)


def test_a_loop_that_stands_still_takes_the_paper_s_step_after_stall_steps():
    """Issue 13 (gen900): beside a pillar 0.47 m off a block every corrected pose was the capture pose,
    and the loop stood still until the time limit. After ``stall_steps`` such steps in a row the paper's
    uncorrected step is flown once (the safety layer checks its path)."""
    inspect = Inspect(hold_standoff=True, stall_steps=3)
    here = ViewPose(np.array([0.0, 0.0, 1.0]), 0.5)
    planned = ViewPose(np.array([0.0, 0.37, 1.0]), 0.5)  # O_h along the face
    still = ViewPose(np.array([0.02, 0.01, 1.0]), 0.52)  # pushed back to where the vehicle is
    assert [inspect._unless_stalled(here, planned, still) for _ in range(3)] == [still, still, planned]
    assert inspect._unless_stalled(here, planned, still) is still  # the count starts afresh
    moving = ViewPose(np.array([0.0, 0.3, 1.0]), 0.5)
    assert inspect._unless_stalled(here, planned, moving) is moving
    assert [inspect._unless_stalled(here, planned, still) for _ in range(2)] == [still, still]
    off = Inspect(hold_standoff=True, stall_steps=0)
    assert all(off._unless_stalled(here, planned, still) is still for _ in range(5))


def test_a_loop_going_round_a_few_poses_takes_the_paper_s_step_and_not_with_no_window():
    """The corrected poses go round four spots 0.3 m apart; Inspect remembers the loop's last
    ``stall_window`` capture poses, so the third step back to one of them flies the paper's step."""
    spots = [np.array([x, y, 1.0]) for x, y in ((0.0, 0.0), (0.3, 0.0), (0.3, 0.3), (0.0, 0.3))]
    planned = ViewPose(np.array([-0.4, 0.3, 1.0]), 0.5)
    for window, fires_at in ((8, 5), (0, None)):  # back at a spot from step 3 on: fires at the third
        inspect = Inspect(hold_standoff=True, stall_steps=3, stall_window=window)
        fired = []
        for step in range(12):
            here = ViewPose(spots[step % 4], 0.5)
            held = ViewPose(spots[(step + 1) % 4], 0.5)  # the next spot round: never where it is
            fired.append(inspect._unless_stalled(here, planned, held) is planned)
        assert (fired.index(True) if any(fired) else None) == fires_at, window


def test_a_neighbour_a_higher_loop_took_in_is_not_finished_with_the_structure():
    """The base loop went round BOX; the second loop also saw a neighbour 2 m beside it: only BOX's
    points of interest join the finished ones, so exploration can still find the neighbour."""
    ours = [np.array([1.5, 0.0, 1.0]), np.array([2.0, 0.5, 1.0])]
    neighbour = [np.array([2.0, 2.5, 1.0]), np.array([2.5, 2.6, 1.0])]
    state = engaged_round_box(0.6, 1, ours + neighbour, {"visited_scene": True})
    harness = Harness(Inspect(max_levels=2), facing(BOX), blackboard=state)
    harness.tick_until(Status.SUCCESS, max_ticks=10)
    finished = harness.get("inspected/pois")
    assert len(finished) == 3 and np.all(finished[:, 1] < 1.5)  # BOX's two and this last view's POI
    assert all(p[1] < 1.5 for p in harness.get("inspection/pois"))


def test_a_part_seen_cut_off_that_the_next_loop_did_not_go_round_is_left_open():
    """The base loop went round BOX and a taller part beside it, whose frames were cut off by the top of
    the view; the second loop went round BOX only. The taller part's POIs are not finished with BOX:
    exploration finds them, and their own loops see the top. BOX's cut-off POI, gone round, is."""
    second = [np.array((*xy, 1.2)) for xy in ((0.5, -1.5), (2.5, -1.5), (2.5, 0.8))]
    ours = [np.array([1.5, 0.0, 0.6]), np.array([2.0, -0.5, 0.6])]
    taller = [np.array([3.0, 1.2, 0.6]), np.array([3.2, 1.0, 0.6])]
    more = {"inspection/level_views": second, "inspection/below_cut": [0, 2, 3], "visited_scene": True}
    state = engaged_round_box(0.6, 1, ours + taller, more)
    harness = Harness(Inspect(max_levels=2), facing(BOX), blackboard=state)
    harness.tick_until(Status.SUCCESS, max_ticks=10)
    assert sorted(harness.get("inspection/open")) == [2, 3]
    np.testing.assert_allclose(harness.get("inspection/open_parts"), taller)  # E3 looks back at them
    finished = harness.get("inspected/pois")
    assert len(finished) == 3 and np.all(finished[:, 0] < 2.5)  # BOX's two and this last view's POI
    assert all(p[0] < 2.5 for p in harness.get("inspection/pois"))


def test_on_a_higher_loop_with_nothing_in_view_the_loop_flies_on_along_the_base_loop():
    """Held-out gen901: the loop at 1.4 m round a cluster lost its surface above a 0.7 m block, was
    abandoned, and the 3 m tower's upper levels were never flown."""
    state = engaged_round_box(0.6, 1, [np.array([1.5, 0.0, 1.0])], {"inspection/loop": LevelState(steps=5)})
    b = scripted_backend([], start=(0.6, -1.4, 1.4), flying=True, resolution=(160, 100))
    harness = Harness(Inspect(), b, blackboard=state)
    harness.tick(2)
    assert harness.status == Status.RUNNING and "on along the base loop" in harness.feedback
    np.testing.assert_allclose(b.references[-1].position, [3.5, -1.5, 1.4])  # the next pose 0.75 m on
    lost = Harness(
        Inspect(coast_step=0.0), scripted_backend([], start=(0.6, -1.4, 1.4), flying=True), blackboard=state
    )
    assert lost.tick_until(Status.FAILURE, max_ticks=5) == Status.FAILURE
    assert lost.feedback == "structure lost: P_c is empty"


@pytest.mark.parametrize(("below", "expected"), [(0.25, "halfway"), (0.64, "here")])
def test_a_refused_descent_goes_halfway_or_starts_the_base_loop_where_it_is(below, expected):
    """Held-out gen931: the descent into a gap between two structures was refused, the inspection
    failed, the structure was abandoned and a third one never looked for."""
    b = RefusesNear(facing(BOX), np.array([0.5, 0.0, below]))  # something seen under the vehicle
    harness = Harness(_Inspect(), b)
    harness.tick(2)
    assert harness.status == Status.RUNNING and b.refused >= 1
    lowest = 0.2 + math.tan(math.radians(28.5 - 5.0))
    sent = b.references[-1].position
    if expected == "halfway":
        assert sent[2] == pytest.approx(0.5 * (1.0 + lowest)) and harness.get("base_pose") is None
    else:
        assert b.refused == 2 and harness.get("base_pose").position[2] == pytest.approx(1.0)
        assert sent[2] == pytest.approx(1.0, abs=0.05)  # the base loop's first step, at this altitude


class RefusesNear:
    """A test double of the safety layer: refuses every reference within ``clearance`` of ``obstacle``
    (ReferenceRefusedError carrying the obstacle, as SafeBackend's refusal of a reference too near a
    seen voxel does); the rest reach the backend."""

    def __init__(self, backend, obstacle, clearance: float = 0.5):
        self._backend, self.obstacle, self.clearance = backend, np.asarray(obstacle, dtype=float), clearance
        self.refused = 0

    def set_reference(self, reference) -> None:
        if np.linalg.norm(reference.position - self.obstacle) < self.clearance:
            self.refused += 1
            raise ReferenceRefusedError(
                "safety: too near a seen obstacle (test double)", self.obstacle, self.clearance
            )
        self._backend.set_reference(reference)

    def __getattr__(self, name: str):
        return getattr(self._backend, name)


def test_a_view_pose_refused_again_as_too_near_a_seen_obstacle_is_moved_clear_of_it():
    """The first refusal fails Inspect (exploration looks again; E1's re-approach usually gets past).
    Back at the same spot, refused again: the pose is moved just clear of the obstacle and sent."""
    planned = next_view_pose(np.array([0.5, 0.0, 1.0]), np.array([1.5, 0.0, 1.0]), InspectionParams())
    obstacle = planned.position + np.array([0.3, 0.0, 0.0])  # 0.3 m in front of the second view pose
    b = RefusesNear(facing(BOX), obstacle)
    harness = Harness(Inspect(hold_standoff=True), b)
    assert harness.tick(2) == Status.FAILURE and "ReferenceRefusedError" in harness.feedback
    assert b.refused == 1 and len(harness.get("inspection/refused")) == 1
    harness.tick_until(lambda h: b.refused == 2, max_ticks=20)  # re-engaged where it was
    assert harness.status == Status.RUNNING
    sent = b.references[-1].position
    assert np.linalg.norm(sent - obstacle) == pytest.approx(0.6, abs=1e-6)  # clearance + clear_margin
    assert np.linalg.norm(sent - planned.position) < 0.35  # a near miss, moved just clear
    strict = RefusesNear(facing(BOX), obstacle)
    off = Harness(Inspect(hold_standoff=True, clear_margin=0.0), strict)
    off.tick(2)
    off.tick_until(lambda h: strict.refused == 2, max_ticks=20)
    assert off.status == Status.FAILURE and "ReferenceRefusedError" in off.feedback


def test_a_view_pose_refused_for_a_voxel_of_the_structure_in_view_is_moved_clear_at_once():
    """The step cut a corner of the structure itself (the refusal's voxel is in P_c): failed, E1 left
    the structure's face out and found nothing, and gen901's tower lost its top. Moved clear, the loop
    goes on."""
    b0 = facing(BOX)
    probe = Harness(Inspect(hold_standoff=True), b0)
    probe.tick(2)
    planned = b0.references[-1].position
    obstacle = np.array([1.5, planned[1], 1.0])  # on the face in view, ~1 m ahead of the next pose
    b = RefusesNear(facing(BOX), obstacle, clearance=1.05)
    harness = Harness(Inspect(hold_standoff=True), b)
    assert harness.tick(2) == Status.RUNNING and b.refused == 1
    assert np.linalg.norm(b.references[-1].position - obstacle) == pytest.approx(1.15, abs=1e-6)


def test_a_pose_moved_clear_to_where_the_vehicle_already_is_is_no_step():
    """Flown, it would be refused the same way at the next step, for good (held-out gen929 stood at
    one spot for 900 s, a refusal and a 'step' every 0.4 s): the refusal stands."""
    here = np.array([0.5, 0.0, 1.0])
    obstacle = here + np.array([0.0, 0.6, 0.0])  # beyond the next pose (0.37 m left): clear of it is here
    b = RefusesNear(facing(BOX), obstacle)
    harness = Harness(Inspect(hold_standoff=True), b)
    assert harness.tick(2) == Status.FAILURE and b.refused == 1
    harness.tick_until(lambda h: b.refused == 2, max_ticks=20)
    assert harness.status == Status.FAILURE and "ReferenceRefusedError" in harness.feedback
