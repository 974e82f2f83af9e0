"""Helpers for behaviour and tree tests: a harness that advances the scripted backend's clock
and ticks, and direct blackboard access for setting up a behaviour's inputs."""
from __future__ import annotations

import dataclasses
from typing import Any

import py_trees

from behaviours.base import MissionContext
from behaviours import blackboard
from behaviours.config import MissionConfig
from mission.runner import MissionRunner
from planning.geometry import Pose2D
from tests.scripted_robot import ScriptedRobot

GOAL = Pose2D(20.0, 0.0, 0.0)


def config(**sections: Any) -> MissionConfig:
    """A config with start (0, 0), goal (20, 0) and section overrides: config(waypoints={...})."""
    base = MissionConfig(start=Pose2D(0.0, 0.0, 0.0), goal=GOAL)
    changes = {}
    for name, values in sections.items():
        current = getattr(base, name)
        changes[name] = dataclasses.replace(current, **values) if dataclasses.is_dataclass(current) else values
    return dataclasses.replace(base, **changes)


def set_bb(**values: Any) -> None:
    """Write blackboard keys directly (tests only; behaviours go through their clients)."""
    for key, value in values.items():
        assert key in blackboard.KEYS, key
        py_trees.blackboard.Blackboard.set(f"{blackboard.NAMESPACE}/{key}", value)


def context(robot: ScriptedRobot, cfg: MissionConfig | None = None, events: list | None = None) -> MissionContext:
    blackboard.reset()
    sink = events.append if events is not None else (lambda e: None)
    return MissionContext(robot=robot, config=cfg or config(), emit=sink)


def tick_behaviour(behaviour: py_trees.behaviour.Behaviour, robot: ScriptedRobot, dt: float = 0.1,
                   n: int = 1) -> py_trees.common.Status:
    for _ in range(n):
        robot.advance(dt)
        behaviour.tick_once()
    return behaviour.status


class Harness:
    """The whole mission tree over a scripted robot, ticked at the config's rate."""

    def __init__(self, cfg: MissionConfig | None = None, robot: ScriptedRobot | None = None):
        self.robot = robot or ScriptedRobot()
        self.cfg = cfg or config()
        self.events: list[dict] = []
        self.runner = MissionRunner(self.cfg, self.robot, emit=self.events.append)
        self.dt = self.runner.period

    def tick(self, n: int = 1):
        for _ in range(n):
            self.runner.tick()
            if self.runner.outcome.done:
                break
            self.robot.advance(self.dt)
        return self.runner.outcome

    def run_for(self, seconds: float):
        return self.tick(int(round(seconds / self.dt)))

    @property
    def branch(self) -> str:
        return self.runner.last_phase

    def branches(self) -> list[str]:
        return [e["branch"] for e in self.events if e["type"] == "branch"]

    def status(self, name: str) -> str:
        from trees.mission_tree import branch_node
        return branch_node(self.runner.root, name).status.name
