"""The follow-waypoint branch over gate tracks (``waypoints.fusion: tracks``, the default).

A track is a target only once confirmed; the target is the nearest confirmed, legal, not
passed gate ahead; a passed gate is never targeted again; a gate seen from its exit side is
never a target but reaches the planner as a one-way door; a kidnap clears the tracks.
Scripted backend on its own clock; the estimated pose is the scripted pose.
"""
from __future__ import annotations

import math

import pytest

from behaviours import blackboard
from behaviours.config import ConfigError, load_config
from behaviours.robot import GoalStatus
from planning.geometry import Pose2D
from tests.support import Harness, config


def tracks():
    return blackboard.read("gate_tracks")


def drive_to(h: Harness, x: float, y: float = 0.0, step: float = 0.1) -> None:
    """Move the scripted (estimated) pose in a straight line along +x, one tick per step."""
    while h.robot.pose.x < x - 1e-9:
        h.robot.pose = Pose2D(min(x, h.robot.pose.x + step), y, 0.0)
        h.tick()


def test_tracks_is_the_default_fusion_and_replaces_share_known_cones():
    h = Harness()
    names = [n.name for n in h.runner.root.iterate()]
    assert h.cfg.waypoints.fusion == "tracks"
    assert "track gates" in names and "share known cones" not in names
    seed = Harness(config(waypoints={"fusion": "seed"}))
    names = [n.name for n in seed.runner.root.iterate()]
    assert "share known cones" in names and "track gates" not in names


def test_a_track_is_targeted_only_once_confirmed():
    h = Harness(config(waypoints={"min_observations": 3}))
    h.tick()
    for k in range(2):
        h.robot.see_gate(3.0, 0.0)
        h.tick()
        assert h.branch == "final goal", f"{k + 1} observation(s): not yet confirmed"
    (track,) = tracks()
    assert not track.confirmed and not track.selectable
    assert h.robot.constraints == [] or not h.robot.constraints[-1].gates, "tentative: no constraint yet"
    h.robot.see_gate(3.05, 0.0)
    h.tick()
    assert h.branch == "follow waypoint"
    (track,) = tracks()
    assert track.confirmed and track.observations == 3
    target = blackboard.read("current_target")
    assert target.target_id == track.track_id
    assert target.point.x == pytest.approx(track.point.x) and 3.0 < target.point.x < 3.05
    goal = h.robot.active_goal().goal
    assert goal.x == pytest.approx(target.point.x + h.cfg.waypoints.goal_beyond_gate_m)
    assert goal.yaw == pytest.approx(0.0, abs=1e-9)
    assert any(e["type"] == "gate_track" and e["event"] == "confirmed" for e in h.events)


def test_the_nearest_confirmed_gate_ahead_is_the_target():
    h = Harness()
    h.tick()
    for _ in range(2):
        h.robot.see_gate(8.0, 0.0)
        h.robot.see_gate(4.0, 1.0)
        h.robot.see_gate(6.0, -1.0)
    h.tick()
    assert h.branch == "follow waypoint"
    assert blackboard.read("current_target").point.x == pytest.approx(4.0)
    assert [t.point.x for t in tracks() if t.selectable] == pytest.approx([8.0, 4.0, 6.0])  # by id


def test_a_passed_gate_is_never_targeted_again():
    h = Harness(config(view_around={"enabled": False}))
    h.tick()
    h.robot.see_gate(3.0, 0.0)  # one sighting: tentative, the robot keeps to the final goal
    h.tick()
    h.robot.integrate_motion = False
    drive_to(h, 3.5)  # ... and drives through the gate on the way
    (track,) = tracks()
    assert track.passed
    assert [e["id"] for e in h.events if e["type"] == "gate_track" and e["event"] == "passed"] == [track.track_id]
    # back on its entry side (a detour), the camera sees it again: confirmed, still passed
    h.robot.pose = Pose2D(1.0, 0.0, 0.0)
    h.tick()  # a jump of the estimate (> 1 m) passes nothing
    for _ in range(4):
        h.robot.see_gate(3.0, 0.0)
        h.tick()
    (track,) = tracks()
    assert track.confirmed and track.passed and not track.selectable
    assert h.branch == "final goal"
    assert blackboard.read("current_target") is None
    assert not blackboard.read("finished_targets"), "never a target: excluded because passed"
    # it still constrains the path
    assert h.robot.constraints[-1].gates


def test_the_target_is_passed_then_reached_and_never_chosen_again():
    h = Harness(config(view_around={"enabled": False}))
    h.tick()
    h.robot.see_gate(3.0, 0.0)
    h.robot.see_gate(3.0, 0.0)
    h.tick()
    assert h.branch == "follow waypoint"
    target = blackboard.read("current_target")
    h.robot.integrate_motion = False
    drive_to(h, 3.3)
    assert tracks()[0].passed
    assert h.branch == "follow waypoint", "a passed target is pursued until its goal ends"
    assert blackboard.read("current_target").target_id == target.target_id
    h.robot.finish_active(GoalStatus.SUCCEEDED)
    h.tick(2)
    assert [f.target_id for f in blackboard.read("finished_targets")] == [target.target_id]
    assert h.branch == "final goal"
    h.robot.see_gate(3.1, 0.1)
    h.robot.see_gate(3.1, 0.1)
    h.tick()
    assert h.branch == "final goal"


def test_a_reversed_gate_is_never_a_target_but_a_one_way_door_for_the_planner():
    h = Harness()
    h.tick()
    for _ in range(5):  # legal heading -x: the robot at (0, 0) sees it from its exit side
        h.robot.see_gate(3.0, 0.0, direction=math.pi, reversed_=True)
        h.tick()
    (track,) = tracks()
    assert track.confirmed and track.legal and not track.passed and not track.selectable
    assert abs(abs(track.direction) - math.pi) < 1e-6
    assert h.branch == "final goal"
    assert blackboard.read("current_target") is None
    gates = h.robot.constraints[-1].gates
    assert len(gates) == 1 and abs(abs(gates[0].direction) - math.pi) < 1e-6
    assert {c.colour for c in h.robot.constraints[-1].cones} == {"red", "yellow"}
    # a legal gate beyond it is still a target
    h.robot.see_gate(6.0, 0.0)
    h.robot.see_gate(6.0, 0.0)
    h.tick()
    assert h.branch == "follow waypoint"
    assert blackboard.read("current_target").point.x == pytest.approx(6.0)


def test_a_single_cone_is_a_target_and_its_real_cone_a_constraint():
    h = Harness()
    h.tick()
    h.robot.see_gate(3.0, 0.0, single=True)
    h.robot.see_gate(3.0, 0.0, single=True)
    h.tick()
    assert h.branch == "follow waypoint"
    target = blackboard.read("current_target")
    assert target.single_cone
    last = h.robot.constraints[-1]
    assert [c.colour for c in last.cones] == ["red"] and not last.gates


def test_a_kidnap_clears_the_tracks_and_sightings_while_lost_are_ignored():
    h = Harness()
    h.tick()
    h.robot.see_gate(3.0, 0.0)
    h.robot.see_gate(3.0, 0.0)
    h.tick()
    assert h.branch == "follow waypoint" and len(tracks()) == 1
    h.robot.lifted = True
    h.tick(2)
    assert tracks() == ()
    cleared = [e for e in h.events if e["type"] == "gate_track" and e["event"] == "cleared"]
    assert len(cleared) == 1 and cleared[0]["dropped"] == 1
    h.robot.see_gate(5.0, 0.0)  # seen while lifted
    h.tick()
    h.robot.lifted = False
    h.tick(2)
    assert h.branch == "relocalize"
    h.robot.see_gate(5.0, 0.0)  # seen while relocalizing: placed with a pose not to be trusted
    h.robot.see_gate(5.0, 0.0)
    h.tick(2)
    assert tracks() == ()
    h.run_for(12.0)
    assert h.branch == "final goal"
    assert tracks() == ()
    assert blackboard.read("current_target") is None
    assert h.robot.constraints[-1].gates == () and h.robot.constraints[-1].cones == ()
    h.robot.see_gate(5.0, 0.0)  # localized again: new tracks
    h.robot.see_gate(5.0, 0.0)
    h.tick()
    assert h.branch == "follow waypoint"
    assert blackboard.read("current_target").point.x == pytest.approx(5.0)


def test_gates_passed_before_a_kidnap_stay_passed_after_it():
    h = Harness(config(view_around={"enabled": False}))
    h.tick()
    h.robot.integrate_motion = False
    h.robot.see_gate(3.0, 0.0)
    h.robot.see_gate(3.0, 0.0)
    h.tick()
    drive_to(h, 3.5)
    h.robot.finish_active(GoalStatus.SUCCEEDED)
    h.tick()
    h.robot.see_gate(6.0, 0.0)  # a second gate, confirmed, not passed
    h.robot.see_gate(6.0, 0.0)
    h.tick()
    assert h.branch == "follow waypoint"
    h.robot.lifted = True
    h.tick(2)
    (kept,) = tracks()
    assert kept.passed and kept.point.x == pytest.approx(3.0)
    assert h.robot.constraints[-1].gates, "the passed gate still constrains the path"


def test_a_silent_kidnap_forgets_passings_judged_with_the_wrong_pose():
    h = Harness(config(view_around={"enabled": False}, waypoints={"track_silent_rewind_s": 5.0}))
    h.tick()
    h.robot.integrate_motion = False
    h.robot.see_gate(3.0, 0.0)
    h.robot.see_gate(3.0, 0.0)
    h.tick()
    drive_to(h, 3.5)  # passed at ~ t = 3.1 s
    h.robot.finish_active(GoalStatus.SUCCEEDED)
    h.robot.see_gate(8.0, 0.0)
    h.robot.see_gate(8.0, 0.0)
    h.tick()
    h.run_for(10.0)
    drive_to(h, 8.5)  # passed at ~ t = 15 s, shortly before the loss is noticed
    assert all(t.passed for t in tracks()) and len(tracks()) == 2
    h.robot.localized = False
    h.tick(2)
    (kept,) = tracks()
    assert kept.point.x == pytest.approx(3.0) and kept.passed


def test_fusion_is_read_from_the_mission_yaml_and_checked(tmp_path):
    good = tmp_path / "m.yaml"
    good.write_text("start: [0, 0, 0]\ngoal: [1, 1, 0]\nwaypoints:\n  fusion: seed\n")
    assert load_config(good).waypoints.fusion == "seed"
    bad = tmp_path / "bad.yaml"
    bad.write_text("start: [0, 0, 0]\ngoal: [1, 1, 0]\nwaypoints:\n  fusion: average\n")
    with pytest.raises(ConfigError) as err:
        load_config(bad)
    assert "waypoints.fusion" in err.value.one_line() and ":4:" in err.value.one_line()
    with pytest.raises(ValueError, match="waypoints.fusion"):
        Harness(config(waypoints={"fusion": "average"}))
