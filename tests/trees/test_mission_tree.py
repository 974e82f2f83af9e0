"""Tree-level tests: the seed's FSM test plan (chapter 6.1.6) over the behaviour tree.

State coverage, transition coverage, kidnap during every phase, and acceptance (the final
goal reached gives SUCCESS), against the scripted backend on its own clock.
"""
from __future__ import annotations

import math

import pytest

from behaviours import blackboard
from behaviours.robot import GoalStatus
from tests.support import GOAL, Harness, config


def reach_final_goal(h: Harness) -> None:
    h.robot.finish_active(GoalStatus.SUCCEEDED)
    h.tick()


def test_acceptance_final_goal_reached_gives_success():
    h = Harness()
    h.tick()
    assert h.branch == "final goal"
    goal = h.robot.active_goal()
    assert goal is not None and goal.goal == GOAL
    reach_final_goal(h)
    assert h.runner.root.status.name == "SUCCESS"
    assert h.runner.outcome.done and h.runner.outcome.success
    assert h.runner.outcome.reason == "goal_reached"


def test_two_fresh_observations_preempt_the_final_goal():
    h = Harness(config(waypoints={"fusion": "seed"}))  # the seed's mean of the observations
    h.tick()
    final_id = h.robot.active_goal().goal_id
    h.robot.see_gate(3.0, 0.5)
    h.tick()
    assert h.branch == "final goal", "one observation is not enough (seed: >= 2)"
    h.robot.see_gate(3.1, 0.5)
    h.tick()
    assert h.branch == "follow waypoint"
    assert h.robot.goals[final_id].status is GoalStatus.CANCELED
    goal = h.robot.active_goal().goal
    # the goal lies beyond the gate along its direction (+x), oriented along it
    assert goal.x == pytest.approx(3.05 + h.cfg.waypoints.goal_beyond_gate_m)
    assert goal.y == pytest.approx(0.5)
    assert goal.yaw == pytest.approx(0.0)


def test_observations_older_than_15_s_are_dropped():
    h = Harness()
    h.tick()
    h.robot.see_gate(3.0, 0.0)
    h.run_for(16.0)
    h.robot.see_gate(3.0, 0.0)
    h.tick()
    assert h.branch == "final goal"
    assert len(blackboard.read("observations")) == 1


def test_reversed_gate_is_not_a_target():
    h = Harness()
    h.tick()
    h.robot.see_gate(3.0, 0.0, direction=math.pi, reversed_=True)
    h.robot.see_gate(3.0, 0.0, direction=math.pi, reversed_=True)
    h.tick(2)
    assert h.branch == "final goal"
    # ... but it reaches the planner as a one-way door
    assert h.robot.constraints and h.robot.constraints[-1].gates


def start_waypoint(h: Harness, x: float = 3.0, y: float = 0.0) -> None:
    h.tick()
    h.robot.see_gate(x, y)
    h.robot.see_gate(x, y)
    h.tick()
    assert h.branch == "follow waypoint"


def test_waypoint_without_progress_fails_after_15_s_and_mission_goes_on():
    h = Harness(config(view_around={"enabled": False}, recovery={"waypoint_rounds": 0}))
    start_waypoint(h)
    wp = h.robot.active_goal()
    wp.distance_remaining = 2.5  # stuck: no progress
    h.run_for(14.5)
    assert h.branch == "follow waypoint"
    h.run_for(1.0)
    assert wp.status is GoalStatus.CANCELED
    finished = blackboard.read("finished_targets")
    assert [f.outcome for f in finished] == ["failed"]
    h.tick()
    assert h.branch == "final goal"
    assert h.robot.active_goal().goal == GOAL


def test_far_waypoint_being_approached_does_not_time_out():
    h = Harness()
    start_waypoint(h, x=7.0)
    wp = h.robot.active_goal()
    # 7 m at 0.26 m/s takes ~27 s: longer than the seed's fixed 15 s
    for step in range(300):
        wp.distance_remaining = max(0.0, 7.3 - 0.026 * step)
        h.tick()
    assert h.branch == "follow waypoint"
    assert wp.status is GoalStatus.ACTIVE
    assert not blackboard.read("finished_targets")


def test_reached_waypoint_is_never_targeted_again():
    h = Harness(config(view_around={"enabled": False}))
    start_waypoint(h)
    h.robot.finish_active(GoalStatus.SUCCEEDED)
    h.tick()
    assert [f.outcome for f in blackboard.read("finished_targets")] == ["reached"]
    h.tick()
    assert h.branch == "final goal"
    for _ in range(4):  # the camera still sees the passed gate
        h.robot.see_gate(3.2, 0.1)
        h.tick()
    assert h.branch == "final goal"
    # a new gate farther on is targeted
    h.robot.see_gate(8.0, 0.0)
    h.robot.see_gate(8.0, 0.0)
    h.tick()
    assert h.branch == "follow waypoint"
    assert blackboard.read("current_target").point.x == pytest.approx(8.0)


def test_waypoint_goal_resent_only_when_target_moves_and_superseded_result_ignored():
    h = Harness(config(waypoints={"fusion": "seed"}))  # the seed's mean follows far sightings
    start_waypoint(h)
    first = h.robot.active_goal()
    h.robot.see_gate(3.1, 0.0)  # small shift: fused mean moves ~0.03 m
    h.tick()
    assert h.robot.active_goal() is first
    for _ in range(6):
        h.robot.see_gate(4.0, 0.0)  # the estimate moves by > resend distance
        h.tick()
    second = h.robot.active_goal()
    assert second.goal_id != first.goal_id
    assert first.status is GoalStatus.CANCELED  # superseded, and its result is ignored:
    assert h.branch == "follow waypoint"
    assert not blackboard.read("finished_targets")


def test_view_around_runs_after_a_waypoint_and_ends_within_its_time():
    h = Harness()
    start_waypoint(h)
    h.robot.finish_active(GoalStatus.SUCCEEDED)
    h.tick(2)
    assert h.branch == "view around"
    start_yaw = h.robot.pose.yaw
    yaws = []
    for _ in range(int(h.cfg.view_around.time_limit_s / h.dt) + 5):
        h.tick()
        yaws.append(h.robot.pose.yaw)
        if h.branch != "view around":
            break
    assert h.branch == "final goal"
    assert min(yaws) == pytest.approx(start_yaw - math.radians(15), abs=math.radians(4))
    assert max(yaws) == pytest.approx(start_yaw + math.radians(15), abs=math.radians(4))
    assert h.robot.pose.yaw == pytest.approx(start_yaw, abs=math.radians(3))
    assert [e for e in h.events if e["type"] == "view_around_end"][-1]["status"] == "SUCCESS"


def test_view_around_is_preempted_by_new_waypoints():
    h = Harness()
    start_waypoint(h)
    h.robot.finish_active(GoalStatus.SUCCEEDED)
    h.tick(4)
    assert h.branch == "view around"
    h.robot.see_gate(9.0, 0.0)
    h.robot.see_gate(9.0, 0.0)
    h.tick()
    assert h.branch == "follow waypoint"
    assert h.robot.last_command() == (0.0, 0.0) or h.robot.active_goal() is not None


def test_view_around_is_bounded_in_time():
    h = Harness(config(view_around={"time_limit_s": 1.0}))
    h.robot.integrate_motion = False  # the robot never turns: the manoeuvre cannot finish
    start_waypoint(h)
    h.robot.finish_active(GoalStatus.SUCCEEDED)
    h.tick(2)
    assert h.branch == "view around"
    h.run_for(1.2)
    assert h.branch == "final goal"
    end = [e for e in h.events if e["type"] == "view_around_end"][-1]
    assert end["status"] == "INVALID"  # stopped by the clock-aware timeout


def phase_setups():
    """Bring the mission into each phase; each returns the harness in that phase."""

    def final_goal():
        h = Harness()
        h.tick()
        return h

    def follow_waypoint():
        h = Harness()
        start_waypoint(h)
        return h

    def view_around():
        h = Harness()
        start_waypoint(h)
        h.robot.finish_active(GoalStatus.SUCCEEDED)
        h.tick(4)
        return h

    def relocalize():
        h = Harness()
        h.tick()
        h.robot.lifted = True
        h.tick(3)
        h.robot.lifted = False
        h.tick(10)
        return h

    return {"final goal": final_goal, "follow waypoint": follow_waypoint, "view around": view_around,
            "relocalize": relocalize}


@pytest.mark.parametrize("phase", ["final goal", "follow waypoint", "view around", "relocalize"])
def test_kidnap_preempts_every_phase_within_one_tick(phase):
    h = phase_setups()[phase]()
    assert h.branch == phase
    active = h.robot.active_goal()
    h.robot.lifted = True
    h.tick()
    assert h.branch == "kidnap guard"
    assert h.robot.active_goal() is None, "navigation must be cancelled at once"
    if active is not None:
        assert active.status is GoalStatus.CANCELED
    assert h.robot.last_command() == (0.0, 0.0)
    h.tick()  # the queue's owner carries out the clear request on the next tick
    assert h.branch == "kidnap guard"
    assert blackboard.read("observations") == ()


def test_relocalize_runs_only_after_the_robot_is_placed_down():
    h = Harness()
    h.tick()
    h.robot.lifted = True
    h.run_for(3.0)
    assert h.branch == "kidnap guard"
    assert not h.robot.reloc_calls, "no relocalization while lifted"
    h.robot.lifted = False
    h.tick(2)
    assert h.branch == "relocalize"
    assert len(h.robot.reloc_calls) == 1 and h.robot.reloc_calls[0][1] is None  # global
    assert h.robot.clear_calls, "the local costmap is cleared before relocalizing"
    h.run_for(12.0)  # circle (2 pi 0.2 / 0.2 = 6.3 s) + pause (2.1 s)
    assert h.branch == "final goal"
    assert blackboard.read("relocalization_needed") is False
    assert h.robot.active_goal().goal == GOAL


def test_silent_kidnap_relocalizes_directly_without_deadlock():
    h = Harness()
    h.tick()
    nav = h.robot.active_goal()
    h.robot.localized = False  # lost, but the lift flag never comes
    h.tick()
    assert h.branch == "kidnap guard"
    assert nav.status is GoalStatus.CANCELED
    h.tick()
    assert h.branch == "relocalize", "the guard hands over to relocalize at once"
    h.run_for(3.0)
    assert h.branch == "relocalize"
    h.robot.localized = True  # the manoeuvre worked
    h.run_for(12.0)
    assert h.branch == "final goal"
    assert any(e["type"] == "relocalized" for e in h.events)


def test_relocalization_gives_up_after_max_attempts_with_localization_lost():
    h = Harness(config(relocalize={"max_attempts": 2}))
    h.tick()
    h.robot.localized = False
    h.run_for(60.0)
    assert h.runner.outcome.done and not h.runner.outcome.success
    assert h.runner.outcome.reason == "localization_lost"
    assert len(h.robot.reloc_calls) == 2
    assert not any(r.status is GoalStatus.ACTIVE for r in h.robot.goals.values()), "never drives blind"


def test_final_goal_failing_repeatedly_ends_with_no_legal_path():
    h = Harness(config(final_goal={"max_attempts": 2}, recovery={"enabled": False}))
    h.tick()
    h.robot.finish_active(GoalStatus.FAILED)
    h.tick()
    assert h.robot.active_goal() is not None, "retried"
    h.robot.finish_active(GoalStatus.FAILED)
    h.tick()
    assert h.runner.outcome.done and h.runner.outcome.reason == "no_legal_path"


def test_state_and_transition_coverage_of_the_seed_fsm():
    """One scripted mission visits every state and the FSM's transitions (seed 6.1.6; the seed
    had no recovery: a failed waypoint went straight to the view-around)."""
    h = Harness(config(recovery={"waypoint_rounds": 0}))
    h.tick()  # GO_TO_FINAL_GOAL
    start_waypoint(h)  # -> GO_TO_WAYPOINT
    h.robot.finish_active(GoalStatus.SUCCEEDED)  # WAYPOINT_REACHED -> VIEW_AROUND
    h.run_for(12.0)  # view around completes -> GO_TO_FINAL_GOAL
    h.robot.see_gate(8.0, 0.0)
    h.robot.see_gate(8.0, 0.0)
    h.tick(2)  # -> GO_TO_WAYPOINT
    h.robot.finish_active(GoalStatus.FAILED)  # WAYPOINT_FAILED -> VIEW_AROUND
    h.tick(3)
    h.robot.lifted = True  # -> KIDNAPPED
    h.tick(3)
    h.robot.lifted = False  # -> LOCALIZE
    h.run_for(12.0)  # -> GO_TO_FINAL_GOAL
    reach_final_goal(h)  # -> FINAL_GOAL_REACHED
    seq = h.branches()
    transitions = set(zip(seq, seq[1:]))
    expected = {("final goal", "follow waypoint"), ("follow waypoint", "view around"),
                ("view around", "final goal"), ("view around", "kidnap guard"),
                ("kidnap guard", "relocalize"), ("relocalize", "final goal")}
    assert expected <= transitions, transitions
    assert set(seq) == {"final goal", "follow waypoint", "view around", "kidnap guard", "relocalize"}
    assert [f.outcome for f in blackboard.read("finished_targets")] == ["reached", "failed"]
    assert h.runner.outcome.reason == "goal_reached"


def test_blackboard_values_have_their_declared_types_after_a_mission():
    h = Harness()
    start_waypoint(h)
    h.robot.finish_active(GoalStatus.SUCCEEDED)
    h.tick(5)
    h.robot.lifted = True
    h.tick(2)
    assert blackboard.type_errors() == []


def test_tick_exception_is_logged_and_the_base_stopped():
    h = Harness()
    h.tick()

    def broken():
        raise RuntimeError("backend glitch")

    h.robot.take_gate_observations = broken  # type: ignore[method-assign]
    outcome = h.tick()
    assert not outcome.done
    assert h.runner.errors == 1
    assert any(e["type"] == "error" for e in h.events)
    assert h.robot.last_command() == (0.0, 0.0)


def test_target_is_dropped_after_a_kidnap():
    """Seen from a pose that no longer holds, a pursued gate must not be driven back to."""
    h = Harness()
    start_waypoint(h)
    h.robot.lifted = True
    h.tick(3)
    h.robot.lifted = False
    h.run_for(12.0)
    assert h.branch == "final goal"
    assert blackboard.read("current_target") is None


def test_failed_final_goal_runs_one_recovery_round_then_retries():
    h = Harness()
    h.tick()
    first = h.robot.active_goal()
    h.robot.finish_active(GoalStatus.FAILED)
    h.tick(2)
    assert h.branch == "recover"
    h.run_for(4.5)
    assert h.status("wait") == "RUNNING" and h.robot.active_goal() is None, "waits 5 s standing"
    h.run_for(12.0)
    names = [name for name, _, _ in h.robot.manoeuvres]
    assert names == ["back_up", "spin"]
    assert h.robot.manoeuvres[0][1][0] == pytest.approx(0.30)
    retry = h.robot.active_goal()
    assert h.branch == "final goal" and retry is not None and retry.goal_id != first.goal_id
    assert [e["round"] for e in h.events if e["type"] == "recovery_round"] == [1]
    assert h.robot.pose.yaw == pytest.approx(math.pi / 2, abs=0.05), "spun 90 deg"


def test_failed_waypoint_recovers_then_retries_the_same_target():
    h = Harness(config(view_around={"enabled": False}))
    start_waypoint(h)
    wp = h.robot.active_goal()
    h.robot.finish_active(GoalStatus.FAILED)
    h.tick(2)
    assert h.branch == "recover"
    h.run_for(20.0)
    assert h.branch == "follow waypoint"
    retry = h.robot.active_goal()
    assert retry is not None and retry.goal == wp.goal and retry.goal_id != wp.goal_id
    assert blackboard.read("finished_targets") == ()


def test_kidnap_preempts_a_recovery_round_and_supersedes_it():
    h = Harness()
    h.tick()
    h.robot.finish_active(GoalStatus.FAILED)
    h.run_for(7.0)  # clear, wait: now backing up
    assert h.branch == "recover" and h.status("back up") == "RUNNING"
    backup = h.robot.manoeuvres[-1][2]
    h.robot.lifted = True
    h.tick()
    assert h.branch == "kidnap guard"
    assert backup.status.name == "FAILED", "the running back-up is ended"
    h.robot.lifted = False
    h.run_for(60.0)
    assert "recover" not in h.branches()[h.branches().index("kidnap guard"):], "the old failure is superseded"
