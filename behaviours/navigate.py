"""Navigation behaviours over the port's NavigateToPose semantics: waypoints, the final goal and the
return to where a relocalization began.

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

    The goal is re-sent only when the target moves more than ``resend_distance_m``. An
    attempt fails when Nav2 fails (no path, no progress), or when the distance to the goal
    (Nav2's distance remaining, else the straight line) has not shrunk by ``progress_min_m``
    for ``no_progress_timeout_s`` of backend time: a far gate that is being approached never
    times out. A failed attempt asks for a recovery round (``waypoint_failed_at``; RUNNING until
    the recovery branch takes over) up to ``recovery.waypoint_rounds`` times per target (an
    attempt that got ``recovery.progress_reset_m`` closer resets the count); then FAILURE. The
    finished target is recorded (reached or failed) and never targeted again.

    Blackboard:
        reads: ``current_target``, ``pose``
        writes: ``finished_targets``, ``waypoint_failed_at``
    """

    NAME = "navigate to waypoint"
    READS = ("current_target", "pose")
    WRITES = ("finished_targets", "waypoint_failed_at")

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self.target: Optional[Target] = None
        self.best_distance = float("inf")
        self.first_distance: Optional[float] = None
        self.last_progress = 0.0
        self.rounds: dict[int, int] = {}  # target_id -> recovery rounds asked for
        self.awaiting_recovery = False

    def initialise(self) -> None:
        self.target = self.bb.current_target
        self.best_distance = float("inf")
        self.first_distance = None
        self.last_progress = self.now()
        self.awaiting_recovery = False
        if self.target is not None:
            self.send(self.target.goal, "new target" if self.target.target_id not in self.rounds else "retry")

    def _fail_attempt(self, why: str) -> Status:
        """A failed attempt: ask for a recovery round while rounds are left, else give up."""
        assert self.target is not None
        cfg = self.config.recovery
        tid = self.target.target_id
        if self.first_distance is not None and self.first_distance - self.best_distance >= cfg.progress_reset_m:
            self.rounds[tid] = 0
        used = self.rounds.get(tid, 0)
        if cfg.enabled and used < cfg.waypoint_rounds:
            self.rounds[tid] = used + 1
            self.bb.waypoint_failed_at = self.now()
            self.awaiting_recovery = True
            self.feedback_message = f"{why}: recovery round {used + 1}/{cfg.waypoint_rounds}"
            self.context.event("waypoint_attempt_failed", target_id=tid, why=why, round=used + 1)
            return Status.RUNNING
        self.feedback_message = why
        self._finish("failed")
        return Status.FAILURE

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
        if self.awaiting_recovery:
            return Status.RUNNING
        if latest is not None and latest is not self.target and latest.target_id == self.target.target_id:
            # (the same Target as last tick has not moved since it was last judged)
            moved = latest.goal.distance_to(self.goal) if self.goal is not None else float("inf")
            self.target = latest
            if moved > cfg.resend_distance_m:
                self.send(latest.goal, f"target moved {moved:.2f} m")
        state = self.robot.goal_state(self.goal_id)
        if state.status is GoalStatus.SUCCEEDED:
            self._finish("reached")
            return Status.SUCCESS
        if state.status is GoalStatus.FAILED:
            return self._fail_attempt("navigation failed")
        if state.status in (GoalStatus.CANCELED, GoalStatus.UNKNOWN):
            self.feedback_message = f"navigation {state.status.value}"
            self._finish("failed")
            return Status.FAILURE
        distance = self._distance(state.distance_remaining)
        if distance is not None and self.first_distance is None:
            self.first_distance = distance
        if distance is not None and distance < self.best_distance - cfg.progress_min_m:
            self.best_distance = distance
            self.last_progress = now
        if now - self.last_progress >= cfg.no_progress_timeout_s:
            self.cancel()
            return self._fail_attempt(f"no progress for {cfg.no_progress_timeout_s:.0f} s")
        self.feedback_message = (f"target {self.target.target_id}: "
                                 f"{'?' if distance is None else f'{distance:.2f}'} m to go")
        return Status.RUNNING


class NavigateToFinalGoal(_GoalKeeper):
    """navigate to final goal -- SUCCESS when Nav2 reaches ``goal``.

    A goal that Nav2 fails (no path, no progress) asks for a recovery round
    (``final_goal_failed_at``; RUNNING until the recovery branch takes over), after which the
    branch sends the goal again; after ``recovery.max_rounds`` rounds in a row without
    progress (an attempt that got ``recovery.progress_reset_m`` closer resets the count), or
    ``final_goal.max_attempts`` failed attempts in all (a canceled or unknown goal is re-sent
    at once), FAILURE and ``final_goal_failed`` (the mission ends ``no_legal_path``).

    Blackboard:
        reads: ``goal``
        writes: ``final_goal_failed``, ``final_goal_failed_at``
    """

    NAME = "navigate to final goal"
    READS = ("goal",)
    WRITES = ("final_goal_failed", "final_goal_failed_at")

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self.failures = 0
        self.rounds = 0
        self.first_distance: Optional[float] = None
        self.best_distance = float("inf")
        self.awaiting_recovery = False

    def initialise(self) -> None:
        self.awaiting_recovery = False
        self._send(f"retry {self.failures}" if self.failures else "final goal")

    def _send(self, why: str) -> None:
        self.first_distance = None
        self.best_distance = float("inf")
        self.send(self.bb.goal, why)

    def _give_up(self, why: str) -> Status:
        self.bb.final_goal_failed = True
        self.feedback_message = why
        return Status.FAILURE

    def update(self) -> Status:
        if self.goal_id is None:
            return Status.FAILURE
        if self.awaiting_recovery:
            return Status.RUNNING
        state = self.robot.goal_state(self.goal_id)
        if state.status is GoalStatus.SUCCEEDED:
            self.context.event("final_goal_reached")
            return Status.SUCCESS
        if state.status.done:
            self.failures += 1
            self.context.event("final_goal_attempt_failed", attempt=self.failures, status=state.status.value)
            if self.failures >= self.config.final_goal.max_attempts:
                return self._give_up(f"gave up after {self.failures} failed attempts")
            cfg = self.config.recovery
            if state.status is not GoalStatus.FAILED or not cfg.enabled:
                self._send(f"retry {self.failures}")
                return Status.RUNNING
            if self.first_distance is not None and self.first_distance - self.best_distance >= cfg.progress_reset_m:
                self.rounds = 0
            if self.rounds >= cfg.max_rounds:
                return self._give_up(f"gave up after {self.rounds} recovery rounds without progress")
            self.rounds += 1
            self.bb.final_goal_failed_at = self.now()
            self.awaiting_recovery = True
            self.feedback_message = f"failed: recovery round {self.rounds}/{cfg.max_rounds}"
            return Status.RUNNING
        remaining = state.distance_remaining
        if remaining is not None:
            self.first_distance = remaining if self.first_distance is None else self.first_distance
            self.best_distance = min(self.best_distance, remaining)
        self.feedback_message = f"{'?' if remaining is None else f'{remaining:.2f}'} m to the goal"
        return Status.RUNNING


class ReturnToLanding(_GoalKeeper):
    """return to landing -- after a relocalization whose legs moved the robot off where it began
    (``return_pose`` of that relocalization, ``relocalization_done``), navigate back there (the
    planner keeps the cone rules), so that the mission goes on from the landing pose as the
    route counts it. SUCCESS at once without such a pose, once there, or when the goal fails
    (the mission goes on from here); its ClockTimeout bounds it (``return_time_s``).

    Blackboard:
        reads: ``return_pose``, ``relocalization_done``
        writes: none
    """

    NAME = "return to landing"
    READS = ("return_pose", "relocalization_done")

    def initialise(self) -> None:
        self.goal_id = None
        request = self.bb.return_pose
        if request is not None and request[0] == self.bb.relocalization_done:
            self.send(request[1], "return to landing")

    def update(self) -> Status:
        if self.goal_id is None:
            return Status.SUCCESS
        state = self.robot.goal_state(self.goal_id)
        if state.status is GoalStatus.SUCCEEDED:
            self.context.event("returned_to_landing")
            return Status.SUCCESS
        if state.status.done:
            self.context.event("return_to_landing_failed", status=state.status.value)
            return Status.SUCCESS
        self.feedback_message = "driving back to where the relocalization began"
        return Status.RUNNING
