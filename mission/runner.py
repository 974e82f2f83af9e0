"""Ticking the mission tree on a backend, and what runners show and log of it.

:class:`MissionRunner` is what every runner (simulator loop, ROS timer) drives: one
``tick()`` per tree period on the backend clock. It owns ``mission_phase`` on the
blackboard, turns the root's status into the mission outcome, renders the live text view
of the tree state, and builds the per-tick record that run folders log (``ticks.jsonl``).
An exception inside a tick is logged, the base is stopped, and the mission goes on; too
many in a row end it with reason ``error``.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from enum import Enum
from typing import Any, Optional

import py_trees
from py_trees.common import Status

from behaviours.base import EventSink, ignore_event
from behaviours.fusion import Fusion
from behaviours import blackboard
from behaviours.config import MissionConfig
from behaviours.robot import Robot
from trees.mission_tree import active_branch, branch_node, build_tree

log = logging.getLogger("cone_mission.runner")


class Reason(str, Enum):
    """Why a run ended (summary.json's ``reason``; the value is what is written)."""

    RUNNING = ""                        # not ended yet
    GOAL_REACHED = "goal_reached"
    TIME_LIMIT = "time_limit"
    NO_LEGAL_PATH = "no_legal_path"
    LOCALIZATION_LOST = "localization_lost"
    COLLISION_STOP = "collision_stop"
    STOPPED = "stopped"                 # a stop_when predicate ended an experiment
    INTERRUPTED = "interrupted"         # SIGINT / SIGTERM: the run stopped cleanly, its record complete
    ERROR = "error"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class Outcome:
    """How the mission stands: ``done`` once the root returned SUCCESS or FAILURE."""

    done: bool
    success: bool
    reason: Reason  # RUNNING while running; then GOAL_REACHED, NO_LEGAL_PATH, LOCALIZATION_LOST or ERROR


_RUNNING = Outcome(False, False, Reason.RUNNING)


class MissionRunner:
    """The mission tree over one robot backend."""

    MAX_CONSECUTIVE_ERRORS = 10

    def __init__(self, config: MissionConfig, robot: Robot, emit: EventSink = ignore_event,
                 fuse: Optional[Fusion] = None, snapshot: bool = True, grid: Any = None,
                 namespace: str = blackboard.NAMESPACE):
        """``snapshot``: keep py_trees' SnapshotVisitor so that :meth:`tree_text` can mark the
        ticked path (it costs about a third of a tick; fast batch runs switch it off).
        ``grid``: the static map, for the gate tracker's map checks (None: none).
        ``namespace``: the tree's blackboard namespace (one runner per namespace at a time)."""
        self.config = config
        self.robot = robot
        self.emit = emit
        self.namespace = namespace
        self.tree = build_tree(config, robot, emit, fuse, grid, namespace)
        self.root = self.tree.root
        self._priorities = branch_node(self.root, "priorities")
        self._nodes = list(self.root.iterate())
        self.snapshot: Optional[py_trees.visitors.SnapshotVisitor] = None
        if snapshot:
            self.snapshot = py_trees.visitors.SnapshotVisitor()
            self.tree.visitors.append(self.snapshot)
        self._phase = blackboard.attach("MissionRunner", writes=("mission_phase",), namespace=namespace)
        self.ticks = 0
        self.errors = 0
        self._consecutive_errors = 0
        self._outcome = _RUNNING
        self._ended = False  # mission_end emitted
        self.last_phase = ""
        self.phase_changed = False
        self.tick_time = float("nan")

    @property
    def period(self) -> float:
        """Tick period on the backend clock (s)."""
        return 1.0 / self.config.tick_rate_hz

    def tick(self) -> Outcome:
        """Tick the tree once; returns the outcome after it."""
        if self._outcome.done:
            return self._outcome
        self.ticks += 1
        self.tick_time = self.robot.now()
        try:
            self._tick_tree()
            self._consecutive_errors = 0
        except Exception as err:  # nothing crashes the mission: log, stop, go on
            self.errors += 1
            self._consecutive_errors += 1
            log.exception("tick %d failed", self.ticks)
            self.emit({"t": self.robot.now(), "type": "error", "where": "tick", "error": repr(err)})
            try:
                self.robot.stop()
            except Exception:
                log.exception("stop after a failed tick failed")
            if self._consecutive_errors >= self.MAX_CONSECUTIVE_ERRORS:
                self._outcome = Outcome(True, False, Reason.ERROR)
            return self._outcome
        phase = active_branch(self.root, self._priorities)
        self.phase_changed = phase != self.last_phase
        if self.phase_changed:
            self.emit({"t": self.robot.now(), "type": "branch", "branch": phase, "previous": self.last_phase})
            self.last_phase = phase
        self._phase.mission_phase = phase
        self._outcome = self._read_outcome()
        if self._outcome.done:
            self.robot.stop()
            self._emit_end(self._outcome.success, self._outcome.reason)
        return self._outcome

    def end(self, reason: Reason) -> None:
        """The run ended outside the tree (the time limit, a contact, a signal, an experiment's
        stop): the ``mission_end`` event with ``success`` False, unless the tree ended it first."""
        self._emit_end(False, Reason(reason))

    def _emit_end(self, success: bool, reason: Reason) -> None:
        if self._ended:
            return
        self._ended = True
        self.emit({"t": self.robot.now(), "type": "mission_end", "success": success, "reason": reason.value})

    def _tick_tree(self) -> None:
        """``tree.tick()``; without visitors or tick handlers the root alone is ticked (what
        ``tree.tick()`` then does, without its two walks over every node for visitors)."""
        tree = self.tree
        if tree.visitors or tree.pre_tick_handlers or tree.post_tick_handlers:
            tree.tick()
        else:
            self.root.tick_once()
            tree.count += 1

    def _read_outcome(self) -> Outcome:
        status = self.root.status
        if status == Status.SUCCESS:
            return Outcome(True, True, Reason.GOAL_REACHED)
        if status == Status.FAILURE:
            if blackboard.read("relocalization_failed", self.namespace):
                return Outcome(True, False, Reason.LOCALIZATION_LOST)
            if blackboard.read("final_goal_failed", self.namespace):
                return Outcome(True, False, Reason.NO_LEGAL_PATH)
            return Outcome(True, False, Reason.ERROR)
        return _RUNNING

    @property
    def outcome(self) -> Outcome:
        return self._outcome

    # -- views ------------------------------------------------------------------------
    def tree_text(self, unicode: bool = True) -> str:
        """The tree with each node's status on the last tick; the ticked (active) path is
        marked as py_trees' display marks visited nodes."""
        marks = {}
        if self.snapshot is not None:
            marks = {"visited": self.snapshot.visited, "previously_visited": self.snapshot.previously_visited}
        render = py_trees.display.unicode_tree if unicode else py_trees.display.ascii_tree
        return render(self.root, show_status=True, **marks)

    def tick_record(self) -> dict[str, Any]:
        """One line of ``ticks.jsonl``: tick, time, every node's status, key blackboard values."""
        return {
            "t": round(self.tick_time, 4),
            "tick": self.ticks,
            "active_branch": self.last_phase,
            "status": {node.name: node.status.name for node in self._nodes},
            "blackboard": blackboard_summary(self.namespace),
        }


def _num(x: float, digits: int = 3) -> Optional[float]:
    return round(x, digits) if math.isfinite(x) else None


def blackboard_summary(namespace: str = blackboard.NAMESPACE) -> dict[str, Any]:
    """The key blackboard values of the tree in ``namespace``, JSON-ready (map frame, m, rad)."""
    def read(key: str) -> Any:
        return blackboard.read(key, namespace)

    pose = read("pose")
    target = read("current_target")
    finished = read("finished_targets")
    return {
        "pose": None if pose is None else [_num(pose.pose.x), _num(pose.pose.y), _num(pose.pose.yaw)],
        "localization_health": _num(read("localization_health")),
        "lost": read("lost"),
        "kidnapped": read("kidnapped"),
        "relocalization_needed": read("relocalization_needed"),
        "observations": len(read("observations")),
        "current_target": None if target is None else {
            "id": target.target_id, "x": _num(target.point.x), "y": _num(target.point.y)},
        "reached": sum(f.outcome == "reached" for f in finished),
        "failed": sum(f.outcome == "failed" for f in finished),
        "known_cones": len(read("known_cones")),
        "gate_tracks": _tracks_summary(read("gate_tracks")),
        "mission_phase": read("mission_phase"),
        "recovery_rounds": read("recovery_rounds"),
    }


def _tracks_summary(tracks) -> dict[str, int]:
    """Counts of the gate tracks: all, confirmed, passed, selectable (targets ahead)."""
    return {"tracks": len(tracks), "confirmed": sum(t.confirmed for t in tracks),
            "passed": sum(t.passed for t in tracks), "selectable": sum(t.selectable for t in tracks)}
