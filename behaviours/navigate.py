"""Navigation behaviours over the port's NavigateToPose semantics.

Goals are tracked by id: a re-sent goal supersedes the old one, whose result is ignored.
A behaviour that sent a goal cancels it in ``terminate()`` when it is preempted.
"""
from __future__ import annotations

from typing import Optional

from py_trees.common import Status

from behaviours.base import MissionBehaviour, MissionContext
from behaviours.blackboard import FinishedTarget, Target
from behaviours.robot import GoalStatus
from planning.geometry import Pose2D


class _GoalKeeper(MissionBehaviour):
    """Holds the id of the one goal this behaviour owns and cancels it when preempted."""

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self.goal_id: Optional[int] = None
        self.goal: Optional[Pose2D] = None

    def send(self, goal: Pose2D, why: str) -> None:
        self.goal = goal
        self.goal_id = self.robot.navigate_to(goal)
        self.context.event("goal_requested", by=self.name, goal_id=self.goal_id, why=why,
                           x=round(goal.x, 3), y=round(goal.y, 3), yaw=round(goal.yaw, 3))

    def cancel(self) -> None:
        if self.goal_id is not None and not self.robot.goal_state(self.goal_id).status.done:
            self.robot.cancel_goal(self.goal_id)
            self.context.event("goal_cancel", by=self.name, goal_id=self.goal_id)
        self.goal_id = None

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            self.cancel()
        self.goal_id = None


class NavigateToWaypoint(_GoalKeeper):
    """navigate to waypoint -- drive through ``current_target``.

    The goal is re-sent only when the target moves more than ``resend_distance_m``. FAILURE
    when Nav2 fails, or when the distance to the goal (Nav2's distance remaining, else the
    straight line) has not shrunk by ``progress_min_m`` for ``no_progress_timeout_s`` of
    backend time: a far gate that is being approached never times out. The finished target
    is recorded (reached or failed) and never targeted again.

    Blackboard:
        reads: ``current_target``, ``pose``
        writes: ``finished_targets``
    """

    NAME = "navigate to waypoint"
    READS = ("current_target", "pose")
    WRITES = ("finished_targets",)

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self.target: Optional[Target] = None
        self.best_distance = float("inf")
        self.last_progress = 0.0

    def initialise(self) -> None:
        self.target = self.bb.current_target
        self.best_distance = float("inf")
        self.last_progress = self.now()
        if self.target is not None:
            self.send(self.target.goal, "new target")

    def _finish(self, outcome: str) -> None:
        assert self.target is not None
        record = FinishedTarget(self.target.target_id, self.target.point, outcome, self.now())
        self.bb.finished_targets = tuple(self.bb.finished_targets) + (record,)
        self.context.event("waypoint_" + outcome, target_id=self.target.target_id,
                           x=round(self.target.point.x, 3), y=round(self.target.point.y, 3))

    def _distance(self, remaining: Optional[float]) -> Optional[float]:
        if remaining is not None:
            return remaining
        pose = self.bb.pose
        if pose is None or self.goal is None:
            return None
        return pose.pose.distance_to(self.goal)

    def update(self) -> Status:
        cfg = self.config.waypoints
        now = self.now()
        latest = self.bb.current_target
        if self.target is None or self.goal_id is None:
            return Status.FAILURE
        if latest is not None and latest.target_id == self.target.target_id:
            moved = latest.goal.distance_to(self.goal) if self.goal is not None else float("inf")
            self.target = latest
            if moved > cfg.resend_distance_m:
                self.send(latest.goal, f"target moved {moved:.2f} m")
        state = self.robot.goal_state(self.goal_id)
        if state.status is GoalStatus.SUCCEEDED:
            self._finish("reached")
            return Status.SUCCESS
        if state.status in (GoalStatus.FAILED, GoalStatus.CANCELED, GoalStatus.UNKNOWN):
            self.feedback_message = f"navigation {state.status.value}"
            self._finish("failed")
            return Status.FAILURE
        distance = self._distance(state.distance_remaining)
        if distance is not None and distance < self.best_distance - cfg.progress_min_m:
            self.best_distance = distance
            self.last_progress = now
        if now - self.last_progress >= cfg.no_progress_timeout_s:
            self.feedback_message = f"no progress for {cfg.no_progress_timeout_s:.0f} s"
            self.cancel()
            self._finish("failed")
            return Status.FAILURE
        self.feedback_message = (f"target {self.target.target_id}: "
                                 f"{'?' if distance is None else f'{distance:.2f}'} m to go")
        return Status.RUNNING


class NavigateToFinalGoal(_GoalKeeper):
    """navigate to final goal -- SUCCESS when Nav2 reaches ``goal``.

    A failed goal is re-sent up to ``final_goal.max_attempts`` times; then FAILURE and
    ``final_goal_failed`` (the mission ends with reason ``no_legal_path``).

    Blackboard:
        reads: ``goal``
        writes: ``final_goal_failed``
    """

    NAME = "navigate to final goal"
    READS = ("goal",)
    WRITES = ("final_goal_failed",)

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self.failures = 0

    def initialise(self) -> None:
        self.send(self.bb.goal, "final goal")

    def update(self) -> Status:
        if self.goal_id is None:
            return Status.FAILURE
        state = self.robot.goal_state(self.goal_id)
        if state.status is GoalStatus.SUCCEEDED:
            self.context.event("final_goal_reached")
            return Status.SUCCESS
        if state.status.done:
            self.failures += 1
            self.context.event("final_goal_attempt_failed", attempt=self.failures, status=state.status.value)
            if self.failures >= self.config.final_goal.max_attempts:
                self.bb.final_goal_failed = True
                self.feedback_message = f"gave up after {self.failures} failed attempts"
                return Status.FAILURE
            self.send(self.bb.goal, f"retry {self.failures}")
            return Status.RUNNING
        remaining = state.distance_remaining
        self.feedback_message = f"{'?' if remaining is None else f'{remaining:.2f}'} m to the goal"
        return Status.RUNNING
