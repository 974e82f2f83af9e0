"""Nav2's ``navigate_to_pose`` (nav2_msgs/action/NavigateToPose) behind the port's goal ids.

Results are read from the goal *status* (SUCCEEDED / ABORTED / CANCELED), never from result
fields: they differ between Humble (``std_msgs/Empty result``) and Jazzy (``error_code``,
``error_msg``). A new goal preempts the running one, which the port reports CANCELED at once;
its late result is ignored. Goals wait (bounded) for the server; an accepted goal whose server
vanishes fails after ``goal_lost_timeout_s`` (bt_navigator died: no result would ever come).
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Optional

from action_msgs.msg import GoalStatus as RosGoalStatus

from behaviours.robot import GoalState, GoalStatus
from mission.ros.action_client import LockedActionClient
from mission.ros.messages import pose_stamped
from planning.geometry import Pose2D

try:  # nav2_msgs: the robot's Nav2, or the project's test-only copy (scripts/ros_build_interfaces.sh)
    from nav2_msgs.action import NavigateToPose
except ImportError:  # pragma: no cover - reported by RosRobot
    NavigateToPose = None

#: action_msgs status -> the port's status (anything else: FAILED)
_RESULT_STATUS = {RosGoalStatus.STATUS_SUCCEEDED: GoalStatus.SUCCEEDED,
                  RosGoalStatus.STATUS_CANCELED: GoalStatus.CANCELED}


@dataclass
class GoalRecord:
    goal_id: int
    pose: Pose2D
    status: GoalStatus = GoalStatus.PENDING
    distance_remaining: Optional[float] = None
    handle: Any = None
    sent_at: float = 0.0          # ROS time (s) of sending (or of the request, until sent)
    sent: bool = False
    cancel_requested: bool = False
    server_lost_at: Optional[float] = None


class NavigationClient:
    """The NavigateToPose client of the adapter.

    now / stamp: the node's ROS clock (s) and its message stamp; accept_timeout_s: bound for a
    goal to be accepted (server wait included); lost_timeout_s: an ACTIVE goal fails once the
    server was gone this long (ROS s).
    """

    def __init__(self, node, action_name: str, map_frame: str, callback_group,
                 now: Callable[[], float], stamp: Callable[[], Any],
                 accept_timeout_s: float, lost_timeout_s: float):
        self.node = node
        self.action = LockedActionClient(node, NavigateToPose, action_name,
                                         callback_group=callback_group)
        self.map_frame = map_frame
        self._now, self._stamp = now, stamp
        self.accept_timeout_s = float(accept_timeout_s)
        self.lost_timeout_s = float(lost_timeout_s)
        self._lock = threading.RLock()
        self._goals: Dict[int, GoalRecord] = {}
        self._next_goal_id = 1
        self._current: Optional[int] = None

    def server_is_ready(self) -> bool:
        return self.action.server_is_ready()

    # -- the port's navigation ---------------------------------------------------------
    def navigate_to(self, goal: Pose2D) -> int:
        with self._lock:
            gid = self._next_goal_id
            self._next_goal_id += 1
            if self._current is not None:
                old = self._goals.get(self._current)
                if old is not None and not old.status.done:
                    old.status = GoalStatus.CANCELED  # preempted: Nav2 ends it without success
            rec = GoalRecord(gid, goal, sent_at=self._now())
            self._goals[gid] = rec
            self._current = gid
            if self.action.server_is_ready():
                self._send(rec)
        return gid

    def goal_state(self, goal_id: int) -> GoalState:
        with self._lock:
            rec = self._goals.get(goal_id)
            if rec is None:
                return GoalState(goal_id, GoalStatus.UNKNOWN)
            return GoalState(goal_id, rec.status, rec.distance_remaining)

    def cancel(self, goal_id: int) -> bool:
        """Cancel a goal not done (reported CANCELED at once). False: nothing to cancel."""
        with self._lock:
            rec = self._goals.get(goal_id)
            if rec is None or rec.status.done:
                return False
            rec.status = GoalStatus.CANCELED
            rec.cancel_requested = True
            handle = rec.handle
        if handle is not None:
            handle.cancel_goal_async()
        return True

    def open_goals(self) -> List[int]:
        with self._lock:
            return [g.goal_id for g in self._goals.values() if not g.status.done]

    def any_open(self) -> bool:
        return bool(self.open_goals())

    # -- periodic ---------------------------------------------------------------------
    def pump(self) -> None:
        """Send goals waiting for the server, fail goals not accepted in time and active goals
        whose server is gone."""
        now = self._now()
        ready = self.action.server_is_ready()
        with self._lock:
            for g in list(self._goals.values()):
                if g.status.done:
                    continue
                if not g.sent and ready:
                    self._send(g)  # under the lock: a goal preempted meanwhile is never sent
                elif g.status is GoalStatus.PENDING and now - g.sent_at > self.accept_timeout_s:
                    g.status = GoalStatus.FAILED
                    self.node.get_logger().warning(
                        f"goal {g.goal_id}: {'not accepted' if g.sent else 'no Nav2 server'} in time")
                elif g.status is GoalStatus.ACTIVE:
                    self._check_alive(g, ready, now)

    def _check_alive(self, g: GoalRecord, ready: bool, now: float) -> None:
        if ready:
            g.server_lost_at = None
            return
        if g.server_lost_at is None:
            g.server_lost_at = now
        elif now - g.server_lost_at > self.lost_timeout_s:
            g.status = GoalStatus.FAILED
            self.node.get_logger().warning(
                f"goal {g.goal_id}: the navigate_to_pose server is gone ({self.lost_timeout_s:g} s)")

    # -- ROS callbacks -----------------------------------------------------------------
    def _send(self, rec: GoalRecord) -> None:
        msg = NavigateToPose.Goal()
        msg.pose = pose_stamped(self.map_frame, self._stamp(), rec.pose)
        rec.sent = True
        rec.sent_at = self._now()
        gid = rec.goal_id
        fut = self.action.send_goal_async(msg, feedback_callback=lambda fb: self._on_feedback(gid, fb))
        fut.add_done_callback(lambda f: self._on_goal_response(gid, f))

    def _on_goal_response(self, gid: int, fut) -> None:
        with self._lock:
            rec = self._goals.get(gid)
            try:
                handle = fut.result()
            except Exception as err:  # noqa: BLE001
                if rec is not None and not rec.status.done:
                    rec.status = GoalStatus.FAILED
                self.node.get_logger().warning(f"goal {gid}: send failed: {err}")
                return
            if rec is None:
                return
            if handle is None or not handle.accepted:
                if not rec.status.done:
                    rec.status = GoalStatus.FAILED
                return
            rec.handle = handle
            superseded = rec.status.done  # preempted or canceled before the server accepted it
            if not superseded:
                rec.status = GoalStatus.ACTIVE
        if superseded and rec.cancel_requested:
            handle.cancel_goal_async()
        handle.get_result_async().add_done_callback(lambda f: self._on_result(gid, f))

    def _on_feedback(self, gid: int, fb) -> None:
        with self._lock:
            rec = self._goals.get(gid)
            if rec is not None and not rec.status.done:
                d = float(fb.feedback.distance_remaining)
                rec.distance_remaining = d if math.isfinite(d) else None

    def _on_result(self, gid: int, fut) -> None:
        try:
            status = fut.result().status  # the status only: Humble's and Jazzy's results differ
        except Exception:  # noqa: BLE001
            status = RosGoalStatus.STATUS_ABORTED
        with self._lock:
            rec = self._goals.get(gid)
            if rec is None or rec.status.done:
                return  # superseded or canceled here: its result is ignored
            rec.status = _RESULT_STATUS.get(status, GoalStatus.FAILED)
