"""The mission's own manoeuvres through Nav2's safety chain: the behavior server's actions
(nav2_msgs/action Spin, BackUp, DriveOnHeading, Wait), each run as the port's
:class:`behaviours.robot.ServiceCall` (done when the behaviour ends; failed on rejection, an
error code, a missing server or the time allowance plus a margin).

The behavior server publishes on ``cmd_vel_nav`` like the controller, so these motions pass the
velocity smoother and the collision monitor (Jazzy navigation_launch.py), and its own collision
check stops a spin or back-up before contact. Units: radians, metres, m/s, seconds.
"""
from __future__ import annotations

import threading
from typing import Any, Dict, List

from rclpy.duration import Duration
from rclpy.task import Future

from action_msgs.msg import GoalStatus as RosGoalStatus

from behaviours.robot import ServiceCall
from mission.ros.action_client import LockedActionClient
from mission.ros.calls import CallQueue

try:
    from nav2_msgs.action import BackUp, DriveOnHeading, Spin, Wait
except ImportError:  # pragma: no cover - older nav2_msgs: the manoeuvres are not available
    BackUp = DriveOnHeading = Spin = Wait = None

#: seconds added to a behaviour's time allowance before the call is failed here
ANSWER_MARGIN_S = 5.0


def available() -> bool:
    """Whether nav2_msgs has the behaviour actions."""
    return Spin is not None


def _duration(seconds: float):
    return Duration(nanoseconds=int(max(0.0, seconds) * 1e9)).to_msg()


class BehaviorClient:
    """Action clients for the behavior server (names from the adapter's parameters)."""

    def __init__(self, node, names: Dict[str, str], callback_group, calls: CallQueue):
        self.node = node
        self.calls = calls
        self._clients = {
            "spin": LockedActionClient(node, Spin, names["spin"], callback_group=callback_group),
            "backup": LockedActionClient(node, BackUp, names["backup"], callback_group=callback_group),
            "drive_on_heading": LockedActionClient(node, DriveOnHeading, names["drive_on_heading"],
                                                   callback_group=callback_group),
            "wait": LockedActionClient(node, Wait, names["wait"], callback_group=callback_group),
        }
        self._lock = threading.Lock()
        self._running: List[Any] = []  # goal handles of behaviours not ended

    def server_is_ready(self, kind: str) -> bool:
        return self._clients[kind].server_is_ready()

    def spin(self, angle_rad: float, time_allowance_s: float) -> ServiceCall:
        goal = Spin.Goal()
        goal.target_yaw = float(angle_rad)
        goal.time_allowance = _duration(time_allowance_s)
        return self._run("spin", goal, time_allowance_s)

    def back_up(self, distance_m: float, speed_m_s: float, time_allowance_s: float) -> ServiceCall:
        """Drive ``distance_m`` straight backwards (both given positive) at ``speed_m_s``."""
        goal = BackUp.Goal()
        goal.target.x = -abs(float(distance_m))
        goal.speed = -abs(float(speed_m_s))
        goal.time_allowance = _duration(time_allowance_s)
        return self._run("backup", goal, time_allowance_s)

    def drive_on_heading(self, distance_m: float, speed_m_s: float,
                         time_allowance_s: float) -> ServiceCall:
        """Drive ``distance_m`` straight on (negative: backwards) at ``speed_m_s``."""
        goal = DriveOnHeading.Goal()
        sign = -1.0 if distance_m < 0 else 1.0
        goal.target.x = float(distance_m)
        goal.speed = sign * abs(float(speed_m_s))
        goal.time_allowance = _duration(time_allowance_s)
        return self._run("drive_on_heading", goal, time_allowance_s)

    def wait(self, duration_s: float) -> ServiceCall:
        goal = Wait.Goal()
        goal.time = _duration(duration_s)
        return self._run("wait", goal, duration_s)

    def running(self) -> bool:
        """Whether a behaviour accepted by the server has not ended yet."""
        with self._lock:
            return bool(self._running)

    def cancel_all(self) -> int:
        """Cancel every behaviour not ended; returns how many were asked."""
        with self._lock:
            handles, self._running = self._running, []
        for h in handles:
            h.cancel_goal_async()
        return len(handles)

    def _run(self, kind: str, goal, allowance_s: float) -> ServiceCall:
        client = self._clients[kind]

        def start() -> Future:
            outer = Future()
            client.send_goal_async(goal).add_done_callback(
                lambda f: self._on_accept(kind, f, outer))
            return outer

        return self.calls.queue(kind, client.server_is_ready, start,
                                timeout=float(allowance_s) + ANSWER_MARGIN_S)

    def _on_accept(self, kind: str, fut, outer: Future) -> None:
        try:
            handle = fut.result()
        except Exception as err:  # noqa: BLE001
            outer.set_exception(err)
            return
        if handle is None or not handle.accepted:
            outer.set_exception(RuntimeError(f"{kind} rejected"))
            return
        with self._lock:
            self._running.append(handle)
        # the call timed out here (CallQueue cancels it): the behaviour must not go on
        outer.add_done_callback(lambda f: handle.cancel_goal_async() if f.cancelled() else None)
        handle.get_result_async().add_done_callback(lambda r: self._on_result(kind, handle, r, outer))

    def _on_result(self, kind: str, handle, fut, outer: Future) -> None:
        with self._lock:
            if handle in self._running:
                self._running.remove(handle)
        try:
            res = fut.result()
        except Exception as err:  # noqa: BLE001
            outer.set_exception(err)
            return
        if res.status == RosGoalStatus.STATUS_SUCCEEDED:
            outer.set_result(res)
            return
        code = getattr(res.result, "error_code", 0)
        msg = getattr(res.result, "error_msg", "")
        state = "canceled" if res.status == RosGoalStatus.STATUS_CANCELED else "aborted"
        outer.set_exception(RuntimeError(f"{kind} {state}" + (f" ({code}: {msg})" if code or msg else "")))
