"""Navigation server outcomes (Nav2 NavigateToPose semantics) on small hand-made maps."""
from __future__ import annotations

import math

import numpy as np
import pytest

from behaviours.robot import GoalStatus, PlanningConstraints
from mission.scenario import Kidnap, Obstacle
from planning.geometry import Pose2D
from planning.rules import Cone
from tests.sim.worlds import backend, room, run_until, scenario


def done(gid):
    return lambda b: b.goal_state(gid).status.done


def results(events, gid):
    return [e for e in events if e["type"] == "goal_result" and e["goal_id"] == gid]


def test_goal_succeeds_within_tolerance_without_contact():
    b = backend(seed=1)
    gid = b.navigate_to(Pose2D(8.0, 3.0, 0.0))
    assert b.goal_state(gid).status is GoalStatus.PENDING
    b.step()
    st = b.goal_state(gid)
    assert st.status is GoalStatus.ACTIVE and st.distance_remaining == pytest.approx(7.0, abs=0.3)
    assert b.current_plan is not None and len(b.current_plan) > 10
    assert run_until(b, done(gid), 60.0)
    assert b.goal_state(gid).status is GoalStatus.SUCCEEDED
    assert b.estimated_pose.distance_to(Pose2D(8.0, 3.0)) <= 0.25
    assert b.contacts == 0
    assert b.current_plan is None
    events = b.drain_events()
    assert [e["type"] for e in events if e["type"].startswith("goal")] == ["goal_sent", "goal_result"]
    assert results(events, gid)[0]["status"] == "succeeded"
    # it stops there
    for _ in range(20):
        b.step()
    assert abs(b.velocity[0]) < 1e-9 and abs(b.velocity[1]) < 1e-9


def test_goal_in_a_closed_room_fails_no_path():
    grid = room(10.0, 6.0, walls=[(6.0, 1.0, 9.0, 1.1), (6.0, 4.0, 9.0, 4.1), (6.0, 1.0, 6.1, 4.1),
                                  (8.9, 1.0, 9.0, 4.1)])
    b = backend(grid)
    gid = b.navigate_to(Pose2D(7.5, 2.5, 0.0))
    b.step()
    assert b.goal_state(gid).status is GoalStatus.FAILED
    assert b.nav.goal_reason(gid) == "no_path"
    assert results(b.drain_events(), gid)[0]["reason"] == "no_path"


def test_no_progress_fails_after_the_window():
    # lifted for 30 s while a goal is active: the wheels do nothing, the progress checker fires
    sc = scenario(kidnaps=[Kidnap(at=1.0, to=Pose2D(1.0, 3.0, 0.0), sensed=True, lift_s=30.0)])
    b = backend(sc=sc)
    gid = b.navigate_to(Pose2D(8.0, 3.0, 0.0))
    assert run_until(b, done(gid), 25.0)
    st = b.goal_state(gid)
    assert st.status is GoalStatus.FAILED and b.nav.goal_reason(gid) == "no_progress"
    # moved at most a little before the lift, then 10 s without 0.5 m of progress
    assert 10.0 < b.time < 12.5


def test_cancel_stops_the_robot():
    b = backend()
    gid = b.navigate_to(Pose2D(8.0, 3.0, 0.0))
    run_until(b, lambda b: b.velocity[0] > 0.2, 10.0)
    b.cancel_goal(gid)
    assert b.goal_state(gid).status is GoalStatus.CANCELED
    for _ in range(4):
        b.step()
    assert b.velocity == (0.0, 0.0)
    x = b.true_pose.x
    for _ in range(20):
        b.step()
    assert b.true_pose.x == x
    b.cancel_goal(gid)  # already done: left alone
    assert b.goal_state(gid).status is GoalStatus.CANCELED
    assert b.goal_state(999).status is GoalStatus.UNKNOWN


def test_new_goal_preempts_and_old_result_is_never_success():
    b = backend()
    g1 = b.navigate_to(Pose2D(8.0, 3.0, 0.0))
    for _ in range(40):
        b.step()
    g2 = b.navigate_to(Pose2D(4.0, 1.0, 0.0))
    assert g2 != g1
    assert b.goal_state(g1).status is GoalStatus.CANCELED
    ev = b.drain_events()
    assert results(ev, g1)[0]["reason"] == "preempted"
    assert run_until(b, done(g2), 60.0)
    assert b.goal_state(g2).status is GoalStatus.SUCCEEDED
    assert b.goal_state(g1).status is GoalStatus.CANCELED
    assert [e["status"] for e in results(b.drain_events(), g1)] == []
    assert b.estimated_pose.distance_to(Pose2D(4.0, 1.0)) <= 0.25


def test_drive_only_without_an_active_goal():
    b = backend()
    b.drive(0.2, 0.0)
    for _ in range(20):
        b.step()
    assert b.velocity[0] == pytest.approx(0.2)
    gid = b.navigate_to(Pose2D(1.0, 5.0, 0.0))   # behind-left: the server first turns in place
    b.drive(0.0, 0.0)   # ignored while the goal is active
    b.stop()
    assert b.ignored_commands == 2
    for _ in range(10):
        b.step()
    assert b.goal_state(gid).status is GoalStatus.ACTIVE
    assert abs(b.velocity[1]) > 0.3
    b.cancel_goal(gid)
    b.drive(0.0, -0.5)
    for _ in range(10):
        b.step()
    assert b.velocity == (0.0, -0.5)
    b.stop()
    for _ in range(10):
        b.step()
    assert b.velocity == (0.0, 0.0)


def test_velocity_and_acceleration_limits():
    b = backend()
    b.drive(5.0, 9.0)
    b.step()
    v, w = b.velocity
    assert v == pytest.approx(2.5 * 0.05) and w == pytest.approx(3.2 * 0.05)
    for _ in range(20):
        b.step()
    assert b.velocity == (0.26, 1.0)


def test_unknown_box_is_seen_and_driven_around():
    sc = scenario(obstacles=[Obstacle(box=(4.0, 2.2, 4.6, 3.8))])
    b = backend(sc=sc, seed=2)
    gid = b.navigate_to(Pose2D(8.0, 3.0, 0.0))
    assert run_until(b, done(gid), 90.0)
    assert b.goal_state(gid).status is GoalStatus.SUCCEEDED
    assert b.contacts == 0
    assert b.nav.plans_made >= 2   # the first plan went through the box


def test_known_cone_is_avoided():
    sc = scenario(cones=[(4.5, 3.0, "red")])
    b = backend(sc=sc)
    b.set_planning_constraints(PlanningConstraints(cones=(Cone(4.5, 3.0, "red"),)))
    gid = b.navigate_to(Pose2D(8.0, 3.0, 0.0))
    assert run_until(b, done(gid), 60.0)
    assert b.goal_state(gid).status is GoalStatus.SUCCEEDED and b.contacts == 0


def test_unknown_cone_in_the_way_is_hit():
    # cones stand below the lidar: a cone nobody told the planner about is run into
    sc = scenario(cones=[(4.5, 3.0, "red")])
    b = backend(sc=sc)
    b.navigate_to(Pose2D(8.0, 3.0, 0.0))
    assert run_until(b, lambda b: b.contacts > 0, 40.0)
    ev = [e for e in b.drain_events() if e["type"] == "collision"]
    assert ev[0]["with"] == "cone"


def test_moving_obstacle_crossing_the_path_passes_without_contact():
    # timed so that it crosses the robot's way just as the robot gets there
    mover = Obstacle(circle=(4.5, 1.4, 0.25), path=((4.5, 0.6), (4.5, 5.4)), speed=0.25)
    sc = scenario(obstacles=[mover])
    for seed in (0, 1):
        b = backend(sc=sc, seed=seed)
        gid = b.navigate_to(Pose2D(8.0, 3.0, 0.0))
        modes = set()
        closest = math.inf
        while b.time < 90.0 and not b.goal_state(gid).status.done:
            b.step()
            modes.add(b.nav.mode)
            _, x, y, r = b.obstacle_states()[0]
            closest = min(closest, math.hypot(x - b.true_pose.x, y - b.true_pose.y) - r - 0.17)
        assert b.goal_state(gid).status is GoalStatus.SUCCEEDED
        assert b.contacts == 0 and closest > 0.05
        assert modes & {"waiting", "evading"}   # it did have to give way


def test_moving_obstacle_head_on_is_evaded():
    mover = Obstacle(circle=(8.0, 3.0, 0.25), path=((1.5, 3.0),), speed=0.25)
    sc = scenario(start=(2.0, 3.0, 0.0), obstacles=[mover])
    for seed in (0, 3):
        b = backend(sc=sc, seed=seed)
        gid = b.navigate_to(Pose2D(8.5, 3.0, 0.0))
        run_until(b, done(gid), 80.0)
        assert b.contacts == 0
        assert b.goal_state(gid).status is GoalStatus.SUCCEEDED


def test_a_person_walking_head_on_down_a_corridor_is_let_by():
    # a 2 m corridor, the person on the robot's own line, not yielding; room to pass only on
    # the north side (1.0 m; 0.4 m to the south). The robot steps aside while they are still
    # metres away, instead of waiting until it has to flee (seeds 0, 4 and 7 ran into them so)
    grid = room(12.0, 2.0)
    mover = Obstacle(circle=(10.5, 0.7, 0.25), path=((0.5, 0.7),), speed=0.3)
    sc = scenario(start=(1.0, 0.7, 0.0), goal=(11.0, 0.7, 0.0), obstacles=[mover])
    for seed in (0, 4, 7):
        b = backend(grid, sc, seed=seed)
        gid = b.navigate_to(Pose2D(11.0, 0.7, 0.0))
        closest, off_line = math.inf, None
        while b.time < 80.0 and not b.goal_state(gid).status.done:
            b.step()
            _, x, y, r = b.obstacle_states()[0]
            d = math.hypot(x - b.true_pose.x, y - b.true_pose.y)
            closest = min(closest, d - r - 0.17)
            if off_line is None and d < 1.5:
                off_line = abs(b.true_pose.y - 0.7)
        assert b.goal_state(gid).status is GoalStatus.SUCCEEDED
        assert b.contacts == 0 and closest > 0.1
        assert off_line > 0.2, "off the person's line before they came within 1.5 m"


def test_blocked_corridor_fails():
    grid = room(10.0, 2.0)
    sc = scenario(start=(1.0, 1.0, 0.0), goal=(8.0, 1.0, 0.0), obstacles=[Obstacle(box=(4.0, 0.0, 4.4, 2.0))])
    b = backend(grid, sc)
    gid = b.navigate_to(Pose2D(8.0, 1.0, 0.0))
    assert run_until(b, done(gid), 40.0)
    assert b.goal_state(gid).status is GoalStatus.FAILED
    assert b.nav.goal_reason(gid) in ("no_path", "no_progress")
    assert b.contacts == 0


def test_clear_local_costmap_service():
    sc = scenario(obstacles=[Obstacle(box=(3.0, 2.5, 3.4, 3.5))])
    b = backend(sc=sc)
    for _ in range(10):
        b.step()
    assert b.nav.layer.cells.size > 0
    call = b.clear_local_costmap()
    assert not call.done
    b.step()
    b.step()
    assert not call.done          # 0.2 s delay
    run_until(b, lambda b: call.done, 1.0)
    assert call.status.value == "succeeded"
    # cleared, then marked again by the next scan
    b.inject_service_failure("clear_costmap")
    call2 = b.clear_local_costmap()
    run_until(b, lambda b: call2.done, 1.0)
    assert call2.status.value == "failed" and "injected" in call2.error
    types = [e["type"] for e in b.drain_events()]
    assert types.count("clear_costmap_request") == 2 and types.count("clear_costmap_result") == 2


def test_distance_remaining_feedback_decreases():
    b = backend()
    gid = b.navigate_to(Pose2D(8.0, 3.0, 0.0))
    seen = []
    for _ in range(200):
        b.step()
        seen.append(b.goal_state(gid).distance_remaining)
    assert seen[0] > seen[100] > seen[-1] > 0.0
    assert math.isfinite(seen[-1])


def _corridor_gate():
    grid = room(10.0, 2.0)
    red, yellow = Cone(5.0, 1.45, "red"), Cone(5.0, 0.55, "yellow")   # legal direction +x
    sc = scenario(start=(1.0, 1.0, 0.0), goal=(8.0, 1.0, 0.0), cones=[(5.0, 1.45, "red"), (5.0, 0.55, "yellow")])
    from planning.rules import make_gate
    gate = make_gate(red, yellow)
    assert gate is not None and abs(gate.direction) < 1e-9
    return grid, sc, PlanningConstraints(cones=(), gates=(gate,))


def test_one_way_door_lets_the_robot_through_then_closes_behind_it():
    grid, sc, constraints = _corridor_gate()
    b = backend(grid, sc)
    b.set_planning_constraints(constraints)
    gid = b.navigate_to(Pose2D(8.0, 1.0, 0.0))
    assert run_until(b, done(gid), 60.0)
    assert b.goal_state(gid).status is GoalStatus.SUCCEEDED and b.contacts == 0
    back = b.navigate_to(Pose2D(2.0, 1.0, 0.0))   # against the gate's direction: the only way is closed
    assert run_until(b, done(back), b.time + 10.0)
    assert b.goal_state(back).status is GoalStatus.FAILED and b.nav.goal_reason(back) == "no_path"


def test_one_way_door_seen_from_its_exit_side_is_closed():
    grid, sc, constraints = _corridor_gate()
    b = backend(grid, scenario(start=(8.0, 1.0, 3.14159), goal=(1.0, 1.0, 0.0)))
    b.set_planning_constraints(constraints)
    gid = b.navigate_to(Pose2D(1.0, 1.0, 0.0))
    b.step()
    assert b.goal_state(gid).status is GoalStatus.FAILED and b.nav.goal_reason(gid) == "no_path"
    # without the gate the way is open
    b.set_planning_constraints(PlanningConstraints())
    gid = b.navigate_to(Pose2D(1.0, 1.0, 0.0))
    b.step()
    assert b.goal_state(gid).status is GoalStatus.ACTIVE


def test_non_finite_goal_is_rejected():
    b = backend()
    gid = b.navigate_to(Pose2D(float("nan"), 3.0, 0.0))
    assert b.goal_state(gid).status is GoalStatus.FAILED and b.nav.goal_reason(gid) == "invalid_goal"
    b.drive(0.1, 0.0)   # no goal active: cmd_vel is obeyed
    for _ in range(10):
        b.step()
    assert b.velocity[0] == pytest.approx(0.1)


def _ring_with_gates(bottom_direction_west: bool):
    """A ring of 2 m corridors round an island (x 2-8, y 2-4) in a 10 x 6 m room: a gate in
    the top corridor at x = 5, legal eastwards, and one in the bottom corridor at x = 6.5,
    legal westwards (or eastwards)."""
    from planning.rules import make_gate
    grid = room(10.0, 6.0, walls=[(2.0, 2.0, 8.0, 4.0)])
    top = make_gate(Cone(5.0, 5.45, "red"), Cone(5.0, 4.55, "yellow"))
    if bottom_direction_west:
        bottom = make_gate(Cone(6.5, 0.55, "red"), Cone(6.5, 1.45, "yellow"))
    else:
        bottom = make_gate(Cone(6.5, 1.45, "red"), Cone(6.5, 0.55, "yellow"))
    assert top is not None and bottom is not None
    return grid, PlanningConstraints(cones=(), gates=(top, bottom))


def test_a_far_door_closed_by_its_line_opens_when_the_robot_can_come_round_to_its_entry():
    # the robot just went east through the top gate; the goal is west, in the bottom corridor.
    # The bottom gate's line (x = 6.5) says the robot is on its exit side, yet the legal way
    # is round the east end and west through that gate.
    grid, constraints = _ring_with_gates(bottom_direction_west=True)
    b = backend(grid, scenario(start=(6.0, 5.0, 0.0), goal=(3.0, 1.0, math.pi)))
    b.set_planning_constraints(constraints)
    gid = b.navigate_to(Pose2D(3.0, 1.0, math.pi))
    xs = []
    assert run_until(b, lambda bb: xs.append((bb.true_pose.x, bb.true_pose.y)) or done(gid)(bb), 120.0)
    assert b.goal_state(gid).status is GoalStatus.SUCCEEDED and b.contacts == 0
    path = np.array(xs)
    assert path[:, 0].max() > 8.0, "went round the east end"
    low = path[path[:, 1] < 2.0]
    assert low[:, 0].max() > 6.5 and low[-1, 0] < 6.5, "through the bottom gate westwards"


def test_a_far_door_stays_closed_when_the_only_way_crosses_it_against_its_direction():
    grid, constraints = _ring_with_gates(bottom_direction_west=False)
    b = backend(grid, scenario(start=(6.0, 5.0, 0.0), goal=(3.0, 1.0, math.pi)))
    b.set_planning_constraints(constraints)
    gid = b.navigate_to(Pose2D(3.0, 1.0, math.pi))
    assert run_until(b, done(gid), 10.0)
    assert b.goal_state(gid).status is GoalStatus.FAILED and b.nav.goal_reason(gid) == "no_path"
