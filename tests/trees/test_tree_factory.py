"""The tree factory's blackboard side effects stay in the tree's namespace, and the tree can be
built and drawn over the empty-world port."""
from __future__ import annotations

import py_trees
import pytest
from py_trees.common import Status

from behaviours import blackboard
from behaviours.robot import NullRobot, Robot
from mission.commands.tree import DISPLAY_NAMESPACE, build_for_display
from mission.runner import MissionRunner
from tests.scripted_robot import ScriptedRobot
from tests.support import config
from trees.mission_tree import build_root


def _run(runner: MissionRunner, robot: ScriptedRobot, ticks: int) -> None:
    for _ in range(ticks):
        robot.advance(runner.period)
        runner.tick()


def test_trees_in_distinct_namespaces_do_not_interfere():
    lifted, calm = ScriptedRobot(), ScriptedRobot()
    a = MissionRunner(config(), lifted, namespace="/mission_a")
    b = MissionRunner(config(), calm, namespace="/mission_b")
    lifted.lifted = True
    _run(a, lifted, 3)
    _run(b, calm, 3)
    assert blackboard.read("kidnapped", "/mission_a") is True
    assert blackboard.read("kidnapped", "/mission_b") is False
    assert a.last_phase == "kidnap guard"
    assert b.last_phase == "final goal"
    assert blackboard.type_errors("/mission_a") == [] and blackboard.type_errors("/mission_b") == []
    # a third tree, built later, resets only its own namespace
    MissionRunner(config(), ScriptedRobot(), namespace="/mission_c")
    assert blackboard.read("kidnapped", "/mission_a") is True
    _run(a, lifted, 1)
    assert a.last_phase == "kidnap guard"


def test_building_again_in_a_namespace_replaces_its_tree_and_nothing_else():
    py_trees.blackboard.Blackboard.set("/elsewhere/value", 42)
    robot = ScriptedRobot()
    runner = MissionRunner(config(), robot)
    robot.lifted = True
    _run(runner, robot, 3)
    assert blackboard.read("relocalization_request") > float("-inf")
    MissionRunner(config(), ScriptedRobot())  # the same (default) namespace: a fresh mission
    assert blackboard.read("relocalization_request") == float("-inf")
    assert blackboard.read("kidnapped") is False
    assert py_trees.blackboard.Blackboard.get("/elsewhere/value") == 42


def test_a_second_writer_in_one_namespace_is_refused_until_its_reset():
    build_root(config(), NullRobot(), namespace="/mission_w")
    with pytest.raises(blackboard.SchemaError, match="already has a writer"):
        blackboard.attach("SelectWaypoint", writes=("current_target",), namespace="/mission_w")
    # the same writer in another namespace is another tree's: accepted
    blackboard.attach("SelectWaypoint", writes=("current_target",), namespace="/mission_w2")
    blackboard.reset("/mission_w")
    blackboard.attach("SelectWaypoint", writes=("current_target",), namespace="/mission_w")


def test_the_null_robot_is_a_port_and_a_mission_over_it_ends_cleanly():
    robot = NullRobot()
    assert isinstance(robot, Robot)
    assert robot.clear_local_costmap().done and robot.goal_state(robot.navigate_to(config().goal)).status.done
    runner = MissionRunner(config(), robot, namespace="/mission_null")
    outcomes = [runner.tick() for _ in range(20)]
    assert runner.errors == 0
    assert outcomes[-1].done and outcomes[-1].reason == "no_legal_path"
    assert runner.root.status == Status.FAILURE
    assert not outcomes[0].done, "the first unknown goal is retried"


def test_drawing_the_tree_leaves_the_mission_namespace_alone():
    robot = ScriptedRobot()
    runner = MissionRunner(config(), robot)
    robot.lifted = True
    _run(runner, robot, 2)
    root = build_for_display(config())
    assert blackboard.read("kidnapped") is True
    assert blackboard.read("kidnapped", DISPLAY_NAMESPACE) is False
    assert [n.name for n in root.iterate()] == [n.name for n in runner.root.iterate()]
