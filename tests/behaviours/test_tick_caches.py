"""What the lean tick skips it still notices: behaviours that reuse last tick's work when their
inputs did not change react at once when they do (gate tracks, the observation queue, the
target)."""
from __future__ import annotations

import math

import py_trees
import pytest

from behaviours import blackboard
from behaviours.gather import GatherObservations
from planning.geometry import Pose2D
from tests.scripted_robot import ScriptedRobot
from tests.support import Harness, config, context, set_bb


def tracks():
    return blackboard.read("gate_tracks")


def node(h: Harness, name: str):
    return next(n for n in h.runner.root.iterate() if n.name == name)


# -- track gates ------------------------------------------------------------------------
def test_gate_tracks_are_the_same_tuple_only_while_nothing_changed():
    h = Harness(config(waypoints={"min_observations": 3}))
    h.robot.integrate_motion = False
    h.tick()
    h.robot.see_gate(3.0, 0.0)
    h.tick()
    first = tracks()
    h.tick()
    assert tracks() is first, "no new sighting, the robot did not move: the same snapshot"
    h.robot.pose = Pose2D(0.5, 0.0, 0.0)
    h.tick()
    moved = tracks()
    assert moved is not first and moved[0].distance == pytest.approx(2.5)
    h.robot.see_gate(3.0, 0.0)
    h.tick()
    assert tracks()[0].observations == 2 and not tracks()[0].confirmed
    h.robot.see_gate(3.0, 0.0)
    h.tick()
    (track,) = tracks()
    assert track.confirmed and track.selectable and track.observations == 3
    assert h.robot.constraints[-1].gates, "confirmed: the planner is told at once"


def test_a_tentative_track_dropped_by_age_leaves_the_snapshot_without_a_new_sighting():
    h = Harness(config(waypoints={"min_observations": 3, "observation_max_age_s": 2.0}))
    h.robot.integrate_motion = False
    h.tick()
    h.robot.see_gate(3.0, 0.0)
    h.tick()
    assert len(tracks()) == 1
    h.run_for(3.0)  # the robot stands still and sees nothing
    assert tracks() == ()
    assert any(e["type"] == "gate_track" and e["event"] == "dropped" for e in h.events)


def test_passing_a_gate_shows_in_the_snapshot_on_that_tick():
    h = Harness(config(view_around={"enabled": False}))
    h.robot.integrate_motion = False
    h.tick()
    h.robot.see_gate(3.0, 0.0)
    h.tick()
    for x in (2.8, 2.9, 3.0, 3.1):
        h.robot.pose = Pose2D(x, 0.0, 0.0)
        h.tick()
        (track,) = tracks()
        assert track.passed == (x >= 3.0)
        assert not track.selectable


def test_the_snapshot_selectable_flag_is_the_trackers_targets_ahead():
    h = Harness()
    h.robot.integrate_motion = False
    h.tick()
    for _ in range(2):
        h.robot.see_gate(4.0, 0.0)
        h.robot.see_gate(6.0, 2.0, direction=math.pi / 2)
        h.robot.see_gate(2.0, -1.5, direction=math.pi)
        h.robot.see_gate(7.0, -1.0, single=True)
    h.tick()
    tracker = node(h, "track gates").tracker
    for x, y, yaw in ((0.0, 0.0, 0.0), (5.0, 0.5, 0.0), (6.0, 3.0, 1.0), (3.0, -3.0, 2.0), (8.0, 0.0, 0.0)):
        h.robot.pose = Pose2D(x, y, yaw)
        h.tick()
        pose = blackboard.read("pose").pose
        assert {t.track_id for t in tracks() if t.selectable} == {t.id for t in tracker.targets_ahead(pose)}


def test_a_kidnap_clears_the_cached_snapshot():
    h = Harness()
    h.tick()
    h.robot.see_gate(3.0, 0.0)
    h.robot.see_gate(3.0, 0.0)
    h.tick()
    assert len(tracks()) == 1
    h.robot.lifted = True
    h.tick(2)
    assert tracks() == ()
    assert h.robot.constraints[-1].gates == () and h.robot.constraints[-1].cones == ()


# -- the observation queue ----------------------------------------------------------------
def _queue(robot: ScriptedRobot, **waypoints):
    cfg = config(waypoints=waypoints) if waypoints else config()
    return GatherObservations(context(robot, cfg)), cfg


def test_the_queue_drops_old_observations_without_a_new_one():
    robot = ScriptedRobot()
    gather, cfg = _queue(robot, observation_max_age_s=1.0)
    robot.see_gate(3.0, 0.0)
    gather.tick_once()
    kept = blackboard.read("observations")
    assert len(kept) == 1
    robot.advance(0.5)
    gather.tick_once()
    assert blackboard.read("observations") is kept, "unchanged: not written again"
    robot.advance(0.6)
    gather.tick_once()
    assert blackboard.read("observations") == ()


def test_the_queue_is_emptied_by_a_clear_request_without_a_new_observation():
    robot = ScriptedRobot()
    gather, _ = _queue(robot)
    robot.see_gate(3.0, 0.0)
    gather.tick_once()
    robot.advance(0.1)
    gather.tick_once()
    assert len(blackboard.read("observations")) == 1
    set_bb(observation_clear_request=robot.now())
    robot.advance(0.1)
    gather.tick_once()
    assert blackboard.read("observations") == ()
    robot.see_gate(4.0, 0.0)
    gather.tick_once()
    assert [o.target.x for o in blackboard.read("observations")] == [4.0]


# -- the target follows its track ---------------------------------------------------------
def test_the_target_is_kept_while_its_track_stands_and_follows_it_when_it_moves():
    h = Harness()
    h.robot.integrate_motion = False
    h.tick()
    h.robot.see_gate(4.0, 0.0)
    h.robot.see_gate(4.0, 0.0)
    h.tick()
    target = blackboard.read("current_target")
    h.tick()
    assert blackboard.read("current_target") is target
    for _ in range(3):  # the estimate moves on towards 4.55 m
        h.robot.see_gate(4.55, 0.0)
        h.tick()
    moved = blackboard.read("current_target")
    assert moved.target_id == target.target_id and moved.point.x > target.point.x + 0.25
    assert h.robot.active_goal().goal.x > target.goal.x + 0.25 - 1e-9, "the moved target's goal is sent again"


# -- checked blackboard access --------------------------------------------------------------
def test_cheap_reads_are_still_checked_and_still_py_trees_reads():
    blackboard.reset()
    bb = blackboard.attach("MissionRunner", reads=("lost",), writes=("mission_phase",))
    assert bb.lost is False and bb.mission_phase == ""
    bb.mission_phase = "final goal"
    assert bb.mission_phase == "final goal" == blackboard.read("mission_phase")
    with pytest.raises(AttributeError):
        bb.kidnapped  # not registered
    with pytest.raises(AttributeError):
        bb.lost = True  # READ only
    py_trees.blackboard.Blackboard.unset(f"{blackboard.NAMESPACE}/lost")
    with pytest.raises(KeyError):
        bb.lost  # registered, not there
    set_bb(lost=True)
    py_trees.blackboard.Blackboard.enable_activity_stream()
    try:
        assert bb.lost is True
        kinds = [(a.key, a.activity_type) for a in py_trees.blackboard.Blackboard.activity_stream.data]
        assert (f"{blackboard.NAMESPACE}/lost", py_trees.blackboard.ActivityType.READ.value) in kinds
    finally:
        py_trees.blackboard.Blackboard.disable_activity_stream()
